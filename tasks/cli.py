"""What every uav-mj command line shares: bad input is one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations

import argparse
import sys
from typing import Callable, NoReturn, Sequence

from uav_mj.errors import GLUnavailableError, InputError


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors become InputError (so they print as one line, like every other bad input)."""

    def error(self, message: str) -> NoReturn:
        raise InputError(message)


def guarded(body: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None) -> int:
    """Run a command's body; bad input (or no OpenGL for the rendered camera) exits 2 with one line."""
    try:
        return body(argv)
    except (InputError, GLUnavailableError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

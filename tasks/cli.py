"""What every uav-mj command line shares: bad input is one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations

import argparse
import functools
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from uav_mj.errors import GLUnavailableError, InputError


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors become InputError (so they print as one line, like every other bad input)."""

    def error(self, message: str) -> NoReturn:
        raise InputError(message)


def guarded(body: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None) -> int:
    """Run a command's body; bad input (or no OpenGL for the rendered camera) exits 2 with one line, Ctrl-C 130."""
    try:
        return body(argv)
    except (InputError, GLUnavailableError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # every output is written atomically (or removed), so there is nothing to explain
        print("interrupted", file=sys.stderr)
        return 130


def add_listing(parser: argparse.ArgumentParser, listing: Callable[[], str], help: str) -> None:
    """`--list`: print `listing()` and exit 0 as soon as the flag is parsed, like `--help`."""

    class _List(argparse.Action):
        def __call__(self, parser: argparse.ArgumentParser, *_: object) -> NoReturn:
            print(listing())
            parser.exit()

    parser.add_argument("--list", nargs=0, action=_List, help=help)


def command(body: Callable[[Sequence[str] | None], int]) -> Callable[..., int]:
    """A command's `main(argv=None)`: `body` run through `guarded`; argparse's own exits (`--help`, `--list`, a
    usage error) become the return code, so `main` always returns one."""

    @functools.wraps(body)
    def main(argv: Sequence[str] | None = None) -> int:
        try:
            return guarded(body, argv)
        except SystemExit as exc:
            return exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1

    return main


def check_writable_dir(path: Path, flag: str, given: Path | None = None) -> None:
    """Refuse an output folder before any work, so a bad path never costs an episode; nothing is left behind.

    A probe file is created and removed in `path`, or in its nearest existing parent when `path` is still to be
    made: `os.access` says yes to root everywhere, and to anyone on a read-only mount or in /proc. `given`: the
    flag's value when `path` is the folder of it (a file path), for the message.
    """
    shown = str(given if given is not None else path)
    probe = path
    try:
        while not probe.exists() and probe.parent != probe:
            probe = probe.parent
        if not probe.is_dir():
            raise InputError(
                f"{flag} {shown!r} is a file, not a folder"
                if str(probe) == shown
                else f"{flag} {shown!r} cannot be made: {str(probe)!r} is a file"
            )
        fd, name = tempfile.mkstemp(dir=probe, prefix=".uav-mj-probe-")
    except OSError as exc:
        raise InputError(
            f"{flag} {shown!r} is not writable: no file can be created in {str(probe)!r} ({exc.strerror or exc})"
        ) from None
    os.close(fd)
    os.unlink(name)

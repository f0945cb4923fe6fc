"""One exception hierarchy. Every bad-input message names the field, quotes the value and states what is allowed."""

from __future__ import annotations

from collections.abc import Collection


class UavMjError(Exception):
    """Base of every error uav-mj raises on purpose."""


class InputError(UavMjError):
    """Bad user input (scenario file, CLI flag, parameter). The CLI turns it into one line and exit code 2."""


class ValidationError(InputError):
    """A value that breaks a rule: `field` is a dotted path such as `obstacles[1].radius`."""

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {value!r} is invalid: {allowed}")


class GLUnavailableError(UavMjError):
    """No OpenGL backend could start, so the rendered camera cannot run. The CLI prints it as one line, exit 2."""


def unknown_key(field: str, key: str, allowed: Collection[str]) -> ValidationError:
    """The error for a key nobody reads: typos must never be ignored."""
    choices = ", ".join(sorted(allowed)) if allowed else "(none)"
    return ValidationError(f"{field}.{key}" if field else key, key, f"unknown key; allowed keys: {choices}")


def unknown_choice(field: str, value: object, choices: Collection[str]) -> ValidationError:
    return ValidationError(field, value, "must be one of: " + ", ".join(sorted(choices)))

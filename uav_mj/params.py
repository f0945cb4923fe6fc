"""Typed parameters: a field is declared once, and parsing, checking, listing and serialising follow from it.

    speed: float = param(0.9, "m/s", "airspeed held by the servos")

`param` puts the default, the unit, the meaning, the kind and the allowed choices in the dataclass field's
metadata. From that one declaration:
- `from_mapping(cls, data, where)` builds the type from a plain mapping (a TOML table): unknown keys and wrong
  types are errors that name the dotted field path (`generators[0].params.speed`), and the owning type's own
  `__post_init__` rules run with the same path in front;
- `from_assignments(cls, ["k_e=100"], where)` does the same from command-line text;
- `as_dict`, `describe` (for `--list` and the generated docs tables) and `read_toml` (one BOM-tolerant loader).
Scenario sections, steering-law parameters, generator parameters and campaign files all use it. The range checks
below (`positive`, `fraction`, ...) are what owning types call in `__post_init__`.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from uav_mj.errors import InputError, ValidationError, unknown_choice, unknown_key

# Kinds a field can have; a dataclass type as the kind is a nested table, with `many=True` an array of tables.
SCALAR_KINDS = ("float", "int", "bool", "str", "vec2", "mat2")
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def param(
    default: Any,
    unit: str = "",
    doc: str = "",
    *,
    kind: str | type | None = None,
    choices: tuple[str, ...] = (),
    many: bool = False,
) -> Any:
    """A dataclass field with its unit, meaning, kind and choices. The kind follows from the default when it is
    a bool, int, float, str or a pair of numbers; give it when the default is None or a table."""
    if kind is None:
        kind = _kind_of(default)
    return field(default=default, metadata={"unit": unit, "doc": doc, "kind": kind, "choices": choices, "many": many})


def _kind_of(default: Any) -> str:
    for kind, types in (("bool", bool), ("int", int), ("float", float), ("str", str)):
        if isinstance(default, types):
            return kind
    if isinstance(default, tuple) and len(default) == 2 and all(isinstance(x, (int, float)) for x in default):
        return "vec2"
    raise TypeError(f"param(default={default!r}) needs an explicit kind")  # a programming error, not bad input


def join(where: str, key: str) -> str:
    """The dotted path of `key` inside `where` ("" is the top level)."""
    return f"{where}.{key}" if where else key


def within(where: str, exc: ValidationError) -> ValidationError:
    """The same error with `where` in front of its field path."""
    return ValidationError(join(where, exc.field), exc.value, exc.allowed)


# ------------------------------------------------------------------------------------------------ parsing


def from_mapping(cls: type, data: object, where: str = "") -> Any:
    """`cls` built from a plain mapping: every key must be a field, every value of the field's kind; the type's
    own rules (its `__post_init__`) then run, and any error they raise gets `where` in front of its path."""
    if not isinstance(data, Mapping):
        raise ValidationError(where or "(top level)", data, f"must be a table ([{where}])")
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            raise unknown_key(where, key, known)
    values = {key: convert(join(where, key), known[key], value) for key, value in data.items()}
    try:
        return cls(**values)
    except ValidationError as exc:
        raise within(where, exc) from None


def convert(where: str, f: dataclasses.Field, value: object) -> Any:
    """One value checked against its field's kind and choices (ranges are the owning type's business)."""
    kind, unit = f.metadata["kind"], f.metadata["unit"]
    if value is None and f.default is None:  # an optional field left at its default (from text: none)
        return None
    if isinstance(kind, type):
        if not f.metadata["many"]:
            return from_mapping(kind, value, where)
        if not isinstance(value, list):
            raise ValidationError(where, value, f"must be an array of tables ([[{where}]])")
        return tuple(from_mapping(kind, v, f"{where}[{i}]") for i, v in enumerate(value))
    if kind == "float":
        return number(where, value, unit)
    if kind == "int":
        return integer(where, value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValidationError(where, value, "must be true or false")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ValidationError(where, value, "must be a string")
        if f.metadata["choices"] and value not in f.metadata["choices"]:
            raise unknown_choice(where, value, f.metadata["choices"])
        return value
    if kind == "vec2":
        return vec2(where, value, unit or "m")
    if kind == "mat2":
        return mat2(where, value, unit)
    raise AssertionError(f"unhandled kind {kind!r}")  # a programming error, not bad input


def from_assignments(cls: type, assignments: Iterable[str], where: str, owner: str = "") -> Any:
    """`cls` from command-line text such as `["k_e=100", "clip_negative_rate=true", "min_radius=none"]`;
    `owner` names what the parameters belong to in the unknown-parameter error."""
    known = {f.name: f for f in fields(cls)}
    data: dict[str, Any] = {}
    for item in assignments:
        name, sep, text = item.partition("=")
        name, text = name.strip(), text.strip()
        if not sep or not name:
            raise InputError(f"--{where} {item!r} is malformed: expected NAME=VALUE, e.g. k_e=200")
        if name not in known:
            raise ValidationError(
                join(where, name), item, f"unknown parameter of {owner or cls.__qualname__}; valid: " + ", ".join(known)
            )
        data[name] = _from_text(join(where, name), known[name], text)
    return from_mapping(cls, data, where)


def _from_text(where: str, f: dataclasses.Field, text: str) -> Any:
    kind = f.metadata["kind"]
    if f.default is None and text.lower() in ("none", "null", ""):
        return None
    if kind == "bool":
        lowered = text.lower()
        if lowered in ("true", "1", "yes", "on"):
            return True
        if lowered in ("false", "0", "no", "off"):
            return False
        raise ValidationError(where, text, "must be true or false")
    if kind in ("float", "int"):
        try:
            value = float(text) if kind == "float" else int(text)
        except ValueError:
            raise ValidationError(
                where, text, "must be a number" if kind == "float" else "must be an integer"
            ) from None
        if not math.isfinite(value):
            raise ValidationError(where, text, "must be finite")
        return value
    if kind == "str":
        return text
    raise ValidationError(where, text, f"cannot be set from text (a {kind})")


def to_text(value: Any) -> str:
    """A value as `from_assignments` reads it back."""
    return "none" if value is None else str(value).lower() if isinstance(value, bool) else str(value)


# ------------------------------------------------------------------------------------------------ describing


def as_dict(obj: Any) -> dict[str, Any]:
    """Every field's value, nested tables as dicts (JSON- and TOML-shaped)."""
    return dataclasses.asdict(obj)


@dataclass(frozen=True)
class Described:
    name: str
    default: Any
    unit: str
    doc: str
    choices: tuple[str, ...]


def describe(cls: type) -> list[Described]:
    """The declared fields of `cls` (scalar ones), in declaration order, for listings and docs tables."""
    return [
        Described(f.name, f.default, f.metadata["unit"], f.metadata["doc"], f.metadata["choices"])
        for f in fields(cls)
        if not isinstance(f.metadata.get("kind"), type)
    ]


def listing(cls: type, indent: str = "      ") -> list[str]:
    """`name = default [unit] meaning` lines for `--list`."""
    return [
        f"{indent}{d.name} = {d.default}{f' [{d.unit}]' if d.unit else ''} {d.doc}".rstrip()
        + (f" (one of {', '.join(d.choices)})" if d.choices else "")
        for d in describe(cls)
    ]


# ------------------------------------------------------------------------------------------------ files


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """A TOML file's table; `what` ("scenario file", ...) names it in every error. A UTF-8 byte-order mark (what
    Windows Notepad writes) is skipped: TOML forbids it, but it is invisible in every editor that writes it."""
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{what} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{what} {str(path)!r} cannot be read: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{what} {str(path)!r} is not valid TOML: {exc}") from None


def name_from_file(path: Path, fallback: str) -> str:
    """The name a file gives when it sets none: its stem, every run of characters a name cannot hold (spaces,
    accents, ...) replaced by '_' and any leading '_', '.' or '-' dropped (`my scenario.toml` -> `my_scenario`);
    `fallback` when nothing is left."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(path).stem).lstrip("_.-") or fallback


# ------------------------------------------------------------------------------------------------ range checks


def number(where: str, value: object, unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValidationError(where, value, f"must be a number{f' ({unit})' if unit else ''}")
    if not math.isfinite(value):
        raise ValidationError(where, value, "must be finite")
    return float(value)


def integer(where: str, value: object, minimum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or (minimum is not None and value < minimum):
        raise ValidationError(where, value, "must be an integer" + (f" >= {minimum}" if minimum is not None else ""))
    return value


def positive(where: str, value: object, unit: str = "") -> float:
    x = number(where, value, unit)
    if x <= 0.0:
        raise ValidationError(where, value, f"must be > 0{f' {unit}' if unit else ''}")
    return x


def nonnegative(where: str, value: object, unit: str = "") -> float:
    x = number(where, value, unit)
    if x < 0.0:
        raise ValidationError(where, value, f"must be >= 0{f' {unit}' if unit else ''}")
    return x


def fraction(where: str, value: object) -> float:
    """Strictly between 0 and 1."""
    x = number(where, value)
    if not 0.0 < x < 1.0:
        raise ValidationError(where, value, "must be a fraction strictly between 0 and 1")
    return x


def ordered(obj: Any, low: str, high: str) -> None:
    """Field `low` of `obj` must not exceed field `high`."""
    if getattr(obj, low) > getattr(obj, high):
        raise ValidationError(low, getattr(obj, low), f"must be <= {high} = {getattr(obj, high)}")


def whole_multiple(where: str, value: float, base: float, base_name: str) -> None:
    """0, or a whole multiple (>= 1) of `base`."""
    k = value / base
    if value != 0.0 and (k < 1.0 - 1e-9 or abs(k - round(k)) > 1e-9 * k):
        raise ValidationError(where, value, f"must be 0 or a whole multiple of {base_name} = {base} s")


def vec2(where: str, value: object, unit: str = "m") -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValidationError(where, value, f"must be two finite numbers [x, y] in {unit}")
    return (number(f"{where}[0]", value[0], unit), number(f"{where}[1]", value[1], unit))


def mat2(where: str, value: object, unit: str = "1/s") -> tuple[tuple[float, float], tuple[float, float]]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValidationError(where, value, f"must be a 2x2 matrix [[a, b], [c, d]] in {unit}")
    return (vec2(f"{where}[0]", value[0], unit), vec2(f"{where}[1]", value[1], unit))


def name(where: str, value: object) -> str:
    if not isinstance(value, str) or not NAME_PATTERN.match(value):
        raise ValidationError(where, value, "must be a non-empty name of letters, digits, '_', '.', '-'")
    return value


def finite_fields(obj: Any) -> None:
    """Every float field of `obj` finite and every choice field one of its choices (a law's generic rules)."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        if f.metadata.get("choices") and value not in f.metadata["choices"]:
            raise unknown_choice(f.name, value, f.metadata["choices"])
        if f.metadata.get("kind") == "float" and value is not None:
            number(f.name, value, f.metadata["unit"])

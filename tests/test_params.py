"""The typed-parameter toolkit: one declaration drives parsing, checking, listing and serialising."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from uav_mj.errors import InputError, ValidationError
from uav_mj.params import as_dict, describe, from_assignments, from_mapping, listing, param, positive, read_toml


@dataclass(frozen=True)
class Inner:
    gain: float = param(1.0, "1/s", "a gain")

    def __post_init__(self) -> None:
        positive("gain", self.gain, "1/s")


@dataclass(frozen=True)
class Outer:
    speed: float = param(2.0, "m/s", "airspeed")
    count: int = param(3, "", "how many")
    on: bool = param(False, "", "a switch")
    mode: str = param("a", "", "a mode", choices=("a", "b"))
    where: tuple[float, float] = param((0.0, 0.0), "m", "a point")
    prior: float | None = param(None, "m", "optional", kind="float")
    inner: Inner = param(Inner(), "", "a nested table", kind=Inner)
    many: tuple[Inner, ...] = param((), "", "an array of tables", kind=Inner, many=True)


def test_a_mapping_builds_every_kind():
    o = from_mapping(
        Outer,
        {
            "speed": 3,
            "count": 4,
            "on": True,
            "mode": "b",
            "where": [1, 2],
            "prior": 0.5,
            "inner": {"gain": 2.0},
            "many": [{"gain": 3.0}, {}],
        },
    )
    assert o == Outer(3.0, 4, True, "b", (1.0, 2.0), 0.5, Inner(2.0), (Inner(3.0), Inner()))
    assert isinstance(o.speed, float)
    assert as_dict(o)["many"] == ({"gain": 3.0}, {"gain": 1.0}) and as_dict(o)["inner"] == {"gain": 2.0}


@pytest.mark.parametrize(
    "data, field, words",
    [
        ({"sped": 1.0}, "top.sped", "unknown key"),
        ({"speed": "fast"}, "top.speed", "must be a number (m/s)"),
        ({"speed": True}, "top.speed", "must be a number"),
        ({"speed": float("inf")}, "top.speed", "finite"),
        ({"count": 1.5}, "top.count", "integer"),
        ({"on": 1}, "top.on", "true or false"),
        ({"mode": "c"}, "top.mode", "one of: a, b"),
        ({"where": [1]}, "top.where", "two finite numbers"),
        ({"inner": {"gain": -1.0}}, "top.inner.gain", "> 0"),
        ({"many": [{}, {"gain": 0.0}]}, "top.many[1].gain", "> 0"),
        ({"many": {"gain": 1.0}}, "top.many", "array of tables"),
    ],
)
def test_errors_name_the_dotted_field(data, field, words):
    with pytest.raises(ValidationError) as info:
        from_mapping(Outer, data, "top")
    assert info.value.field == field
    assert words in str(info.value)


def test_the_owning_types_rules_run_with_the_path_in_front():
    with pytest.raises(ValidationError) as info:
        from_mapping(Inner, {"gain": 0.0}, "generators[2].params")
    assert info.value.field == "generators[2].params.gain"


def test_command_line_text_is_typed_by_the_declaration():
    o = from_assignments(Outer, ["speed=1e2", "count=7", "on=yes", "mode=b", "prior=none"], "param")
    assert (o.speed, o.count, o.on, o.mode, o.prior) == (100.0, 7, True, "b", None)
    for bad, field in (
        ("speed=abc", "param.speed"),
        ("on=maybe", "param.on"),
        ("count=2.5", "param.count"),
        ("nope=1", "param.nope"),
        ("where=1,2", "param.where"),
    ):
        with pytest.raises(ValidationError) as info:
            from_assignments(Outer, [bad], "param")
        assert info.value.field == field
    with pytest.raises(InputError, match="--param 'speed' is malformed"):
        from_assignments(Outer, ["speed"], "param")


def test_describe_and_listing_come_from_the_declaration():
    rows = {d.name: d for d in describe(Outer)}
    assert set(rows) == {"speed", "count", "on", "mode", "where", "prior"}  # tables are described by their own type
    assert (rows["speed"].default, rows["speed"].unit, rows["speed"].doc) == (2.0, "m/s", "airspeed")
    assert "      mode = a a mode (one of a, b)" in listing(Outer)


def test_a_kind_must_be_given_when_the_default_does_not_say():
    with pytest.raises(TypeError, match="explicit kind"):
        param(None, "m", "no kind")


def test_toml_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes("\ufeffspeed = 4.0\n".encode("utf-8"))
    assert from_mapping(Outer, read_toml(path, "test file")).speed == 4.0
    path.write_text("speed = \n", encoding="utf-8")
    with pytest.raises(InputError, match="test file .* is not valid TOML"):
        read_toml(path, "test file")

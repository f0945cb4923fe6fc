"""Scenario validation: one rejection test per rule, each checking the field the error names."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tasks.registry import TASKS
from uav_mj.errors import InputError, ValidationError
from uav_mj.scenario import Goal, Obstacle, Scenario, load_scenario, scenario_from_dict

EXAMPLE = Path(__file__).resolve().parents[1] / "tasks" / "scenarios" / "example.toml"


def base() -> dict:
    return {"name": "t", "goal": {"position": [1000.0, 0.0]}, "obstacles": [{"position": [500.0, 0.5], "radius": 20.0}]}


def rejects(data: dict, field: str) -> ValidationError:
    with pytest.raises(ValidationError) as info:
        scenario_from_dict(data)
    assert info.value.field == field, str(info.value)
    assert field in str(info.value)
    return info.value


def with_(section: str, key: str, value) -> dict:
    data = base()
    if section == "obstacles":
        data["obstacles"][0][key] = value
    else:
        data.setdefault(section, {})[key] = value
    return data


def test_defaults_are_the_papers_table_2():
    s = scenario_from_dict({"goal": {"position": [1000.0, 0.0]}})
    assert (s.uav.speed, s.uav.radius, s.uav.safety_radius, s.sensor.range) == (0.9, 5.0, 15.0, 1500.0)
    assert s.uav.start == (0.0, 0.0) and s.uav.heading_deg == 0.0


def test_example_file_loads_with_every_section():
    s = load_scenario(EXAMPLE)
    assert s.name == "example_gate"
    assert [o.name for o in s.obstacles] == ["north_post", "south_post"]
    assert s.obstacles[1].assumed_radius == 10.0 and s.obstacles[0].assumed_radius == 15.0
    assert s.sim.time_limit_s == 3000.0 and s.substeps == 5


def test_obstacles_get_default_names_and_tasks_are_valid():
    assert [o.name for o in TASKS["two_obstacles"].obstacles] == ["obstacle_1", "obstacle_2"]
    assert TASKS["size_error"].obstacles[0].assumed_radius == 5.0


POSITIVE_FIELDS = [
    ("uav", "speed"),
    ("uav", "radius"),
    ("uav", "safety_radius"),
    ("goal", "radius"),
    ("sensor", "range"),
    ("obstacles", "radius"),
    ("obstacles", "estimated_radius"),
    ("actuator", "max_yaw_accel"),
    ("sim", "timestep_s"),
    ("sim", "control_period_s"),
    ("sim", "time_limit_s"),
    ("sensor", "rate_hz"),
    ("sensor", "estimator_window_s"),
    ("sensor", "estimator_process_noise"),
    ("sensor", "estimator_width_noise_rad"),
]


@pytest.mark.parametrize("section,key", POSITIVE_FIELDS)
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf, -math.inf])
def test_non_positive_nan_or_infinite_values_are_rejected(section, key, value):
    field = f"obstacles[0].{key}" if section == "obstacles" else f"{section}.{key}"
    err = rejects(with_(section, key, value), field)
    assert ("> 0" in err.allowed) or ("finite" in err.allowed)


@pytest.mark.parametrize("section,key", [("uav", "start"), ("goal", "position"), ("obstacles", "position")])
@pytest.mark.parametrize(
    "value,suffix",
    [
        ([1.0], ""),
        ([1.0, 2.0, 3.0], ""),
        ("x", ""),
        (5.0, ""),
        (["a", 1.0], "[0]"),
        ([math.nan, 0.0], "[0]"),
        ([0.0, math.inf], "[1]"),
        ([0.0, True], "[1]"),
    ],
)
def test_positions_must_be_two_finite_numbers(section, key, value, suffix):
    field = f"obstacles[0].{key}" if section == "obstacles" else f"{section}.{key}"
    rejects(with_(section, key, value), field + suffix)


def test_obstacle_overlapping_the_start_is_rejected():
    data = base()
    data["obstacles"][0]["position"] = [20.0, 0.0]  # 20 <= 20 + 5
    err = rejects(data, "obstacles[0].position")
    assert "overlaps" in err.allowed


def test_goal_inside_an_obstacle_is_rejected():
    data = base()
    data["obstacles"][0]["position"] = [990.0, 0.0]
    err = rejects(data, "obstacles[0].position")
    assert "goal" in err.allowed


def test_goal_at_the_start_is_rejected():
    data = base()
    data["goal"]["position"] = [0.5, 0.0]
    rejects(data, "goal.position")


def test_missing_goal_section_is_rejected():
    data = base()
    del data["goal"]
    rejects(data, "goal")


def test_goal_without_position_is_rejected():
    data = base()
    data["goal"] = {"radius": 2.0}
    rejects(data, "goal.position")


def test_obstacle_without_radius_is_rejected():
    data = base()
    del data["obstacles"][0]["radius"]
    rejects(data, "obstacles[0].radius")


@pytest.mark.parametrize("section", ["", "uav", "goal", "sensor", "actuator", "sim", "obstacles"])
def test_unknown_key_at_any_level_is_rejected(section):
    data = base()
    if section == "":
        data["sped"] = 1.0
        field = "sped"
    elif section == "obstacles":
        data["obstacles"][0]["raduis"] = 1.0
        field = "obstacles[0].raduis"
    else:
        data.setdefault(section, {})["sped"] = 1.0
        field = f"{section}.sped"
    err = rejects(data, field)
    assert "allowed keys" in err.allowed


@pytest.mark.parametrize(
    "data_change,field",
    [
        (lambda d: d.setdefault("uav", {}).update(speed="fast"), "uav.speed"),
        (lambda d: d.setdefault("uav", {}).update(heading_deg=True), "uav.heading_deg"),
        (lambda d: d.setdefault("sensor", {}).update(slots=1.5), "sensor.slots"),
        (lambda d: d.update(name=3), "name"),
        (lambda d: d.update(name="has space"), "name"),
        (lambda d: d.update(uav=5), "uav"),
        (lambda d: d.update(obstacles={"position": [1, 2]}), "obstacles"),
        (lambda d: d["obstacles"][0].update(name=7), "obstacles[0].name"),
    ],
)
def test_wrong_types_are_rejected(data_change, field):
    data = base()
    data_change(data)
    rejects(data, field)


def test_duplicate_obstacle_names_are_rejected():
    data = base()
    data["obstacles"] = [
        {"position": [400.0, 0.0], "radius": 5.0, "name": "a"},
        {"position": [600.0, 0.0], "radius": 5.0, "name": "a"},
    ]
    rejects(data, "obstacles[1].name")


def test_too_few_slots_are_rejected():
    data = base()
    data["sensor"] = {"slots": 0}
    rejects(data, "sensor.slots")


def test_control_period_must_be_a_whole_multiple_of_the_timestep():
    data = base()
    data["sim"] = {"timestep_s": 0.01, "control_period_s": 0.025}
    rejects(data, "sim.control_period_s")


def test_safety_radius_below_body_radius_is_rejected():
    data = base()
    data["uav"] = {"radius": 5.0, "safety_radius": 4.0}
    rejects(data, "uav.safety_radius")


def test_python_construction_is_validated_too():
    with pytest.raises(ValidationError) as info:
        Scenario(goal=Goal(position=(1000.0, 0.0)), obstacles=(Obstacle(position=(500.0, 0.0), radius=-1.0),))
    assert info.value.field == "obstacles[0].radius"


def test_toml_syntax_error_names_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[goal]\nposition = [1000.0, 0.0\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_scenario(path)


def test_missing_file_is_reported(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")


def test_nan_in_toml_is_rejected(tmp_path):
    path = tmp_path / "nan.toml"
    path.write_text("[goal]\nposition = [1000.0, 0.0]\n[uav]\nspeed = nan\n")
    with pytest.raises(ValidationError) as info:
        load_scenario(path)
    assert info.value.field == "uav.speed" and str(path) in str(info.value)


# ---------------------------------------------------------------------------------------------------- the camera


def test_camera_defaults_are_the_geometric_paper_camera():
    s = scenario_from_dict(base())
    assert (s.sensor.mode, s.sensor.effective_estimator, s.sensor.steps_per_frame(0.05)) == (
        "geometric",
        "finite_difference",
        1,
    )
    r = scenario_from_dict(with_("sensor", "mode", "rendered"))
    assert (r.sensor.resolution, r.sensor.faces, r.sensor.effective_estimator) == (256, 4, "least_squares")
    assert r.sensor.period_s(0.05) == pytest.approx(0.2)  # 5 Hz by default for the rendered camera


@pytest.mark.parametrize(
    "key,value,needle",
    [
        ("mode", "camera", "geometric, rendered"),
        ("mode", 1, "must be a string"),
        ("resolution", 255, "even"),
        ("resolution", 8, "from 16"),
        ("resolution", 4096, "2048"),
        ("resolution", 256.0, "integer"),
        ("resolution", True, "integer"),
        ("faces", 5, "4, 6"),
        ("faces", 4.0, "integer"),
        ("rate_hz", 7.0, "divided by a whole number"),
        ("rate_hz", 40.0, "divided by a whole number"),
        ("estimator", "median", "finite_difference, kalman, least_squares"),
    ],
)
def test_camera_keys_are_validated(key, value, needle):
    err = rejects(with_("sensor", key, value), f"sensor.{key}")
    assert needle in str(err) or needle in err.allowed, str(err)


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    """Windows Notepad writes UTF-8 with a BOM; tomllib alone rejects it at line 1, column 1."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + b'name = "bom"\n[goal]\nposition = [1000.0, 0.0]\n')
    s = load_scenario(path)
    assert s.name == "bom" and s.goal.position == (1000.0, 0.0)


@pytest.mark.parametrize(
    "file_name, name",
    [
        ("my scenario.toml", "my_scenario"),
        ("plain.toml", "plain"),
        ("-dash  été.v2.toml", "dash_t_.v2"),
        ("  .toml", "scenario"),
    ],
)
def test_name_from_the_file_name_is_made_valid(tmp_path, file_name, name):
    path = tmp_path / file_name
    path.write_text("[goal]\nposition = [1000.0, 0.0]\n", encoding="utf-8")
    assert load_scenario(path).name == name


def test_a_name_written_in_the_file_is_still_checked(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text('name = "my scenario"\n[goal]\nposition = [1000.0, 0.0]\n', encoding="utf-8")
    with pytest.raises(ValidationError) as info:
        load_scenario(path)
    assert info.value.field == "name" and info.value.value == "my scenario"

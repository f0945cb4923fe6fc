"""One rejection per disturbance validation rule, in TOML and on the CLI; a good run records seed and settings."""

from __future__ import annotations

import json

import pytest

from tasks.run import main
from uav_mj.errors import ValidationError
from uav_mj.scenario import scenario_from_dict

GOAL = {"goal": {"position": [1000.0, 0.0]}}

# (extra TOML data, needles that must appear in the message)
BAD_TOML = [
    ({"seed": -1}, ["seed", "-1", ">= 0"]),
    ({"seed": 1.5}, ["seed", "1.5", "integer"]),
    ({"seed": True}, ["seed", "True", "integer"]),
    ({"actuator": {"lag_s": -0.1}}, ["actuator.lag_s", "-0.1", ">= 0"]),
    ({"actuator": {"delay_s": -0.01}}, ["actuator.delay_s", ">= 0"]),
    ({"actuator": {"delay_s": 0.015}}, ["actuator.delay_s", "0.015", "multiple of sim.timestep_s"]),
    ({"actuator": {"max_bank_deg": 90.0}}, ["actuator.max_bank_deg", "90.0", "(0, 90)"]),
    ({"actuator": {"max_bank_deg": 0.0}}, ["actuator.max_bank_deg", "(0, 90)"]),
    ({"actuator": {"lagg_s": 0.1}}, ["actuator.lagg_s", "allowed keys", "lag_s"]),
    ({"sensor": {"bearing_noise_deg": -1.0}}, ["sensor.bearing_noise_deg", ">= 0"]),
    ({"sensor": {"width_noise_deg": -1.0}}, ["sensor.width_noise_deg", ">= 0"]),
    ({"sensor": {"bearing_bias_deg": "x"}}, ["sensor.bearing_bias_deg", "number"]),
    ({"sensor": {"width_bias_deg": float("nan")}}, ["sensor.width_bias_deg", "finite"]),
    ({"sensor": {"latency_s": 0.07}}, ["sensor.latency_s", "multiple of sim.control_period_s"]),
    ({"sensor": {"latency_s": -0.05}}, ["sensor.latency_s", ">= 0"]),
    ({"sensor": {"dropout_prob": 1.0}}, ["sensor.dropout_prob", "[0, 1)"]),
    ({"sensor": {"size_prior_error_rel": -1.0}}, ["sensor.size_prior_error_rel", "> -1"]),
    ({"wind": {"mean": [1.0]}}, ["wind.mean", "two finite numbers", "m/s"]),
    ({"wind": {"mean": [1.0, "a"]}}, ["wind.mean[1]", "number"]),
    ({"wind": {"turbulence": "strong"}}, ["wind.turbulence", "'strong'", "light", "severe", "custom"]),
    ({"wind": {"altitude_m": 0.0}}, ["wind.altitude_m", "> 0"]),
    ({"wind": {"altitude_m": 400.0}}, ["wind.altitude_m", "304.8"]),
    ({"wind": {"turbulence": "custom", "length_m": [100.0, 100.0]}}, ["wind.sigma_mps", "required", "custom"]),
    ({"wind": {"turbulence": "custom", "sigma_mps": [1.0, 1.0]}}, ["wind.length_m", "required", "custom"]),
    ({"wind": {"turbulence": "light", "sigma_mps": [1.0, 1.0]}}, ["wind.sigma_mps", "only allowed", "custom"]),
    ({"wind": {"turbulence": "custom", "sigma_mps": [0.0, 1.0], "length_m": [1.0, 1.0]}}, ["wind.sigma_mps[0]", "> 0"]),
    ({"wind": {"turbulence": "custom", "sigma_mps": [1.0, 1.0], "length_m": [1.0, -1.0]}}, ["wind.length_m[1]", "> 0"]),
    ({"wind": {"shear_per_s": [1.0, 2.0]}}, ["wind.shear_per_s[0]", "two finite numbers"]),
    ({"wind": {"shear_per_s": [[0.0, 0.0]]}}, ["wind.shear_per_s", "2x2"]),
    ({"wind": {"speed": 3.0}}, ["wind.speed", "allowed keys", "mean", "turbulence"]),
    ({"wind": {"gusts": {"start_s": 1.0}}}, ["wind.gusts", "array of tables"]),
    ({"wind": {"gusts": [{"duration_s": 1.0, "amplitude": [1.0, 0.0]}]}}, ["wind.gusts[0].start_s", "required"]),
    (
        {"wind": {"gusts": [{"start_s": -1.0, "duration_s": 1.0, "amplitude": [1.0, 0.0]}]}},
        ["wind.gusts[0].start_s", ">= 0"],
    ),
    (
        {"wind": {"gusts": [{"start_s": 1.0, "duration_s": 0.0, "amplitude": [1.0, 0.0]}]}},
        ["wind.gusts[0].duration_s", "> 0"],
    ),
    (
        {"wind": {"gusts": [{"start_s": 1.0, "duration_s": 1.0, "amplitude": 1.0}]}},
        ["wind.gusts[0].amplitude", "two finite numbers"],
    ),
    (
        {"wind": {"gusts": [{"start_s": 1.0, "duration_s": 1.0, "amplitude": [1.0, 0.0], "shape": "sine"}]}},
        ["wind.gusts[0].shape", "'sine'", "one_minus_cos", "ramp", "step"],
    ),
    (
        {"wind": {"gusts": [{"start_s": 1.0, "duration_s": 1.0, "amplitude": [1.0, 0.0], "peak": 2}]}},
        ["wind.gusts[0].peak", "allowed keys"],
    ),
]


@pytest.mark.parametrize("extra,needles", BAD_TOML, ids=[n[0] + ":" + str(i) for i, (_, n) in enumerate(BAD_TOML)])
def test_bad_disturbance_toml_is_rejected(extra, needles):
    with pytest.raises(ValidationError) as info:
        scenario_from_dict({**GOAL, **extra})
    for needle in needles:
        assert needle in str(info.value), (needle, str(info.value))


def test_bad_disturbance_file_exits_2(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('[goal]\nposition = [1000.0, 0.0]\n[wind]\nturbulence = "gale"\n')
    assert main(["--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "wind.turbulence" in err[0] and "'gale'" in err[0] and str(path) in err[0]
    assert not (tmp_path / "out").exists()


BAD_FLAGS = [
    (["--wind", "1"], ["--wind", "'1'", "U,V"]),
    (["--wind", "a,1"], ["--wind", "'a,1'", "numbers"]),
    (["--wind", "inf,1"], ["--wind", "finite"]),
    (["--turbulence", "gale"], ["--turbulence", "'gale'", "light", "moderate", "severe"]),
    (["--turbulence", "custom"], ["--turbulence", "'custom'", "scenario file"]),
    (["--lag", "-1"], ["--lag", "'-1'", ">= 0"]),
    (["--lag", "x"], ["--lag", "'x'", "number"]),
    (["--delay", "0.015"], ["--delay", "'0.015'", "multiple", "0.01"]),
    (["--delay", "-0.01"], ["--delay", ">= 0"]),
    (["--seed", "-3"], ["--seed", "'-3'", "integer >= 0"]),
    (["--seed", "1.5"], ["--seed", "'1.5'", "integer"]),
]


@pytest.mark.parametrize("flags,needles", BAD_FLAGS, ids=[" ".join(f) for f, _ in BAD_FLAGS])
def test_bad_disturbance_flag_exits_2_with_one_line(flags, needles, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--task", "two_obstacles", *flags, "--out", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert captured.out == "" and len(lines) == 1
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert not out.exists()


def test_summary_records_seed_and_disturbances_and_recording_shows_wind(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(
        'name = "windy"\nseed = 3\n[goal]\nposition = [300.0, 0.0]\n[uav]\nspeed = 20.0\n'
        "[sim]\ntime_limit_s = 5.0\n[[wind.gusts]]\nstart_s = 1.0\nduration_s = 2.0\n"
        "amplitude = [0.0, 3.0]\n"
    )
    code = main(
        [
            "--scenario",
            str(path),
            "--wind",
            "0.5,-0.5",
            "--turbulence",
            "light",
            "--lag",
            "0.1",
            "--delay",
            "0.05",
            "--seed",
            "11",
            "--out",
            str(tmp_path / "out"),
            "--summary",
            str(tmp_path / "s.json"),
        ]
    )
    assert code == 0
    data = json.loads((tmp_path / "s.json").read_text())
    assert data["seed"] == 11
    d = data["disturbances"]
    assert d["wind"]["mean"] == [0.5, -0.5] and d["wind"]["turbulence"] == "light"
    assert d["wind"]["gusts"][0]["amplitude"] == [0.0, 3.0]
    assert d["actuator"]["lag_s"] == 0.1 and d["actuator"]["delay_s"] == 0.05
    assert "dropout_prob" in d["sensor_errors"]

    from rerun.chunk import RrdReader

    rrd = next((tmp_path / "out").glob("*.rrd"))
    entities = {chunk.entity_path for chunk in RrdReader(rrd).stream()}
    assert {"/wind/velocity/east", "/wind/velocity/north", "/world/uav/wind", "/control/command/achieved"} <= entities

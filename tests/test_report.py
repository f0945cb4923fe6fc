"""The report's pieces on cheap inputs: a figure from a short generated episode, campaign plots from a table."""

from __future__ import annotations

from pathlib import Path

from tasks.campaign.episode import fly
from tasks.campaign.run import run_campaign
from tasks.campaign.spec import expand, spec_from_dict
from tasks.report import campaign_section, main, plot_check, plot_figure

PNG = b"\x89PNG\r\n\x1a\n"


def test_figure_and_campaign_plots(tmp_path: Path) -> None:
    spec = spec_from_dict(
        {
            "name": "r",
            "laws": ["expansion_rate", "distance"],
            "seeds": 1,
            "generators": [
                {
                    "kind": "random_field",
                    "params": {
                        "length_m": 120.0,
                        "speed": 6.0,
                        "half_width_m": 60.0,
                        "clear_radius_m": 20.0,
                        "radius_max_m": 10.0,
                        "density_per_km2": [100.0, 400.0],
                    },
                },
                {"kind": "moving_cylinders", "params": {"length_m": 120.0, "speed": 6.0, "clear_radius_m": 20.0}},
            ],
            "levels": {"nominal": {}, "weak": {"actuator": {"max_yaw_accel": 0.3}}},
        }
    )
    configs = expand(spec)
    png = plot_figure(2, fly(configs[0]), "expansion_rate", tmp_path / "fig.png")
    assert png.read_bytes().startswith(PNG)
    run_campaign(configs, tmp_path / "r.csv")
    lines = campaign_section(tmp_path / "r.csv", tmp_path)
    text = "\n".join(lines)
    for name in (
        "success_vs_density.png",
        "success_vs_level.png",
        "success_vs_generator.png",
        "clearance.png",
        "difficulty.png",
    ):
        assert (tmp_path / name).read_bytes().startswith(PNG) and name in text
    assert "| field" not in text and "random_field nominal density_per_km2=100.0" in text


def test_check_figures(tmp_path: Path) -> None:
    """Each closed-form check's figure, from small runs (the report flies them larger)."""
    from tasks import checks

    for name, group in (
        ("poisson", [checks.poisson_check(40)]),
        ("last_moment", [checks.last_moment_check(6)]),
        ("optical", checks.optical_check(2, speed=10.0, start_m=300.0)),
    ):
        assert plot_check(group, tmp_path / f"{name}.png").read_bytes().startswith(PNG)


def test_report_rejects_bad_input(tmp_path: Path, capsys) -> None:
    assert main(["--results", str(tmp_path / "missing.csv"), "--out", str(tmp_path)]) == 2
    assert main(["--workers", "0", "--out", str(tmp_path)]) == 2
    assert main(["--leaderboard-results", str(tmp_path / "none.csv"), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.count("error: ") == 3


def test_fixed_wing_section(tmp_path: Path) -> None:
    """The fixed-wing study's figures and table from a tiny campaign: two laws, the unicycle and two fixed-wing
    levels per sweep, compensated and naive, on one short head-on course."""
    from tasks.report import fixed_wing_section

    fw = {"model": "fixed_wing"}
    levels = {
        "unicycle": {},
        "tau0.1": {"uav": {**fw, "roll_time_constant_s": 0.1, "max_bank_deg": 30.0}},
        "tau0.5": {"uav": {**fw, "roll_time_constant_s": 0.5, "max_bank_deg": 30.0}},
        "bank15_naive": {
            "uav": {**fw, "roll_time_constant_s": 0.5, "max_bank_deg": 15.0},
            "sensor": {"roll_compensation": False},
        },
        "tau0.5_naive": {
            "uav": {**fw, "roll_time_constant_s": 0.5, "max_bank_deg": 30.0},
            "sensor": {"roll_compensation": False},
        },
    }
    spec = spec_from_dict(
        {
            "name": "fw",
            "laws": ["expansion_rate", "distance"],
            "seeds": 1,
            "levels": levels,
            "generators": [{"kind": "head_on", "label": "course", "params": {"length_m": 120.0, "speed": 6.0}}],
        }
    )
    run_campaign(expand(spec), tmp_path / "fw.csv")
    text = "\n".join(fixed_wing_section([tmp_path / "fw.csv"], tmp_path))
    for name in ("fixed_wing_roll_time_constant.png", "fixed_wing_bank_limit.png"):
        assert (tmp_path / name).read_bytes().startswith(PNG) and name in text
    assert "| course | expansion_rate |" in text and "| course | distance |" in text
    assert text.count("\n| course |") == 2 and "Against the unicycle, over the fixed-wing levels: **course**" in text

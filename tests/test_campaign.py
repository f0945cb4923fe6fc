"""Campaigns: strict files, common random numbers, resume after SIGKILL, and the Ray backend's table."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tasks.campaign.episode import NONDETERMINISTIC_COLUMNS
from tasks.campaign.results import read_table
from tasks.campaign.run import main, run_campaign
from tasks.campaign.spec import build_scenario, expand, load_spec, spec_from_dict
from uav_mj.errors import ValidationError

ROOT = Path(__file__).resolve().parents[1]

# 27 cheap episodes (100 m at 5 m/s, ~0.1 s each): three cases (head_on, gap x 2 widths) x 3 seeds x 3 laws.
SMALL = """
name = "small"
laws = ["expansion_rate", "angular_width", "distance"]
seeds = 3
[[generators]]
kind = "head_on"
[generators.params]
length_m = 100.0
speed = 5.0
[[generators]]
kind = "gap"
[generators.params]
length_m = 100.0
speed = 5.0
gap_m = [30.0, 60.0]
[levels.nominal]
"""


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _rows(path: Path) -> list[list[str]]:
    """The table's header and rows, sorted, without the measured (run-dependent) columns: the law's wall time per
    decision differs between any two runs and engines; every other column is compared bit for bit."""
    with open(path, newline="") as f:
        header, *body = list(csv.reader(f))
    keep = [i for i, name in enumerate(header) if name not in NONDETERMINISTIC_COLUMNS]
    return [[header[i] for i in keep], *sorted([row[i] for i in keep] for row in body)]


@pytest.mark.parametrize(
    "text, message",
    [
        ('lawz = ["distance"]', "lawz = 'lawz' is invalid: unknown key"),
        ('laws = ["sonar"]', "laws[0] = 'sonar' is invalid"),
        ("laws = []", "laws = [] is invalid"),
        ('seeds = "ten"', "seeds = 'ten' is invalid: must be an integer >= 1"),
        ("seeds = 0", "seeds = 0 is invalid"),
        ("seed_start = -1", "seed_start = -1 is invalid"),
        ('[[generators]]\nkind = "forest"', "generators[0].kind = 'forest' is invalid: must be one of"),
        ('[[generators]]\nkind = "gap"\ncolour = 1', "generators[0].colour = 'colour' is invalid: unknown key"),
        ('[[generators]]\nkind = "gap"\n[generators.params]\ngap_m = "wide"', "generators[0].params.gap_m = 'wide'"),
        (
            '[[generators]]\nkind = "gap"\n[generators.params]\ngap_m = [10.0, -1.0]',
            "generators[0].params.gap_m = -1.0",
        ),
        ("[law_params.distance]\nc9 = 1.0", "law_params.distance.c9"),
        ('[law_params.expansion_rate]\nk_e = "big"', "law_params.expansion_rate.k_e"),
        ("[levels.windy.actuator]\nmax_yaw_acel = 1.0", "levels.windy.actuator.max_yaw_acel"),
        ("[levels.windy.actuator]\nmax_yaw_accel = -1.0", "levels.windy.actuator.max_yaw_accel = -1.0"),
        ("[levels.windy.obstacles]\nradius = 1.0", "levels.windy.obstacles"),
        ("name = 'a b'", "name = 'a b' is invalid"),
        ("seeds = [", "is not valid TOML"),
    ],
)
def test_malformed_campaign_files_rejected(tmp_path: Path, capsys, text: str, message: str) -> None:
    path = _write(tmp_path, text)
    assert main([str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_campaign_file_with_a_byte_order_mark_and_a_spaced_name(tmp_path: Path, capsys) -> None:
    """Both places that read the campaign file (the check and the run) skip the BOM and derive the same name."""
    text = 'laws = ["distance"]\nseeds = 1\n[[generators]]\nkind = "head_on"\n[generators.params]\nlength_m = 100.0\n'
    path = tmp_path / "my runs.toml"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert load_spec(path).name == "my_runs"
    assert main([str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 0, capsys.readouterr().err
    assert len(read_table(tmp_path / "out" / "my_runs.csv")) == 1


def test_bad_flags_rejected(tmp_path: Path, capsys) -> None:
    for argv in (
        ["--workers", "0"],
        ["--generator", "gap", "--set", "gap_m"],
        ["--record", "some"],
        ["--generator", "gap", "--set", "gap_width=3"],
        ["--summarize", str(tmp_path / "none.csv")],
        ["--chunk", "0"],
        ["--chunk", "some"],
        ["--chunk", "-2"],
    ):
        assert main([*argv, "--out", str(tmp_path / "out"), "--no-progress"]) == 2, argv
        assert capsys.readouterr().err.startswith("error: ")


@pytest.mark.parametrize("n, workers", [(1, 1), (7, 2), (30, 2), (225, 2), (1000, 8)])
def test_guided_chunks_cover_every_episode_once_big_first(n: int, workers: int) -> None:
    from tasks.campaign.backends import _chunks

    configs = [{"id": str(i)} for i in range(n)]
    parts = _chunks(configs, None, workers, engine="episode")
    assert [c for part in parts for c in part] == configs  # every one, once, in order
    sizes = [len(p) for p in parts]
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 1
    # Few tasks, so the per-task cost is paid rarely.
    assert len(parts) <= 2 * workers * (1 + math.log(n + 1)) + 2 * workers
    assert [len(p) for p in _chunks(configs, 4, workers)] == [4] * (n // 4) + ([n % 4] if n % 4 else [])
    # The batched engine: one chunk per worker (fewer when there are fewer episodes), every episode once.
    batched = _chunks(configs, None, workers, engine="batch")
    assert len(batched) == min(workers, n) and max(map(len, batched)) - min(map(len, batched)) <= 1
    assert sorted(c["id"] for part in batched for c in part) == sorted(c["id"] for c in configs)


def test_common_random_numbers_and_stable_ids(tmp_path: Path) -> None:
    spec = load_spec(_write(tmp_path, SMALL))
    configs = expand(spec)
    assert len(configs) == 3 * 3 * 3 and len({c["id"] for c in configs}) == len(configs)
    by_case: dict = {}
    for c in configs:
        by_case.setdefault((c["generator"], repr(c["gen"]), c["seed"]), []).append(build_scenario(c))
    for scenarios in by_case.values():  # every law flies the very same scenario
        assert len(scenarios) == 3 and all(s == scenarios[0] for s in scenarios)
    assert [c["id"] for c in expand(load_spec(_write(tmp_path, SMALL, "d.toml")))] == [c["id"] for c in configs]


@pytest.fixture(scope="module")
def reference_table(tmp_path_factory) -> Path:
    """The uninterrupted run, in process, one worker."""
    tmp = tmp_path_factory.mktemp("ref")
    spec = spec_from_dict({**__import__("tomllib").loads(SMALL)})
    written, total = run_campaign(expand(spec), tmp / "small.csv")
    assert written == total == 27
    return tmp / "small.csv"


def test_resume_after_sigkill(tmp_path: Path, reference_table: Path) -> None:
    campaign = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    table = out / "small.csv"
    # Chunks of 3: rows reach the table a few at a time (one batched chunk of all 27 lands at once, so a kill after
    # the 5th row could come too late; the results do not depend on the chunking).
    cmd = [sys.executable, "-m", "tasks.campaign", str(campaign), "--out", str(out), "--no-progress", "--chunk", "3"]
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            if table.exists() and table.read_text().count("\n") >= 1 + 5:  # header + 5 episodes
                break
            time.sleep(0.05)
        else:
            pytest.fail("the campaign wrote no episodes within 60 s")
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    partial = read_table(table)
    assert 5 <= len(partial) < 27, "killed too late to test resuming"
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"{27 - len(partial)} episodes run, 27 in" in done.stdout
    ids = [r["id"] for r in read_table(table)]
    assert len(ids) == len(set(ids)) == 27  # nothing lost, nothing duplicated
    assert _rows(table) == _rows(reference_table)  # same as the uninterrupted run
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert "0 episodes run, 27 in" in again.stdout


def test_partial_last_line_is_cut(tmp_path: Path, reference_table: Path) -> None:
    table = tmp_path / "small.csv"
    lines = reference_table.read_text().splitlines(keepends=True)
    table.write_text("".join(lines[:4]) + lines[4][:25])  # a kill in the middle of a row
    spec = spec_from_dict(__import__("tomllib").loads(SMALL))
    written, total = run_campaign(expand(spec), table)
    assert (written, total) == (24, 27)
    assert _rows(table) == _rows(reference_table)


def test_local_pool_matches_in_process(tmp_path: Path, reference_table: Path) -> None:
    spec = spec_from_dict(__import__("tomllib").loads(SMALL))
    run_campaign(expand(spec), tmp_path / "small.csv", workers=2, chunk=3)
    assert _rows(tmp_path / "small.csv") == _rows(reference_table)


def test_ray_backend_matches_local_pool(tmp_path: Path, reference_table: Path) -> None:
    ray = pytest.importorskip("ray")
    from tasks.campaign.backends import local_ray

    spec = spec_from_dict(__import__("tomllib").loads(SMALL))
    with local_ray(2):
        # Its session files are in a folder of its own, not /tmp/ray, and removed with it.
        session = Path(ray._private.worker.global_worker.node.get_session_dir_path())
        assert session.parent.name.startswith("uav-mj-ray-") and session.is_dir()
        run_campaign(expand(spec), tmp_path / "small.csv", backend="ray", workers=2, chunk=3)
    assert not session.parent.exists()
    assert _rows(tmp_path / "small.csv") == _rows(reference_table)


# Enough episodes to be still running when killed.
MANY = SMALL.replace("seeds = 3", "seeds = 400")


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_workers_exit_when_the_driver_is_killed(tmp_path: Path, backend: str) -> None:
    """kill -9 of the driver alone: every process it started (forkserver, workers, resource tracker; Ray's daemons
    and agents) is gone soon after, instead of living on re-parented to init."""
    psutil = pytest.importorskip("psutil")
    if backend == "ray":
        pytest.importorskip("ray")
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "tasks.campaign",
        str(_write(tmp_path, MANY)),
        "--out",
        str(out),
        "--workers",
        "2",
        "--backend",
        backend,
        "--chunk",
        "1",
        "--no-progress",
    ]  # chunk 1: rows appear at once
    driver = subprocess.Popen(
        cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    started: list = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (
            (out / "small.csv").exists() and (out / "small.csv").read_text().count("\n") >= 1 + 2
        ):
            time.sleep(0.05)
        started = psutil.Process(driver.pid).children(recursive=True)
        assert len(started) >= 3, started  # the pool's processes, or Ray's, are up and working
        driver.kill()  # the driver only, not its process group
        driver.wait(30)
        gone, alive = psutil.wait_procs(started, timeout=30)
        assert alive == [], [(p.pid, p.name()) for p in alive]
    finally:
        driver.kill()
        for p in started:
            try:
                p.kill()
            except psutil.Error:
                pass


def test_summarize_prints_rates(tmp_path: Path, reference_table: Path, capsys) -> None:
    assert main(["--summarize", str(reference_table)]) == 0
    out = capsys.readouterr().out
    assert "gap nominal gap_m=30.0" in out and "success %" in out and "distance - expansion_rate" in out


def test_validation_error_type() -> None:
    with pytest.raises(ValidationError):
        spec_from_dict({"seeds": True})


def test_scenario_round_trip_keeps_every_task() -> None:
    """Levels are applied through scenario_to_dict -> scenario_from_dict; that path must change nothing."""
    from tasks.campaign.spec import apply_overrides, scenario_to_dict
    from tasks.registry import TASKS
    from uav_mj.scenario import scenario_from_dict

    for scenario in TASKS.values():
        assert scenario_from_dict(scenario_to_dict(scenario)) == scenario
        assert apply_overrides(scenario, {}, seed=0).obstacles == scenario.obstacles


def test_repeated_sweep_value_rejected() -> None:
    with pytest.raises(ValidationError, match="must not repeat a value"):
        spec_from_dict({"generators": [{"kind": "gap", "params": {"gap_m": [20.0, 20.0]}}]})


def test_batch_engine_matches_episode_engine(tmp_path: Path, reference_table: Path) -> None:
    pytest.importorskip("uav_mj.batch")
    spec = spec_from_dict(__import__("tomllib").loads(SMALL))
    run_campaign(expand(spec), tmp_path / "small.csv", engine="batch", chunk=9)
    assert _rows(tmp_path / "small.csv") == _rows(reference_table)


def test_list_shows_every_generator_with_units(capsys) -> None:
    from tasks.generators import GENERATORS

    assert main(["--list"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {kind} " in out for kind in GENERATORS) and "density_per_km2 = 100.0 [1/km^2]" in out


def test_record_failures_writes_rrd_only_for_failures(tmp_path: Path) -> None:
    spec = spec_from_dict(
        {
            "name": "rec",
            "laws": ["expansion_rate", "distance"],
            "seeds": 1,
            "generators": [{"kind": "head_on", "params": {"length_m": 100.0, "speed": 5.0}}],
        }
    )
    run_campaign(expand(spec), tmp_path / "rec.csv", record="failures", record_dir=str(tmp_path / "rrd"))
    rows = {r["law"]: r for r in read_table(tmp_path / "rec.csv")}
    assert rows["distance"]["success"] == "false" and Path(rows["distance"]["recording"]).stat().st_size > 0
    assert rows["expansion_rate"]["success"] == "true" and rows["expansion_rate"]["recording"] == ""
    assert len(list((tmp_path / "rrd").glob("*.rrd"))) == 1


def test_wind_levels_apply_with_the_episode_seed() -> None:
    spec = spec_from_dict(
        {
            "seeds": 2,
            "generators": [{"kind": "head_on"}],
            "levels": {"calm": {}, "gusty": {"wind": {"mean": [0.0, 1.0], "turbulence": "light"}}},
        }
    )
    gusty = [c for c in expand(spec) if c["level"] == "gusty"]
    scenarios = [build_scenario(c) for c in gusty]
    for c, s in zip(gusty, scenarios):
        assert s.wind.turbulence == "light" and s.wind.mean == (0.0, 1.0) and s.seed == c["seed"]
    by_seed: dict = {}
    for c, s in zip(gusty, scenarios):
        by_seed.setdefault(c["seed"], set()).add(s)
    assert all(len(v) == 1 for v in by_seed.values())  # every law: the same scenario, wind and seed
    with pytest.raises(ValidationError, match="levels.bad.wind.turbulence"):
        spec_from_dict({"levels": {"bad": {"wind": {"turbulence": "hurricane"}}}})


DISTURBED = """
name = "disturbed"
laws = ["expansion_rate", "angular_width", "distance"]
seeds = 2
[[generators]]
kind = "random_field"
[generators.params]
length_m = 200.0
speed = 5.0
density_per_km2 = 150.0
half_width_m = 100.0
clear_radius_m = 20.0
radius_max_m = 15.0
[[generators]]
kind = "moving_cylinders"
[generators.params]
length_m = 150.0
speed = 5.0
count = 2.0
[levels.calm]
[levels.everything.wind]
mean = [0.5, 1.0]
turbulence = "light"
gusts = [{start_s = 5.0, duration_s = 4.0, amplitude = [0.0, 1.5]}]
[levels.everything.actuator]
lag_s = 0.2
delay_s = 0.1
max_bank_deg = 40.0
[levels.everything.sensor]
bearing_noise_deg = 0.5
width_noise_deg = 0.05
latency_s = 0.1
dropout_prob = 0.1
rate_hz = 10.0
estimator = "kalman"
[levels.windowed.sensor]
estimator = "least_squares"
estimator_window_s = 2.0
rate_hz = 5.0
"""


def test_a_disturbed_campaign_gives_the_same_table_on_both_engines(tmp_path: Path) -> None:
    """Wind, lag, delay, bank limit, sensor errors, sensor rates, non-default estimators and moving cylinders, all
    in one campaign: the batched engine's table equals the episode engine's, every deterministic column bit for bit
    (`_rows` leaves out the measured wall time of the law, which no two runs share)."""
    configs = expand(spec_from_dict(__import__("tomllib").loads(DISTURBED)))
    run_campaign(configs, tmp_path / "batch.csv", engine="batch", chunk=18)
    run_campaign(configs, tmp_path / "episode.csv", engine="episode")
    batch, episode = _rows(tmp_path / "batch.csv"), _rows(tmp_path / "episode.csv")
    assert batch == episode and len(batch) == 1 + len(configs) == 1 + 36
    outcomes = {row[batch[0].index("outcome")] for row in batch[1:]}
    assert len(outcomes) >= 2, outcomes  # not a vacuous table: episodes end in different ways

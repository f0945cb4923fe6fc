"""Shared test setup: headless rendering and no usage analytics, set before anything imports mujoco or rerun.

Fixtures:
- `paper_runs`: full episodes of every task in `tasks.registry.TASKS` under every law in `controllers.registry.LAWS`
  (default parameters), each flown once per test session on demand and shared by test_invariants and test_oracle.
"""

from __future__ import annotations

import os

# Must happen before the first `import mujoco` / `import dm_control` anywhere in the session (MuJoCo 4 picks
# its GL backend at import time; unset, glfw fails without a DISPLAY). CI=1 keeps rerun's CLI from phoning home.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("CI", "1")

from dataclasses import dataclass, field  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

# The tests that each take more than ~1.5 s (measured with --durations on 2 cores): `make test-fast` deselects them
# (`-m "not slow"`, the edit loop, ~2 minutes); `make test` and CI run everything. Tests that use `paper_runs`
# are slow too.
SLOW = (
    "tests/test_api.py::test_fly_gives_the_summary_the_cli_writes",
    "tests/test_api.py::test_the_readme_python_example_runs",
    "tests/test_baselines.py::test_oracle_vo_flies_clear_of_movers_that_straight_flight_hits",
    "tests/test_baselines.py::test_tau_saccade_starts_on_the_step_tau_drops_below_tau_c_in_flight",
    "tests/test_batch.py::test_a_huge_time_limit_costs_memory_only_for_the_steps_flown",
    "tests/test_batch.py::test_batch_matches_single_episodes_bit_for_bit",
    "tests/test_batch.py::test_lanes_that_take_the_next_episode_give_the_same_records",
    "tests/test_batch.py::test_one_policy_for_all_and_law_params_pairs_are_equivalent",
    "tests/test_batch.py::test_physics_errors_drop_out_with_the_single_path_record",
    "tests/test_batch.py::test_results_do_not_depend_on_threads_or_on_the_batch",
    "tests/test_batch.py::test_the_random_cases_are_not_vacuous",
    "tests/test_campaign.py::test_a_disturbed_campaign_gives_the_same_table_on_both_engines",
    "tests/test_campaign.py::test_local_pool_matches_in_process",
    "tests/test_campaign.py::test_ray_backend_matches_local_pool",
    "tests/test_campaign.py::test_resume_after_sigkill",
    "tests/test_campaign.py::test_workers_exit_when_the_driver_is_killed",
    "tests/test_cli.py::test_connect_to_a_stopped_viewer_flies_and_writes_both_files",
    "tests/test_cli.py::test_connect_to_no_viewer_flies_and_writes_both_files",
    "tests/test_cli.py::test_controller_all_writes_one_recording_and_a_summary_per_law",
    "tests/test_cli.py::test_ctrl_c_at_any_stage_leaves_no_output",
    "tests/test_cli.py::test_rendered_run_reports_camera_and_perception",
    "tests/test_cli.py::test_spawn_without_a_display_flies_and_writes_both_files",
    "tests/test_closed_form.py::test_moving_cylinders_of_random_heading_are_met_at_the_kinetic_rate",
    "tests/test_closed_form.py::test_straight_flight_through_a_poisson_field_survives_with_the_linear_contact_distribution",
    "tests/test_closed_form.py::test_tau_saccade_clears_a_cylinder_dead_ahead_iff_the_last_moment_formula_says_so",
    "tests/test_closed_form.py::test_theta_over_theta_dot_tends_to_range_over_closing_speed_on_every_estimator",
    "tests/test_closed_loop_rendered.py::test_defaults_fly_two_obstacles_like_the_geometric_camera",
    "tests/test_closed_loop_rendered.py::test_rendered_camera_flies_the_paper_scenarios_like_the_geometric_one",
    "tests/test_closed_loop_rendered.py::test_rendered_episodes_are_bit_identical_and_recorded_with_the_camera",
    "tests/test_closed_loop_rendered.py::test_size_error_does_not_change_the_rendered_flight",
    "tests/test_disturbances.py::test_same_seed_reproduces_an_episode_with_turbulence_bit_identically",
    "tests/test_expansion.py::test_noisy_approach_bias_and_rmse_within_documented_bounds",
    "tests/test_expansion.py::test_receding_obstacle_gives_negative_rates",
    "tests/test_gym_env.py::test_the_learning_tasks_are_flown_by_the_paper_laws",
    "tests/test_invariants.py::test_full_episode_observations_and_record",
    "tests/test_invariants.py::test_rerun_after_a_terminated_episode_is_bit_identical",
    "tests/test_laws.py::test_mirrored_scene_mirrors_the_command",
    "tests/test_leaderboard.py::test_a_partial_table_or_another_protocol_is_refused",
    "tests/test_leaderboard.py::test_the_protocol_flown_gives_a_valid_leaderboard",
    "tests/test_moving.py::test_batch_matches_single_episodes_with_moving_cylinders",
    "tests/test_moving.py::test_gallery_collides_without_avoidance_and_is_avoided_by_expansion_rate",
    "tests/test_moving.py::test_moving_cases_are_not_vacuous",
    "tests/test_moving.py::test_rendered_closed_loop_measures_the_moving_cylinder_without_bias",
    "tests/test_oracle.py::test_open_loop_track_matches_ideal_kinematics",
    "tests/test_quiet.py::test_campaign_workers_print_no_glfw_warning",
    "tests/test_quiet.py::test_geometric_run_prints_no_glfw_warning",
    "tests/test_recording.py::test_comparison_overlays_the_laws",
    "tests/test_recording.py::test_controller_all_streams_each_law_live",
    "tests/test_recording.py::test_live_stream_does_not_change_the_episode",
    "tests/test_recording.py::test_live_stream_to_a_viewer_that_stops_answering_is_bounded",
    "tests/test_recording.py::test_paper_recordings_are_small_at_the_defaults",
    "tests/test_recording.py::test_receiver_works_with_sigint_ignored_here",
    "tests/test_report.py::test_check_figures",
    "tests/test_report.py::test_figure_and_campaign_plots",
    "tests/test_sensor_errors.py::test_every_lane_is_bit_identical_alone_and_in_a_batch",
    "tests/test_vector_env.py::test_vector_env_equals_single_envs_on_every_feature",
    "tests/test_vector_env.py::test_vector_env_equals_single_envs_through_autoresets",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    slow = pytest.mark.slow
    found: set[str] = set()
    files = set()
    for item in items:
        base = item.nodeid.split("[")[0]
        files.add(base.split("::")[0])
        if base in SLOW:
            item.add_marker(slow)
            found.add(base)
        elif "paper_runs" in getattr(item, "fixturenames", ()):  # flies every task under every law once
            item.add_marker(slow)
    stale = [t for t in SLOW if t.split("::")[0] in files and t not in found]
    whole_suite = not config.option.file_or_dir and not config.getoption("keyword")
    if stale and whole_suite:
        raise pytest.UsageError(f"conftest.SLOW names tests that do not exist: {', '.join(stale)}")


# Every this-many control steps, the `paper_runs` episodes keep a copy of the observation the policy saw.
OBSERVATION_SAMPLE_EVERY = 97


@dataclass
class PaperRun:
    """One finished episode, the environment that flew it, and a sample of the observations seen on the way."""

    task: str
    law: str
    env: Any  # dm_control control.Environment (wrapped policy)
    record: Any  # uav_mj.outputs.record.EpisodeRecord
    observations: list[dict[str, np.ndarray]] = field(default_factory=list)


class PaperRuns:
    """Lazily flies (task, law) episodes, once each; `runs[task, law]`."""

    def __init__(self) -> None:
        self._cache: dict[tuple[str, str], PaperRun] = {}

    def __getitem__(self, key: tuple[str, str]) -> PaperRun:
        if key not in self._cache:
            self._cache[key] = self._fly(*key)
        return self._cache[key]

    @staticmethod
    def _fly(task: str, law_name: str) -> PaperRun:
        from controllers.registry import LAWS
        from tasks.registry import TASKS
        from uav_mj.env import make_environment
        from uav_mj.episode import run_episode

        law = LAWS[law_name]
        env = make_environment(TASKS[task], law.policy(law.Params()))
        run = PaperRun(task, law_name, env, None)

        def sample(builder) -> None:  # reads the observation only; never touches the simulation
            if builder.rows % OBSERVATION_SAMPLE_EVERY == 0:
                run.observations.append({k: np.array(v, copy=True) for k, v in env.task.observation.as_dict().items()})

        run.record = run_episode(env, on_step=sample)
        return run


@pytest.fixture(scope="session")
def paper_runs() -> PaperRuns:
    return PaperRuns()

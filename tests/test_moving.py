"""Moving cylinders (constant velocity): scenario keys, the sensor's truth, the MuJoCo mocap bodies, collisions and
metrics of the relative motion (against closed forms), the batched path, the rendered camera, the recording and the
`moving_cylinders` generator."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_batch import assert_records_identical
from test_recording import _read, _settle, _vec2, viewer  # noqa: F401 - viewer is a fixture

from controllers.registry import LAWS
from tasks.generators import generate, make_params
from tasks.moving import GALLERY
from uav_mj.batch import run_batch
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.errors import ValidationError
from uav_mj.outputs import rrd as recording
from uav_mj.outputs.live import LiveStream
from uav_mj.outputs.metrics import evaluate
from uav_mj.outputs.rrd import save_recording
from uav_mj.scenario import Goal, Obstacle, Scenario, SensorSpec, Sim, Uav, scenario_from_dict
from uav_mj.sensing.camera import true_geometry
from uav_mj.sensing.cubemap import CubemapCamera
from uav_mj.world import build, obstacle_geom_name

SPEED = 3.0  # m/s, the UAV's airspeed in the hand-made scenes below


def straight(obstacles, length=300.0, time_limit_s=None, **kw) -> Scenario:
    """The UAV flies east from (0, 0) at SPEED; with a zero command it keeps a straight line."""
    return Scenario(
        name="moving_test",
        goal=Goal(position=(length, 0.0), radius=2.0),
        uav=Uav(speed=SPEED),
        obstacles=tuple(obstacles),
        sim=Sim(time_limit_s=time_limit_s),
        **kw,
    )


def fly_straight(scenario: Scenario):
    return run_episode(make_environment(scenario), agent=lambda obs: 0.0)


def closest_approach(p0, w) -> tuple[float, float]:
    """Minimum over t >= 0 of |p0 + w t| and the time it occurs (closed form)."""
    p0, w = np.asarray(p0, float), np.asarray(w, float)
    t = max(0.0, -float(p0 @ w) / float(w @ w))
    return float(np.hypot(*(p0 + w * t))), t


# ------------------------------------------------------------------------------------------------- scenario


def test_velocity_key_is_read_and_checked() -> None:
    data = {
        "goal": {"position": [100.0, 0.0]},
        "obstacles": [{"position": [50.0, -40.0], "radius": 5.0, "velocity": [0.0, 1.5]}],
    }
    s = scenario_from_dict(data)
    assert s.obstacles[0].velocity == (0.0, 1.5) and s.obstacles[0].moving and s.moving_obstacles
    data["obstacles"][0]["velocity"] = [0.0, float("inf")]
    with pytest.raises(ValidationError) as info:
        scenario_from_dict(data)
    assert info.value.field == "obstacles[0].velocity[1]"
    data["obstacles"][0]["velocity"] = [1.0]
    with pytest.raises(ValidationError) as info:
        scenario_from_dict(data)
    assert info.value.field == "obstacles[0].velocity" and "m/s" in info.value.allowed
    assert not straight([Obstacle(position=(100.0, 50.0), radius=5.0)]).moving_obstacles


# ------------------------------------------------------------------------------------------------- sensor


def test_width_rate_is_the_derivative_along_the_relative_motion() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        p, v = rng.uniform(-100, 100, 2), rng.uniform(-5, 5, 2)
        c, u = rng.uniform(-300, 300, (3, 2)), rng.uniform(-5, 5, (3, 2))
        r = rng.uniform(1.0, 20.0, 3)
        if (np.hypot(*(c - p).T) < 2 * r).any():
            continue
        _, _, _, rate = true_geometry(p, v, c, r, u)
        h = 1e-3
        plus = true_geometry(p + v * h, v, c + u * h, r, u)[2]
        minus = true_geometry(p - v * h, v, c - u * h, r, u)[2]
        np.testing.assert_allclose(rate, (plus - minus) / (2 * h), rtol=1e-5, atol=1e-12)
        # Only the relative velocity matters.
        np.testing.assert_allclose(true_geometry(p, v - u[0], c[:1], r[:1])[3], rate[:1], rtol=1e-12)


# ------------------------------------------------------------------------------------------------- world, task


def test_mocap_bodies_follow_the_obstacles_and_the_record_matches() -> None:
    mover = Obstacle(position=(150.0, -100.0), radius=5.0, velocity=(0.3, 2.0), name="mover")
    stander = Obstacle(position=(200.0, 60.0), radius=5.0, name="stander")
    scenario = straight([mover, stander], time_limit_s=20.0)
    world = build(scenario)
    assert world.moving and list(world.obstacle_mocap >= 0) == [True, False]
    env = make_environment(scenario)
    env.reset()
    task, physics = env.task, env.physics
    geom = physics.model.geom(obstacle_geom_name("mover")).id
    for _ in range(50):
        env.step(np.zeros(1))
        t = physics.data.time
        want = np.array([[150.0 + 0.3 * t, -100.0 + 2.0 * t], [200.0, 60.0]])
        np.testing.assert_allclose(task.obstacle_xy, want, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(physics.data.mocap_pos[0, :2], task.obstacle_xy[0])
        np.testing.assert_array_equal(physics.data.geom_xpos[geom, :2], task.obstacle_xy[0])  # poses updated
    record = fly_straight(scenario)
    centres = record.obstacle_xy
    np.testing.assert_allclose(
        record.true_distance, np.hypot(*(centres - record.xy[:, None, :]).transpose(2, 0, 1)), rtol=1e-12
    )
    np.testing.assert_array_equal(centres[:, 1], np.broadcast_to([200.0, 60.0], (len(record.time), 2)))


def test_a_crossing_cylinder_is_hit_when_and_where_the_closed_form_says() -> None:
    # It reaches (150, 0) at t = 50 s, when the UAV, flying straight, does: a collision at |rel| = 5 + 5 m.
    crossing = Obstacle(position=(150.0, -100.0), radius=5.0, velocity=(0.0, 2.0), name="crossing")
    record = fly_straight(straight([crossing]))
    assert record.outcome == "collision"
    # rel(t) = (3 t - 150, 100 - 2 t); first |rel| = 10: 13 t^2 - 1300 t + 32400 = 0.
    t_hit = (1300.0 - math.sqrt(1300.0**2 - 4 * 13 * 32400.0)) / 26.0
    period = straight([]).sim.control_period_s
    assert t_hit <= record.time[-1] < t_hit + period + 1e-9
    # Standing at its start it is never touched.
    standing = fly_straight(straight([replace(crossing, velocity=(0.0, 0.0))]))
    assert standing.outcome == "reached_goal"


def test_a_fast_cylinder_between_two_samples_is_still_hit() -> None:
    # 400 m/s north: 20 m per control step, so both ends of the step are 10 m from it, outside the 6 m collision
    # distance, while the relative chord passes through it: it crosses the UAV's path mid-step, at t = 30.025 s.
    t_cross = 30.025
    fast = Obstacle(position=(SPEED * t_cross, -400.0 * t_cross), radius=1.0, velocity=(0.0, 400.0), name="fast")
    record = fly_straight(straight([fast], time_limit_s=60.0))
    assert record.outcome == "collision"
    ends = np.hypot(*(record.xy - record.obstacle_xy[:, 0]).T)
    assert ends.min() > 6.0  # no sample was inside: only the chord check sees it
    assert evaluate(record).obstacles[0].min_distance_m <= 6.0


def test_min_distance_and_side_against_the_closed_form() -> None:
    # The cylinder crosses behind the UAV (it arrives 20 s late): no collision, a closest approach in between.
    late = Obstacle(position=(150.0, -140.0), radius=5.0, velocity=(0.0, 2.0), name="late")
    record = fly_straight(straight([late]))
    assert record.outcome == "reached_goal"
    p0 = np.array([0.0, 0.0]) - np.array(late.position)  # the UAV relative to the cylinder at t = 0
    w = np.array([SPEED, 0.0]) - np.array(late.velocity)
    want, t_star = closest_approach(p0, w)
    m = evaluate(record).obstacles[0]
    assert m.min_distance_m == pytest.approx(want, abs=1e-4)
    assert m.min_clearance_m == pytest.approx(want - 5.0, abs=1e-4)
    rel = p0 + w * t_star
    cross = w[0] * -rel[1] - w[1] * -rel[0]  # the centre's side of the relative track
    assert m.passed_on == ("left" if cross > 0 else "right")


# ------------------------------------------------------------------------------------------------- laws, batch


@pytest.fixture(scope="module")
def moving_campaign():
    p = make_params("moving_cylinders", {"count": 2.0})
    scenarios = [generate("moving_cylinders", p, seed) for seed in range(6)]
    policies = [(LAWS[name], LAWS[name].Params()) for name in sorted(LAWS)]
    cases = [(s, law) for s in scenarios for law in policies]
    batched = run_batch([s for s, _ in cases], [law for _, law in cases])
    return cases, batched


def test_batch_matches_single_episodes_with_moving_cylinders(moving_campaign) -> None:
    cases, batched = moving_campaign
    for (scenario, (law, params)), record in zip(cases, batched):
        assert_records_identical(record, run_episode(make_environment(scenario, law.policy(params))))


def test_moving_cases_are_not_vacuous(moving_campaign) -> None:
    cases, batched = moving_campaign
    assert {"reached_goal", "collision"} <= {r.outcome for r in batched}
    assert all(s.moving_obstacles for s, _ in cases)


@pytest.mark.parametrize("task", [s.name for s in GALLERY])
def test_gallery_collides_without_avoidance_and_is_avoided_by_expansion_rate(task: str) -> None:
    scenario = {s.name: s for s in GALLERY}[task]
    assert fly_straight(scenario).outcome == "collision"
    law = LAWS["expansion_rate"]
    record = run_episode(make_environment(scenario, law.policy(law.Params())))
    assert record.outcome == "reached_goal"
    assert evaluate(record).obstacles[0].min_clearance_m > scenario.uav.safety_radius


# ------------------------------------------------------------------------------------------------- rendered camera


def test_rendered_camera_sees_a_moving_cylinder_where_it_is() -> None:
    scenario = Scenario(
        goal=Goal(position=(5000.0, 0.0)),
        sensor=SensorSpec(mode="rendered"),
        obstacles=(
            Obstacle(position=(100.0, 0.0), radius=20.0, velocity=(0.0, 5.0), name="mover"),
            Obstacle(position=(-300.0, 0.0), radius=20.0, name="stander"),
        ),
    )
    world = build(scenario)
    camera = CubemapCamera(world.model, world.obstacle_geoms, scenario.sensor.resolution)
    pixel = 2.0 / scenario.sensor.resolution  # rad, the largest column (a face centre)
    try:
        for t in (0.0, 10.0, 30.0):  # the mover at (100, 0), (100, 50), (100, 150)
            centre = np.array([100.0, 5.0 * t])
            visible, bearing, width = camera.measure(np.zeros(3), world.obstacle_mocap[:1], centre[None])
            assert visible.all()
            assert bearing[0] == pytest.approx(math.atan2(centre[1], centre[0]), abs=pixel)
            assert width[0] == pytest.approx(2.0 * math.asin(20.0 / np.hypot(*centre)), abs=pixel)
            assert abs(bearing[1]) == pytest.approx(math.pi, abs=pixel)  # the standing one stays behind
    finally:
        camera.close()


def test_rendered_closed_loop_measures_the_moving_cylinder_without_bias() -> None:
    scenario = {s.name: s for s in GALLERY}["crossing_cylinder"]
    # The first 150 s (750 frames; the mover comes 45 m north): rendering is the slow part.
    scenario = replace(scenario, sensor=SensorSpec(mode="rendered"), sim=Sim(time_limit_s=150.0))
    law = LAWS["expansion_rate"]
    record = run_episode(make_environment(scenario, law.policy(law.Params())))
    seen = evaluate(record).obstacles[0].perception
    assert seen.frames > 700
    tenth_pixel_deg = 0.1 * math.degrees(2.0 / scenario.sensor.resolution)  # a static cylinder's bias is smaller
    assert abs(seen.width_bias_deg) < tenth_pixel_deg and abs(seen.bearing_bias_deg) < tenth_pixel_deg


# ------------------------------------------------------------------------------------------------- recording


def test_recording_moves_the_cylinders(tmp_path) -> None:
    mover = Obstacle(position=(150.0, -100.0), radius=5.0, velocity=(0.0, 2.0), estimated_radius=8.0, name="mover")
    stander = Obstacle(position=(200.0, 60.0), radius=5.0, name="stander")
    record = fly_straight(straight([mover, stander], time_limit_s=30.0))
    path = save_recording(record, tmp_path / "moving.rrd", controller="none", params={})
    data = _read(path)
    rows = recording._map_rows(record)
    centres = _vec2(data["/world/obstacles"], "Ellipses2D:centers").reshape(len(rows), 2, 2)
    want = record.obstacle_xy[rows] * [1.0, -1.0]  # display frame: y negated
    np.testing.assert_allclose(centres, want, rtol=1e-6, atol=1e-4)
    assert centres[-1, 0, 1] < centres[0, 0, 1] - 50.0  # the mover went north (up on screen)
    prior = _vec2(data["/world/obstacles/mover/assumed"], "Ellipses2D:centers")
    np.testing.assert_allclose(prior, want[:, 0], rtol=1e-6, atol=1e-4)
    strips = [
        b.column("LineStrips2D:strips")
        for b in data["/world/obstacles/tracks"]
        if "LineStrips2D:strips" in b.schema.names
    ]
    track = np.array(strips[0].flatten().flatten().flatten().to_pylist()).reshape(-1, 2)
    np.testing.assert_allclose(track, want[:, 0], rtol=1e-6, atol=1e-4)
    assert "/world/obstacles/stander/assumed" not in data


def test_live_stream_moves_the_cylinders(viewer) -> None:  # noqa: F811 - the imported fixture
    url, out, proc = viewer
    mover = Obstacle(position=(150.0, -100.0), radius=5.0, velocity=(0.0, 2.0), name="mover")
    scenario = straight([mover], time_limit_s=20.0)
    with LiveStream(scenario, connect=url, decimation=20) as live:
        record = run_episode(make_environment(scenario), agent=lambda obs: 0.0, on_step=live)
    _settle(out)
    proc.send_signal(2)  # SIGINT: the receiver writes what it got
    proc.wait(10)
    batches = [b for b in _read(out)["/world/obstacles"] if "sim_time" in b.schema.names]
    t = np.concatenate([b.column("sim_time").to_numpy().astype("int64") for b in batches]) / 1e9
    centres = np.concatenate([_vec2([b], "Ellipses2D:centers") for b in batches])
    assert len(t) == live.rows_logged
    want = np.column_stack([np.full_like(t, 150.0), -(-100.0 + 2.0 * t)])  # display frame: y negated
    np.testing.assert_allclose(centres, want, rtol=1e-6, atol=1e-3)
    assert record.outcome == "timeout"


# ------------------------------------------------------------------------------------------------- generator


def test_generator_puts_every_cylinder_on_a_collision_course() -> None:
    p = make_params("moving_cylinders", {"count": 3.0, "miss_max_m": 4.0})
    for seed in range(40):
        s = generate("moving_cylinders", p, seed)
        assert len(s.obstacles) == 3 and s.moving_obstacles
        for o in s.obstacles:
            v = np.array(o.velocity)
            speed = float(np.hypot(*v))
            assert p.speed_min_mps <= speed <= p.speed_max_mps
            angle = math.degrees(abs(math.atan2(v[1], v[0])))
            assert p.crossing_min_deg - 1e-9 <= angle <= p.crossing_max_deg + 1e-9
            # It is at the encounter point (x, y) when the straight-flying UAV reaches x, i.e. at T = x / V:
            # x = x0 + vx x / V gives x; then |y| <= miss_max_m and x lies in the encounter band.
            x = o.position[0] / (1.0 - v[0] / s.uav.speed)
            y = o.position[1] + v[1] * x / s.uav.speed
            assert abs(y) <= p.miss_max_m + 1e-9
            assert p.at_min * p.length_m - 1e-9 <= x <= p.at_max * p.length_m + 1e-9
            for point in (s.uav.start, s.goal.position):
                assert math.dist(o.position, point) > p.clear_radius_m + o.radius


@pytest.mark.parametrize(
    "values, field",
    [
        ({"count": 2.5}, "params.count"),
        ({"count": 0.0}, "params.count"),
        ({"crossing_max_deg": 200.0}, "params.crossing_min_deg"),
        ({"speed_min_mps": 3.0, "speed_max_mps": 1.0}, "params.speed_min_mps"),
        ({"at_max": 1.0}, "params.at_max"),
    ],
)
def test_bad_moving_params_rejected(values: dict, field: str) -> None:
    with pytest.raises(ValidationError) as info:
        make_params("moving_cylinders", values)
    assert info.value.field == field

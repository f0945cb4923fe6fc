"""The rendered spherical camera (uav_mj/sensing/cubemap.py) against geometric truth: width and bearing accuracy in
pixels at 50-1500 m, at face centres, face edges and the +-180 deg seam; occlusion and partial occlusion; an obstacle
split across two faces; the ring geometry and the extraction on synthetic rows (no GL); GL failures as one line.

Pixels: errors are expressed in the local angular pixel size at the silhouette's edges (a cubemap column spans 2/R rad
at a face centre and 1/R at a face edge). Sub-pixel placements are stratified over one pixel, so a bias is a bias and
not the luck of a draw.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uav_mj import world as world_module
from uav_mj.scenario import Goal, Obstacle, Scenario, SensorSpec
from uav_mj.sensing.cubemap import CubemapCamera, extract, pixel_size, ring_geometry

ROOT = Path(__file__).resolve().parents[1]
R = SensorSpec().resolution  # the default resolution (256 px per face)
RADIUS = 20.0
DISTANCES = (50.0, 100.0, 200.0, 400.0, 800.0, 1500.0)
# face centres (0, 90), off-centre (20, -100), face edges (+-45, 135) and the seam (180)
BEARINGS_DEG = (0.0, 20.0, 45.0, 90.0, 135.0, 180.0, -45.0, -100.0)
OFFSETS = 12  # stratified sub-pixel placements per (distance, bearing)


def scene(*obstacles: tuple[float, float, float], resolution: int = R, faces: int = 4) -> tuple[CubemapCamera, object]:
    """A world with the given (x, y, radius) cylinders and a camera on it; the UAV sits at the origin, heading east."""
    scenario = Scenario(
        goal=Goal(position=(5000.0, 0.0)),
        obstacles=tuple(Obstacle(position=(x, y), radius=r) for x, y, r in obstacles),
        sensor=SensorSpec(mode="rendered", resolution=resolution, faces=faces),
    )
    world = world_module.build(scenario)
    return CubemapCamera(world.model, world.obstacle_geoms, resolution, faces), world


def place(world, i: int, distance: float, bearing: float) -> None:
    world.model.geom_pos[world.obstacle_geoms[i], :2] = [distance * math.cos(bearing), distance * math.sin(bearing)]


QPOS0 = np.zeros(3)


@pytest.fixture(scope="module")
def single():
    camera, world = scene((100.0, 0.0, RADIUS))
    yield camera, world
    camera.close()


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def sweep(camera, world, distance: float, bearing_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Width and bearing errors (in local pixels) over stratified sub-pixel placements."""
    width = 2.0 * math.asin(RADIUS / distance)
    b0 = math.radians(bearing_deg)
    edge_px = 0.5 * (pixel_size(R, b0 + width / 2) + pixel_size(R, b0 - width / 2))
    step = float(max(pixel_size(R, b0 + width / 2), pixel_size(R, b0 - width / 2)))
    w_err, b_err = [], []
    for k in range(OFFSETS):
        b = b0 + ((k + 0.5) / OFFSETS - 0.5) * step
        place(world, 0, distance, b)
        visible, bearing, measured = camera.measure(QPOS0)
        assert visible[0]
        w_err.append((measured[0] - width) / edge_px)
        b_err.append(float(wrap(bearing[0] - b)) / edge_px)
    return np.array(w_err), np.array(b_err)


@pytest.mark.parametrize("distance", DISTANCES)
def test_rendered_width_and_bearing_match_geometry_within_a_fraction_of_a_pixel(single, distance):
    camera, world = single
    w_all, b_all = [], []
    for bearing_deg in BEARINGS_DEG:
        w, b = sweep(camera, world, distance, bearing_deg)
        assert np.all(np.abs(w) <= 1.05), (bearing_deg, w)  # each edge within half a (local) pixel
        assert np.all(np.abs(b) <= 0.55), (bearing_deg, b)
        w_all.append(w)
        b_all.append(b)
    w_all, b_all = np.concatenate(w_all), np.concatenate(b_all)
    assert abs(w_all.mean()) <= 0.1, w_all.mean()
    assert w_all.std() <= 0.5, w_all.std()
    assert abs(b_all.mean()) <= 0.1, b_all.mean()
    assert b_all.std() <= 0.5, b_all.std()


def test_obstacle_across_two_faces_and_across_the_seam(single):
    camera, world = single
    for bearing_deg, faces in ((45.0, {0, 3}), (-135.0, {1, 2}), (180.0, {2})):
        place(world, 0, 150.0, math.radians(bearing_deg))
        visible, bearing, width = camera.measure(QPOS0)
        ids = camera.ring_ids()
        cols = np.flatnonzero(ids == 0)
        assert {int(c) // R for c in cols} == faces, bearing_deg
        assert visible[0]
        assert abs(float(wrap(bearing[0] - math.radians(bearing_deg)))) < 0.5 * pixel_size(R, math.radians(45))
        assert abs(width[0] - 2 * math.asin(RADIUS / 150.0)) < pixel_size(R, math.radians(45))
    # the seam: the covered columns sit in the middle of the back face, the bearing wraps to +-pi
    place(world, 0, 150.0, math.pi - 0.01)
    assert camera.measure(QPOS0)[1][0] == pytest.approx(math.pi - 0.01, abs=0.005)
    place(world, 0, 150.0, -math.pi + 0.01)
    assert camera.measure(QPOS0)[1][0] == pytest.approx(-math.pi + 0.01, abs=0.005)


def test_body_yaw_turns_the_bearings(single):
    """The cameras are fixed to the body: the body-frame bearing is the world bearing minus the heading."""
    camera, world = single
    place(world, 0, 300.0, 0.3)
    _, bearing, _ = camera.measure(np.array([0.0, 0.0, 1.0]))
    assert float(wrap(bearing[0] - (0.3 - 1.0))) == pytest.approx(0.0, abs=0.005)
    _, bearing, _ = camera.measure(np.array([0.0, 100.0, 0.0]))  # moved north: the obstacle is now to the right
    assert bearing[0] == pytest.approx(math.atan2(300 * math.sin(0.3) - 100, 300 * math.cos(0.3)), abs=0.005)


def test_full_and_partial_occlusion():
    camera, world = scene((100.0, 0.0, 20.0), (400.0, 0.0, 20.0))
    try:
        near_half = math.asin(20.0 / 100.0)  # 11.5 deg
        far_half = math.asin(20.0 / 400.0)  # 2.9 deg
        # behind: the far one is hidden entirely
        visible, _, width = camera.measure(QPOS0)
        assert visible[0] and not visible[1] and width[1] == 0.0
        # half out from behind the near one: its visible part is what is measured
        shift = near_half  # far centre on the near one's silhouette edge
        place(world, 1, 400.0, shift)
        visible, bearing, width = camera.measure(QPOS0)
        assert visible[1]
        visible_part = (shift + far_half) - near_half
        px = 2.0 / R
        assert width[1] == pytest.approx(visible_part, abs=1.0 * px)
        assert bearing[1] == pytest.approx(near_half + visible_part / 2, abs=0.6 * px)
        assert width[0] == pytest.approx(2 * near_half, abs=1.0 * px)  # the near one is unaffected
        # in the clear
        place(world, 1, 400.0, math.radians(40.0))
        visible, bearing, width = camera.measure(QPOS0)
        assert width[1] == pytest.approx(2 * far_half, abs=1.0 * px)
        # cut in two by a thin pole in front: both parts count, the bearing is the middle of the whole
        place(world, 0, 100.0, 0.0)
        world.model.geom_size[world.obstacle_geoms[0], 0] = 2.0
        place(world, 1, 400.0, 0.0)
        visible, bearing, width = camera.measure(QPOS0)
        pole = 2 * math.asin(2.0 / 100.0)
        assert width[1] == pytest.approx(2 * far_half - pole, abs=2.0 * px)  # four edges, each within 1/2 px
        assert bearing[1] == pytest.approx(0.0, abs=0.6 * px)
    finally:
        camera.close()


def test_six_faces_measure_what_four_do():
    four, w4 = scene((300.0, 120.0, 20.0))
    six, w6 = scene((300.0, 120.0, 20.0), faces=6)
    try:
        a, b = four.measure(QPOS0), six.measure(QPOS0)
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
        assert six.image_ids().shape == (R, 6 * R)
    finally:
        four.close()
        six.close()


def test_panorama_shows_the_obstacle_where_it_is(single):
    from uav_mj.sensing.cubemap import panorama_index

    camera, world = single
    place(world, 0, 100.0, math.radians(90.0))  # to the left
    camera.measure(QPOS0)
    pano = camera.panorama(panorama_index(R, camera.width_px))
    assert pano.shape == (60, 360) and pano.dtype == np.uint8
    cols = np.flatnonzero(pano[30] == 1)  # azimuth +180 .. -180 deg left to right, 1 deg per px
    centre_az = 180.0 - (cols.mean() + 0.5)
    assert centre_az == pytest.approx(90.0, abs=1.0)
    assert len(cols) == pytest.approx(math.degrees(2 * math.asin(0.2)), abs=2)


# ---------------------------------------------------------------------------------------------------- no GL


def test_ring_geometry_is_a_continuous_circle():
    centres, boundaries = ring_geometry(64)
    spans = boundaries[:-1] - boundaries[1:]
    assert np.all(spans > 0)
    assert spans.sum() == pytest.approx(2 * np.pi, abs=1e-12)
    assert np.all(np.diff(centres) < 0)  # decreasing azimuth along the buffer row
    # face centres look at 0, -90, -180, -270 deg; columns are 2/R wide there and 1/R at the face edges
    assert spans[31] == pytest.approx(2 / 64, rel=2e-3) and spans[0] == pytest.approx(1 / 64, rel=4e-2)
    assert boundaries[64] == pytest.approx(-np.pi / 4, abs=1e-3 * np.pi / 4)


def test_extract_handles_the_ring_start_and_splits():
    r = 16
    _, boundaries = ring_geometry(r)
    ids = np.full(4 * r, -1)
    ids[[0, 1, 2, 4 * r - 2, 4 * r - 1]] = 0  # across the ring's start (+45 deg, front/left face edge)
    ids[[20, 21, 25, 26]] = 1  # cut in two by something nearer
    visible, bearing, width = extract(ids, boundaries, 3)
    assert visible.tolist() == [True, True, False]
    spans = boundaries[:-1] - boundaries[1:]
    assert width[0] == pytest.approx(spans[[0, 1, 2, 4 * r - 2, 4 * r - 1]].sum())
    assert bearing[0] == pytest.approx(0.5 * ((boundaries[4 * r - 2] + 2 * np.pi) + boundaries[3]))
    assert width[1] == pytest.approx(spans[[20, 21, 25, 26]].sum())
    assert bearing[1] == pytest.approx(0.5 * (boundaries[20] + boundaries[27]))
    assert bearing[2] == 0.0 and width[2] == 0.0


def _run(code: str, gl: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL=gl, CI="1")
    env.pop("DISPLAY", None)
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


def test_no_gl_rendered_mode_fails_in_one_line_naming_mujoco_gl(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text("[goal]\nposition = [100.0, 0.0]\n[sim]\ntime_limit_s = 2.0\n")
    cmd = (
        f"import sys; from tasks.run import main; sys.exit(main(['--scenario', {str(toml)!r}, '--out', "
        f"{str(tmp_path)!r}, '--no-record', '--sensor', 'rendered']))"
    )
    out = _run(cmd, "disable")
    assert out.returncode == 2, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "MUJOCO_GL" in lines[0] and "MUJOCO_GL=egl" in lines[0], out.stderr
    assert not list(tmp_path.glob("*.json"))
    # the geometric camera needs no GL at all
    cmd = cmd.replace(", '--sensor', 'rendered'", "")
    out = _run(cmd, "disable")
    assert out.returncode == 0, out.stderr
    assert len(list(tmp_path.glob("*.json"))) == 1


def test_geometric_mode_never_loads_the_camera_module():
    code = (
        "import sys\nfrom tasks.registry import TASKS\nfrom uav_mj.env import make_environment\n"
        "env = make_environment(TASKS['two_obstacles']); env.reset(); env.step([0.0])\n"
        "print('uav_mj.sensing.cubemap' in sys.modules)"
    )
    out = _run(code, "disable")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"

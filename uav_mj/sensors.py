"""The spherical camera: per obstacle, visible or not, its bearing and its angular width.

Backends return one type, `SensorReading`, so steering laws cannot tell which one ran. The truth fields are kept
for logging and metrics and never reach a controller.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from uav_mj.geometry import wrap_angle


class SensorReading(NamedTuple):
    """One frame, one entry per scenario obstacle (not per slot); a batch of frames has leading dims (..., N).

    Immutable; a NamedTuple rather than a frozen dataclass because one or two are made every control step and a
    tuple is several times cheaper to build.
    """

    visible: np.ndarray          # (N,) bool
    bearing: np.ndarray          # (N,) rad, world frame: the measured bearing (0 where not visible)
    width: np.ndarray            # (N,) rad: the measured angular width (0 where not visible)
    true_distance: np.ndarray    # (N,) m, centre to centre
    true_bearing: np.ndarray     # (N,) rad
    true_width: np.ndarray       # (N,) rad, 2 asin(r / d)
    true_width_rate: np.ndarray  # (N,) rad/s, d/dt of true_width along the current (relative) velocity


Geometry = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def true_geometry(position: np.ndarray, velocity: np.ndarray, obstacle_xy: np.ndarray, radius: np.ndarray,
                  obstacle_velocity: np.ndarray | None = None) -> Geometry:
    """Exact distance, bearing, width theta = 2 asin(r/d) (erratum of eq. 2) and its rate, per obstacle.

    Shapes: position, velocity (..., 2); obstacle_xy, obstacle_velocity (..., N, 2); radius (..., N) -> each
    (..., N). `obstacle_velocity` (moving obstacles; None: all standing) enters the rate through the relative
    velocity. Leading dims are a batch of episodes (uav_mj.batch); one episode has none. Every operation is
    elementwise (no BLAS dot), so an episode's values are bit-identical whether computed alone or in a batch.
    """
    rel = obstacle_xy - position[..., None, :]        # (..., N, 2)
    rx, ry = rel[..., 0], rel[..., 1]
    distance = np.hypot(rx, ry)
    bearing = np.arctan2(ry, rx)
    guarded = np.maximum(distance, 1e-12)             # one guard against d = 0 for the three divisions below
    ratio = np.minimum(radius / guarded, 1.0)
    width = 2.0 * np.arcsin(ratio)
    # Closing speed -d(dist)/dt = (rel . v)/d ; d(theta)/dt = 2 r (-d_dot) / (d^2 sqrt(1 - r^2/d^2)); zero once inside.
    inside = ratio >= 1.0
    vx, vy = velocity[..., None, 0], velocity[..., None, 1]
    if obstacle_velocity is not None:                 # the UAV's velocity relative to each obstacle
        vx, vy = vx - obstacle_velocity[..., 0], vy - obstacle_velocity[..., 1]
    closing = (rx * vx + ry * vy) / guarded
    root = np.sqrt(np.where(inside, 1.0, 1.0 - ratio * ratio))
    rate = np.where(inside, 0.0, 2.0 * radius * closing / (guarded ** 2 * root))
    return distance, bearing, width, rate


def geometric(position: np.ndarray, velocity: np.ndarray, obstacle_xy: np.ndarray, radius: np.ndarray,
              range_m: float | np.ndarray, obstacle_velocity: np.ndarray | None = None) -> SensorReading:
    """The paper's ideal camera: exact bearing and width of every obstacle within range, no occlusion.

    Shapes as `true_geometry`; `range_m` (m) broadcasts against (..., N) (a batch passes one range per obstacle).
    """
    distance, bearing, width, rate = true_geometry(position, velocity, obstacle_xy, radius, obstacle_velocity)
    visible = distance <= range_m
    return SensorReading(visible=visible, bearing=np.where(visible, bearing, 0.0),
                         width=np.where(visible, width, 0.0), true_distance=distance, true_bearing=bearing,
                         true_width=width, true_width_rate=rate)


PANORAMA_PERIOD_S = 2.0   # rendered camera: one panorama for the recording every this many seconds of sim time


class Camera:
    """The spherical camera of one episode: the scenario's backend run at the sensor rate.

    `read` is called every control step. Every `every`-th call takes a frame (geometric: exact widths within range;
    rendered: `uav_mj.camera.CubemapCamera`, imported only then, so the geometric camera never starts OpenGL); the
    calls in between hold the last frame's measurement (zero-order hold) while the truth fields stay current. On
    rendered frames every PANORAMA_PERIOD_S, `panorama` holds a segmentation panorama for the recording (else None).
    """

    def __init__(self, scenario, world) -> None:
        s = scenario.sensor
        self.spec = s
        self.every = s.every(scenario.sim.control_period_s)
        self.period_s = self.every * scenario.sim.control_period_s
        self._radius, self._range = world.obstacle_radius, s.range
        self._velocity = world.obstacle_velocity if world.moving else None
        self._backend = None
        self._panorama_index = None
        if s.rendered:
            from uav_mj.camera import CubemapCamera, panorama_index

            self._backend = CubemapCamera(world.model, world.obstacle_geoms, s.resolution, s.faces)
            self._panorama_index = panorama_index(s.resolution, self._backend.width_px)
            self._panorama_every = max(1, round(PANORAMA_PERIOD_S / self.period_s))
        self.reset()

    def reset(self) -> None:
        self._calls = 0
        self._frames = 0
        self._held: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.panorama: np.ndarray | None = None

    def read(self, data, position: np.ndarray, velocity: np.ndarray, heading: float,
             obstacle_xy: np.ndarray) -> tuple[SensorReading, bool]:
        """This control step's reading, and whether it is a new frame.

        `data`: the simulation's MjData (the rendered backend poses its cameras and the moving obstacles' mocap
        bodies from it); `obstacle_xy` (N, 2): the obstacles' centres now.
        """
        distance, bearing, width, rate = true_geometry(position, velocity, obstacle_xy, self._radius, self._velocity)
        frame = self._calls % self.every == 0
        self._calls += 1
        self.panorama = None
        if frame:
            in_range = distance <= self._range
            if self._backend is None:
                visible, measured_bearing, measured_width = in_range, bearing, width
            else:
                seen, body_bearing, measured_width = self._backend.measure(data.qpos, data.mocap_pos)
                visible = seen & in_range
                measured_bearing = wrap_angle(heading + body_bearing)
                if self._frames % self._panorama_every == 0:
                    self.panorama = self._backend.panorama(self._panorama_index)
            self._held = (visible, np.where(visible, measured_bearing, 0.0), np.where(visible, measured_width, 0.0))
            self._frames += 1
        visible, measured_bearing, measured_width = self._held if frame else (a.copy() for a in self._held)
        return SensorReading(visible=visible, bearing=measured_bearing, width=measured_width, true_distance=distance,
                             true_bearing=bearing, true_width=width, true_width_rate=rate), frame

    def close(self) -> None:
        if self._backend is not None:
            self._backend.close()

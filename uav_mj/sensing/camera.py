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

    visible: np.ndarray  # (N,) bool
    bearing: np.ndarray  # (N,) rad, world frame: the measured bearing (0 where not visible)
    width: np.ndarray  # (N,) rad: the measured angular width (0 where not visible)
    true_distance: np.ndarray  # (N,) m, centre to centre
    true_bearing: np.ndarray  # (N,) rad
    true_width: np.ndarray  # (N,) rad, 2 asin(r / d)
    true_width_rate: np.ndarray  # (N,) rad/s, d/dt of true_width along the current (relative) velocity


class Geometry(NamedTuple):
    """The exact geometry of each obstacle as seen from the UAV, per obstacle (..., N)."""

    distance: np.ndarray  # m, centre to centre
    bearing: np.ndarray  # rad, world frame
    width: np.ndarray  # rad, theta = 2 asin(r / d)
    width_rate: np.ndarray  # rad/s, theta_dot along the relative velocity


def true_geometry(
    position: np.ndarray,
    velocity: np.ndarray,
    obstacle_xy: np.ndarray,
    radius: np.ndarray,
    obstacle_velocity: np.ndarray | None = None,
) -> Geometry:
    """Exact distance, bearing, width theta = 2 asin(r/d) (erratum of eq. 2) and its rate, per obstacle.

    Shapes: position, velocity (..., 2); obstacle_xy, obstacle_velocity (..., N, 2); radius (..., N) -> each
    (..., N). `obstacle_velocity` (moving obstacles; None: all standing) enters the rate through the relative
    velocity. Leading dims are a batch of episodes (uav_mj.batch); one episode has none. Every operation is
    elementwise (no BLAS dot), so an episode's values are bit-identical whether computed alone or in a batch.
    """
    rel = obstacle_xy - position[..., None, :]  # (..., N, 2)
    rx, ry = rel[..., 0], rel[..., 1]
    distance = np.hypot(rx, ry)
    bearing = np.arctan2(ry, rx)
    guarded = np.maximum(distance, 1e-12)  # one guard against d = 0 for the three divisions below
    ratio = np.minimum(radius / guarded, 1.0)
    width = 2.0 * np.arcsin(ratio)
    # Closing speed -d(dist)/dt = (rel . v)/d ; d(theta)/dt = 2 r (-d_dot) / (d^2 sqrt(1 - r^2/d^2)); zero once inside.
    inside = ratio >= 1.0
    vx, vy = velocity[..., None, 0], velocity[..., None, 1]
    if obstacle_velocity is not None:  # the UAV's velocity relative to each obstacle
        vx, vy = vx - obstacle_velocity[..., 0], vy - obstacle_velocity[..., 1]
    closing = (rx * vx + ry * vy) / guarded
    root = np.sqrt(np.where(inside, 1.0, 1.0 - ratio * ratio))
    rate = np.where(inside, 0.0, 2.0 * radius * closing / (guarded**2 * root))
    return Geometry(distance, bearing, width, rate)


def rolled_chord(bearing: np.ndarray, width: np.ndarray, roll: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What a camera rolled by `roll` reads along its own horizon row, as if it were level (docs/fixed_wing.md).

    The row is the great circle of the body's x-y plane. Its direction at row azimuth alpha points, horizontally, at
    azimuth a with tan(a) = cos(roll) tan(alpha), so a vertical cylinder spanning the horizontal azimuths
    [b - theta/2, b + theta/2] covers the row from alpha(b - theta/2) to alpha(b + theta/2), a slanted chord:
        alpha(a) = a + delta(a),   delta(a) = atan2((1 - cos(roll)) sin(a) cos(a), cos(roll) cos(a)^2 + sin(a)^2)
    (delta is smooth in a, |delta| < pi/2, so no unwrapping is needed). Returns (apparent width, bearing offset): the
    row's width theta + delta(hi) - delta(lo) and the offset of the arc's middle, (delta(hi) + delta(lo)) / 2, to add
    to the true bearing. Shapes: bearing, width (..., N) (bearing relative to the heading), roll (...). The sign of
    the roll does not matter (the row tilts the other way, the same chord). Infinitely tall cylinders.
    """
    c = np.cos(roll)[..., None]

    def delta(a: np.ndarray) -> np.ndarray:
        sin, cos = np.sin(a), np.cos(a)
        return np.arctan2((1.0 - c) * sin * cos, c * cos * cos + sin * sin)

    low, high = delta(bearing - 0.5 * width), delta(bearing + 0.5 * width)
    return width + (high - low), 0.5 * (high + low)


PANORAMA_PERIOD_S = 2.0  # rendered camera: one panorama for the recording every this many seconds of sim time


class Camera:
    """The spherical cameras of M lanes (episodes): each lane's backend run at its sensor rate.

    `read` is called every control step. A lane takes a frame every `every[i]`-th call of its episode (geometric:
    exact widths within range; rendered: `uav_mj.sensing.cubemap.CubemapCamera`, imported only then, so the
    geometric camera never starts OpenGL; one lane at a time); in between it holds its last frame's measurement
    (zero-order hold) while the truth fields stay current. On rendered frames every PANORAMA_PERIOD_S, `panoramas`
    holds a lane's segmentation panorama for the recording.
    """

    def __init__(self, scenarios, slots: int, control_period_s: float, worlds=None) -> None:
        """`worlds[i]`: lane i's World with its obstacles (needed by rendered lanes only; None entries otherwise)."""
        self._slots = slots
        self.every = np.array([s.sensor.steps_per_frame(control_period_s) for s in scenarios], dtype=int)
        self.period_s = self.every * control_period_s
        self._range = np.array([s.sensor.range for s in scenarios], dtype=float)[:, None]
        self._backends: list = [None] * len(scenarios)
        self._mocap: list = [None] * len(scenarios)
        self._panorama_every = np.ones(len(scenarios), dtype=int)
        # Geometric lanes of a fixed wing that read the rolled row as if level (roll_compensation = false).
        self._naive = np.array(
            [s.uav.fixed_wing and not s.sensor.roll_compensation and not s.sensor.rendered for s in scenarios],
            dtype=bool,
        )
        for i, s in enumerate(scenarios):
            if s.sensor.rendered:
                from uav_mj.sensing.cubemap import CubemapCamera, panorama_index

                w = worlds[i]
                backend = CubemapCamera(
                    w.model,
                    w.obstacle_geoms,
                    s.sensor.resolution,
                    s.sensor.faces,
                    compensate_roll=s.uav.fixed_wing and s.sensor.roll_compensation,
                )
                backend.panorama_index = panorama_index(s.sensor.resolution, backend.width_px)
                self._backends[i] = backend
                moving = np.flatnonzero(w.obstacle_mocap >= 0)
                self._mocap[i] = (moving, w.obstacle_mocap[moving])  # obstacle slots, their mocap ids
                self._panorama_every[i] = max(1, round(PANORAMA_PERIOD_S / self.period_s[i]))
        self.rendered = np.array([b is not None for b in self._backends])
        self.every_step = bool((self.every == 1).all() and not self.rendered.any())  # the paper's ideal camera
        self._all = np.ones(len(scenarios), dtype=bool)
        self.reset()

    def reset(self) -> None:
        m, s = len(self.every), self._slots
        self._k = np.zeros(m, dtype=int)  # each lane's calls since its start
        self._frames = np.zeros(m, dtype=int)
        # (visible, bearing, width) of each lane's last frame
        self._held: tuple[np.ndarray, ...] = (np.zeros((m, s), dtype=bool), np.zeros((m, s)), np.zeros((m, s)))
        self.panoramas: dict[int, np.ndarray] = {}

    _LANE_FIELDS = ("every", "period_s", "_range", "_panorama_every", "_frames", "rendered", "_all", "_k", "_naive")

    def extend(self, other: Camera) -> None:
        """Append another's lanes (same slots)."""
        for name in self._LANE_FIELDS:
            setattr(self, name, np.concatenate([getattr(self, name), getattr(other, name)]))
        self._held = tuple(np.concatenate([a, b]) for a, b in zip(self._held, other._held))
        self._backends += other._backends
        self._mocap += other._mocap
        self.every_step = self.every_step and other.every_step

    def select(self, rows: np.ndarray) -> None:
        for i in np.setdiff1d(np.arange(len(self.every)), rows):
            self._close(int(i))
        for name in self._LANE_FIELDS:
            setattr(self, name, getattr(self, name)[rows])
        self._backends = [self._backends[i] for i in rows]
        self._mocap = [self._mocap[i] for i in rows]
        self._held = tuple(h[rows] for h in self._held)

    def read(
        self,
        qpos: np.ndarray,
        position: np.ndarray,
        velocity: np.ndarray,
        heading: np.ndarray,
        centres: np.ndarray,
        radius: np.ndarray,
        obstacle_velocity: np.ndarray | None,
        roll: np.ndarray | None = None,
    ) -> tuple[SensorReading, np.ndarray]:
        """This control step's reading of every lane, (M, slots) fields, and which lanes took a new frame (M,).

        qpos (M, nq): the lanes' joint positions (the rendered backend poses its cameras from them); centres
        (M, slots, 2): the obstacles' centres now; radius (M, slots); obstacle_velocity (M, slots, 2), None when
        all stand; roll (M,): the fixed wing's bank (None: a unicycle, whose camera stays level).
        """
        distance, bearing, width, rate = true_geometry(position, velocity, centres, radius, obstacle_velocity)
        measured_bearing, measured_width = bearing, width
        naive = None if roll is None or not self._naive.any() else np.flatnonzero(self._naive)
        if naive is not None:  # the geometric lanes that read the rolled row naively: a slanted chord
            assert roll is not None
            measured_bearing, measured_width = bearing.copy(), width.copy()
            relative = wrap_angle(bearing[naive] - heading[naive, None])
            chord, offset = rolled_chord(relative, width[naive], roll[naive])
            measured_width[naive], measured_bearing[naive] = chord, wrap_angle(bearing[naive] + offset)
        if self.every_step:  # every lane geometric, a frame every step: nothing to render, nothing to hold
            visible = distance <= self._range
            self._held = (visible, np.where(visible, measured_bearing, 0.0), np.where(visible, measured_width, 0.0))
            return SensorReading(*self._held, distance, bearing, width, rate), self._all
        frame = self._k % self.every == 0
        self._k += 1
        self.panoramas = {}
        visible = distance <= self._range
        for i in np.flatnonzero(frame & self.rendered):
            backend, (slots, mocap_ids) = self._backends[i], self._mocap[i]
            n = backend.n_obstacles
            seen, body_bearing, body_width = backend.measure(qpos[i], mocap_ids, centres[i, slots])
            if measured_bearing is bearing:  # copies: the rendered lanes' rows differ from the geometry
                measured_bearing, measured_width = bearing.copy(), width.copy()
            visible[i, :n] &= seen
            measured_bearing[i, :n] = wrap_angle(heading[i] + body_bearing)
            measured_width[i, :n] = body_width
            if self._frames[i] % self._panorama_every[i] == 0:
                self.panoramas[int(i)] = backend.panorama(backend.panorama_index)
        self._frames += frame
        measured: tuple[np.ndarray, ...] = (
            visible,
            np.where(visible, measured_bearing, 0.0),
            np.where(visible, measured_width, 0.0),
        )
        if not frame.all():  # the lanes between frames hold their last measurement
            held, f = self._held, frame[:, None]
            measured = tuple(np.where(f, new, old) for new, old in zip(measured, held))
        self._held = measured
        visible, measured_bearing, measured_width = measured
        return SensorReading(
            visible,
            measured_bearing,
            measured_width,
            true_distance=distance,
            true_bearing=bearing,
            true_width=width,
            true_width_rate=rate,
        ), frame

    def _close(self, i: int) -> None:
        if self._backends[i] is not None:
            self._backends[i].close()
            self._backends[i] = None

    def close(self) -> None:
        for i in range(len(self._backends)):
            self._close(i)

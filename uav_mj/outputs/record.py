"""The episode record: every control step's state, sensor truth and estimate, and command, as numpy arrays.

Row k is the state at time t_k together with the command computed from the observation at t_k (applied over
[t_k, t_k+1]); the last row's command is NaN (no step followed). Metrics and recordings read only this. The step
kernel (uav_mj.kernel) writes the rows of every front into a `RecordBuffer`.

Big worlds (more than SPARSE_OBSTACLES obstacles): an obstacle's per-obstacle series (`_PER_OBSTACLE`) are stored
only at the rows where it matters — inside the sensor's range (centre distance <= `sensor.range`), reported by the
camera (visible, or any measurement, estimate or steering term not 0) — as an `ObstacleSeries`; everywhere else its
measurements, estimate and term are the defaults the camera and the laws give an unseen obstacle (not visible, 0,
exactly: an entry that is not is stored) and its truth is not kept (NaN). Memory then follows the steps flown times
the obstacles in range, not the steps times the world. What the path alone decides (each obstacle's closest
approach, its side, time to collision, near misses) needs no per-obstacle series: uav_mj.outputs.metrics computes it
from the path and the scenario, exactly, for every obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from uav_mj.geometry import positions_at
from uav_mj.scenario import Scenario

_PER_STEP = (
    "time",
    "heading",
    "turn_rate",
    "commanded",
    "applied",
    "achieved",
    "damping_term",
    "goal_term",
    "wind_east",
    "wind_north",
    "sensed",
    "bank",
    "bank_command",
    "roll_rate",
    "turn_rate_command",
)
_PER_OBSTACLE = (
    "visible",
    "bearing",
    "width",
    "width_rate",
    "obstacle_terms",
    "true_distance",
    "true_bearing",
    "true_width",
    "true_width_rate",
)
_TRUTH = ("true_distance", "true_bearing", "true_width", "true_width_rate")
# A world of more obstacles than this stores its per-obstacle series sparsely (the module's docstring).
SPARSE_OBSTACLES = 100
_NONE = np.zeros(0)


class ObstacleSeries:
    """A per-obstacle field of a big world's record, (T, N), stored only where the obstacles matter.

    Obstacle i's stored rows are `rows[ptr[i]:ptr[i + 1]]` (ascending) with `values[ptr[i]:ptr[i + 1]]`; every
    other entry of row k is `fill[k]`. `column(i)` (or `series[:, i]`, `series[rows, i]`) gives one obstacle's
    (T,) column; `entries(i)` its stored rows and values only; `np.asarray(series)` the dense (T, N) array (for
    small records: it is what a dense record holds).
    """

    __slots__ = ("rows", "ptr", "values", "fill", "shape")
    ndim = 2

    def __init__(self, rows: np.ndarray, ptr: np.ndarray, values: np.ndarray, fill: np.ndarray) -> None:
        self.rows, self.ptr, self.values, self.fill = rows, ptr, values, fill
        self.shape = (len(fill), len(ptr) - 1)

    @property
    def dtype(self) -> np.dtype:
        return self.values.dtype

    def __len__(self) -> int:
        return self.shape[0]

    def entries(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(rows, values) stored for obstacle i."""
        lo, hi = int(self.ptr[i]), int(self.ptr[i + 1])
        return self.rows[lo:hi], self.values[lo:hi]

    def column(self, i: int) -> np.ndarray:
        out = self.fill.astype(self.dtype, copy=True)
        rows, values = self.entries(i)
        out[rows] = values
        return out

    @property
    def tracked(self) -> np.ndarray:
        """The obstacles with some stored row (those that ever mattered)."""
        return np.flatnonzero(np.diff(self.ptr) > 0)

    def __getitem__(self, key):
        if isinstance(key, tuple) and len(key) == 2 and isinstance(key[1], (int, np.integer)):
            return self.column(int(key[1]))[key[0]]
        return np.asarray(self)[key]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        t, n = self.shape
        out = np.repeat(self.fill.astype(self.dtype)[:, None], n, axis=1)
        out[self.rows, np.repeat(np.arange(n), np.diff(self.ptr))] = self.values
        return out if dtype is None else out.astype(dtype)

    def __repr__(self) -> str:
        return f"ObstacleSeries(shape={self.shape}, stored={len(self.rows)}, dtype={self.dtype})"


class _SparseStore:
    """One big-world episode's per-obstacle entries as they are flown: growing arrays of (row, obstacle, values).
    A state row waits (`pending`) for its command's steering terms, which may add entries of their own."""

    def __init__(self, n: int, range_m: float) -> None:
        self.n, self.range = n, range_m
        self.size, self.capacity = 0, 0
        self.rows = np.zeros(0, dtype=np.int32)
        self.slot = np.zeros(0, dtype=np.int32)
        self.values = {f: np.zeros(0, dtype=bool if f == "visible" else float) for f in _PER_OBSTACLE}
        self.pending: tuple[int, dict[str, np.ndarray], np.ndarray] | None = None
        self.terms_rows: list[int] = []  # rows whose command came with steering terms (their default term is 0)

    def state(self, row: int, fields: dict[str, np.ndarray]) -> None:
        matters = (fields["true_distance"] <= self.range) | fields["visible"]
        for f in ("bearing", "width", "width_rate"):
            matters |= fields[f] != 0.0  # NaN too: an entry that is not its default is stored
        self.pending = (row, fields, matters)

    def commit(self, terms: np.ndarray | None) -> None:
        if self.pending is None:
            return
        row, fields, matters = self.pending
        self.pending = None
        if terms is not None:
            matters = matters | (terms != 0.0)
            self.terms_rows.append(row)
        slots = np.flatnonzero(matters)
        end = self.size + len(slots)
        if end > self.capacity:
            self._grow(end)
        self.rows[self.size : end] = row
        self.slot[self.size : end] = slots
        for f in _PER_OBSTACLE:
            a = self.values[f]
            if f == "obstacle_terms":
                a[self.size : end] = np.nan if terms is None else terms[slots]
            else:
                a[self.size : end] = fields[f][slots]
        self.size = end

    def _grow(self, need: int) -> None:
        self.capacity = max(need, 2 * self.capacity, 1024)
        for name in ("rows", "slot"):
            a = getattr(self, name)
            b = np.zeros(self.capacity, dtype=a.dtype)
            b[: self.size] = a[: self.size]
            setattr(self, name, b)
        for f, a in self.values.items():
            b = np.zeros(self.capacity, dtype=a.dtype)
            b[: self.size] = a[: self.size]
            self.values[f] = b

    def _fill(self, f: str, t: int) -> np.ndarray:
        if f == "visible":
            return np.zeros(t, dtype=bool)
        if f in _TRUTH:
            return np.full(t, np.nan)
        if f == "obstacle_terms":  # 0 where a law gave terms, NaN where no command followed or an agent steered
            fill = np.full(t, np.nan)
            fill[[k for k in self.terms_rows if k < t]] = 0.0
            return fill
        return np.zeros(t)

    def series(self, t: int) -> dict[str, ObstacleSeries]:
        """The record's per-obstacle fields over its t rows."""
        self.commit(None)
        slot = self.slot[: self.size]
        order = np.argsort(slot, kind="stable")  # obstacle by obstacle, rows ascending (they came in row order)
        rows = self.rows[: self.size][order]
        ptr = np.concatenate([[0], np.cumsum(np.bincount(slot, minlength=self.n))]).astype(np.int64)
        return {
            f: ObstacleSeries(rows, ptr, self.values[f][: self.size][order], self._fill(f, t)) for f in _PER_OBSTACLE
        }

    def row(self, k: int, f: str) -> np.ndarray:
        """Row k of field f, (n,) (what a live viewer reads as the episode grows)."""
        if self.pending is not None and self.pending[0] == k:  # its command (and its terms) is still to come
            values, matters = self.pending[1], self.pending[2]
            if f == "obstacle_terms":
                return np.full(self.n, np.nan)
            return np.where(matters, values[f], self._fill(f, 1)[0])
        rows = self.rows[: self.size]
        lo, hi = np.searchsorted(rows, k, "left"), np.searchsorted(rows, k, "right")
        out = self._fill(f, k + 1)[k:].repeat(self.n)
        out[self.slot[lo:hi]] = self.values[f][lo:hi]
        return out


@dataclass(frozen=True)
class EpisodeRecord:
    scenario: Scenario
    outcome: str
    error: str | None  # the physics error message when outcome is physics_error
    time: np.ndarray  # (T,) s
    xy: np.ndarray  # (T, 2) m
    heading: np.ndarray  # (T,) rad (wrapped)
    turn_rate: np.ndarray  # (T,) rad/s
    commanded: np.ndarray  # (T,) rad/s^2
    applied: np.ndarray  # (T,) rad/s^2, after the actuator limit
    achieved: np.ndarray  # (T,) rad/s^2, mean psi_ddot flown over the step (after lag, delay, turn limit)
    damping_term: np.ndarray  # (T,) rad/s^2 (NaN when the agent is not a potential-field law)
    goal_term: np.ndarray  # (T,) rad/s^2
    # Per-obstacle fields, (T, N): numpy arrays, or ObstacleSeries in a big world (the module's docstring).
    obstacle_terms: np.ndarray  # (T, N) rad/s^2
    visible: np.ndarray  # (T, N) bool
    bearing: np.ndarray  # (T, N) rad, measured
    width: np.ndarray  # (T, N) rad, measured
    width_rate: np.ndarray  # (T, N) rad/s, estimated
    true_distance: np.ndarray  # (T, N) m
    true_bearing: np.ndarray  # (T, N) rad
    true_width: np.ndarray  # (T, N) rad
    true_width_rate: np.ndarray  # (T, N) rad/s
    wind_east: np.ndarray  # (T,) m/s, world-frame wind applied over the step from row k on
    wind_north: np.ndarray  # (T,) m/s
    sensed: np.ndarray  # (T,) bool: a new camera frame was taken at this row (else the last one is held)
    # The fixed wing's roll (uav.model = fixed_wing; NaN for the unicycle, which does not bank). Positive bank: left
    # wing down, into a counter-clockwise turn (psi_dot > 0).
    bank: np.ndarray  # (T,) rad, achieved bank phi
    bank_command: np.ndarray  # (T,) rad, the inner loop's bank command atan(V psi_dot_d / g)
    roll_rate: np.ndarray  # (T,) rad/s, phi_dot
    turn_rate_command: np.ndarray  # (T,) rad/s, the turn-rate command psi_dot_d (the integral of the applied psi_ddot)
    camera_time: np.ndarray  # (K,) s: times of the rendered camera's panoramas (empty for the geometric camera)
    camera: np.ndarray  # (K, H, W) uint8 segmentation panoramas: 0 background, obstacle i -> i + 1
    # Wall time spent in the law over the episode (s; NaN when an outside agent steered): measured, so it differs
    # from run to run and is no part of the record's identity (equality ignores it).
    law_wall_s: float = field(default=math.nan, compare=False)

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        return self.scenario.obstacle_names

    @property
    def sparse(self) -> bool:
        """The per-obstacle fields are ObstacleSeries (a big world), not (T, N) arrays."""
        return isinstance(self.visible, ObstacleSeries)

    @property
    def obstacle_xy(self) -> np.ndarray:
        """(T, N, 2) m: every obstacle's centre at every row's time (the task's formula, so the same numbers).
        (T x N: a big world's code asks for `centres_at(rows)` instead.)"""
        return self.centres_at(slice(None))

    def centres_at(self, rows: slice | np.ndarray, obstacles: slice | np.ndarray = slice(None)) -> np.ndarray:
        """(R, n, 2) m: these obstacles' centres at these rows' times (the same numbers as `obstacle_xy`)."""
        obstacles_ = self.scenario.obstacles
        start = np.array([o.position for o in obstacles_], dtype=float).reshape(-1, 2)[obstacles]
        velocity = np.array([o.velocity for o in obstacles_], dtype=float).reshape(-1, 2)[obstacles]
        return positions_at(start, velocity, self.time[rows])

    def entries(self, i: int, fields: Sequence[str] = _PER_OBSTACLE) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Obstacle i's stored rows and those rows' values of `fields`: every row of a dense record; the rows where
        it mattered of a big world's (anything else is the default an unseen obstacle has)."""
        if self.sparse:
            rows = cast(ObstacleSeries, self.visible).entries(i)[0]
            return rows, {f: getattr(self, f).entries(i)[1] for f in fields}
        return np.arange(len(self.time)), {f: getattr(self, f)[:, i] for f in fields}


BLOCK_STEPS = 2048  # most rows per buffer block: memory follows the steps flown, not the time limit
BLOCK_BYTES = 4 << 20  # a block holds fewer rows when many lanes make its rows large (allocation stays cheap)
EXTEND_ROWS = 64  # most rows of the block added when episodes join (they may join again soon)


@dataclass
class _Block:
    start: int  # the global step of its first row
    end: int  # the step after its last row
    columns: np.ndarray  # the episodes of its columns, ascending
    offsets: np.ndarray  # per column: where its obstacles start on the obstacle axis
    sizes: np.ndarray  # per column: its episode's obstacle count
    arrays: dict[str, np.ndarray]  # field -> (rows, columns) per step; per obstacle (rows, obstacles of all columns),
    # or (rows, columns, slots) when every column fills its slots (`dense`)
    dense: bool = False

    def obstacles_of(self, field: str, rows: slice | int, column: int) -> np.ndarray:
        """One column's obstacles of a per-obstacle field at these rows."""
        a = self.arrays[field]
        if self.dense:
            return a[rows, column]
        first = int(self.offsets[column])
        return a[rows, first : first + int(self.sizes[column])]

    def obstacle_columns(self, columns: np.ndarray) -> np.ndarray:
        """The obstacle-axis positions of these columns' obstacles, column after column."""
        sizes = self.sizes[columns]
        first = np.repeat(self.offsets[columns] - np.concatenate([[0], np.cumsum(sizes)[:-1]]), sizes)
        return first + np.arange(int(sizes.sum()))


def _compacted(block: _Block, columns: np.ndarray) -> _Block:
    """The block with only these columns (copies)."""
    obstacles = columns if block.dense else block.obstacle_columns(columns)
    sizes = block.sizes[columns]
    arrays = {f: a[:, obstacles] if f in _PER_OBSTACLE else a[:, columns] for f, a in block.arrays.items()}
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
    return _Block(block.start, block.end, block.columns[columns], offsets, sizes, arrays, block.dense)


class RecordBuffer:
    """The records of the episodes of M lanes, filled one row per control step by the step kernel.

    Rows are addressed by the kernel's global step; an episode's row 0 is at its `start` step (lanes may start
    episodes at different steps). Time-major blocks of up to BLOCK_STEPS rows are added as the episodes run, so each
    control step writes contiguous rows. A block has a column for each episode running when it was added (episodes
    are numbered in the order they started) and, per obstacle, a column for each of their real obstacles (padding
    slots are not stored), so memory follows the episodes still flying and their obstacles as well as the steps.
    The kernel writes per-step fields at `cols` and per-obstacle fields, `obstacle_values(values)`, at `flat`.
    A big world's episode (more than SPARSE_OBSTACLES obstacles) has no obstacle columns in the blocks: the kernel
    hands its lanes' per-obstacle values to `sparse_state` and `sparse_terms` (`sparse_lanes` says which lanes),
    and a `_SparseStore` keeps the entries that matter.
    """

    def __init__(self, scenarios, slots: int) -> None:
        self.scenarios = list(scenarios)
        self._slots = slots
        count = np.array([len(s.obstacles) for s in self.scenarios], dtype=int)
        self._sparse = count > SPARSE_OBSTACLES
        self._n = np.where(self._sparse, 0, count)  # obstacles stored in the blocks per episode
        self._stores = {
            int(e): _SparseStore(int(count[e]), float(self.scenarios[e].sensor.range))
            for e in np.flatnonzero(self._sparse)
        }
        self.blocks: list[_Block] = []
        self.start = np.zeros(len(self.scenarios), dtype=int)  # global step of each episode's row 0
        self.rows = np.zeros(len(self.scenarios), dtype=int)  # rows written per episode
        self.law_seconds = np.zeros(len(self.scenarios))  # wall time in the law per episode
        self.law_timed = np.zeros(len(self.scenarios), dtype=bool)  # whether a law was timed at all
        self._camera: list[list[tuple[float, np.ndarray]]] = [[] for _ in self.scenarios]
        self._finished: set[int] = set()
        # Where the kernel writes the running lanes in the newest block: per-step fields at `cols`, per-obstacle
        # fields at `flat` (slice(None): every column).
        self.cols: slice | np.ndarray
        self.flat: slice | np.ndarray
        self._set_running(np.arange(len(self.scenarios)))

    def _set_running(self, running: np.ndarray, columns: bool = True) -> None:
        self._running = running
        # The real obstacle slots of the running episodes, in lane order (the kernel's lanes are these episodes).
        self._real = np.arange(self._slots) < self._n[running][:, None]
        self.sparse_lanes = np.flatnonzero(self._sparse[running])  # the running lanes of big worlds
        self._no_columns = not self._real.any()  # no obstacle of a running lane is stored in the blocks
        if not columns:
            return
        if not self.blocks:
            self.cols, self.flat = slice(None), slice(None)
            return
        newest = self.blocks[-1]
        self.cols = np.searchsorted(newest.columns, running)
        self.flat = self.cols if newest.dense else newest.obstacle_columns(self.cols)

    def add_law_seconds(self, episodes: np.ndarray, seconds: np.ndarray | float) -> None:
        self.law_seconds[episodes] += seconds
        self.law_timed[episodes] = True

    def keep(self, running: np.ndarray) -> None:
        """Only these episodes (ascending) write from now on."""
        self._set_running(running)

    def columns(self, episodes: np.ndarray) -> np.ndarray:
        """The columns of these episodes in the newest block."""
        return np.searchsorted(self.blocks[-1].columns, episodes)

    def obstacle_values(self, values: np.ndarray) -> np.ndarray:
        """(running lanes, slots) values (one lane's may come without the lane axis) -> their real obstacles', flat,
        in the order of `flat`."""
        if self.blocks and self.blocks[-1].dense:  # stored as they come: (lanes, slots), or a lane's (slots,)
            return values
        if self._no_columns:  # only big worlds run: their obstacles are not in the blocks
            return _NONE
        return np.reshape(values, self._real.shape)[self._real]

    def sparse_state(self, k: np.ndarray, fields: dict[str, np.ndarray]) -> None:
        """The big-world lanes' per-obstacle state of this row (k: each running lane's row; fields: (lanes,
        slots) arrays); kept until the row's command (`sparse_terms`) or the episode's end."""
        for j in self.sparse_lanes.tolist():
            store = self._stores[int(self._running[j])]
            store.state(int(k[j]), {f: v[j, : store.n] for f, v in fields.items()})

    def sparse_terms(self, terms: np.ndarray | None) -> None:
        """The big-world lanes' steering terms of this row's command ((lanes, slots), None: no law's terms)."""
        if terms is not None:
            terms = np.reshape(terms, self._real.shape)
        for j in self.sparse_lanes.tolist():
            store = self._stores[int(self._running[j])]
            store.commit(None if terms is None else terms[j, : store.n])

    def row(self, step: int) -> tuple[dict[str, np.ndarray], int]:
        """The block holding this step (steps grow one by one), and its row there; `cols` and `flat` are the
        running episodes' columns in it."""
        if self.blocks and step < self.blocks[-1].end:
            newest = self.blocks[-1]
            return newest.arrays, step - newest.start
        return self._add_block(step).arrays, 0

    def _add_block(self, step: int, until: int | None = None) -> _Block:
        m, sizes = len(self._running), self._n[self._running]
        n = int(sizes.sum())
        row_bytes = 8 * ((len(_PER_STEP) + 2) * m + len(_PER_OBSTACLE) * n)
        rows = int(np.clip(BLOCK_BYTES // max(row_bytes, 1), 64, BLOCK_STEPS))
        if until is not None:  # a short block: memory follows the steps flown
            rows = max(1, min(rows, until - step))
        dense = bool((sizes == self._slots).all())  # no padding to leave out: the lanes' arrays as they are
        arrays = {f: np.full((rows, m), np.nan) for f in _PER_STEP}
        arrays.update({f: np.full((rows, m, self._slots) if dense else (rows, n), np.nan) for f in _PER_OBSTACLE})
        arrays["xy"] = np.full((rows, m, 2), np.nan)
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
        self.blocks.append(_Block(step, step + rows, self._running, offsets, sizes, arrays, dense))
        self.cols, self.flat = slice(None), slice(None)
        return self.blocks[-1]

    def extend(self, other: RecordBuffer, step: int) -> None:
        """Append the episodes of `other` (whose row 0, their first state, was written at `step`, the step the
        running episodes have just written too): a new block from `step` on holds both."""
        offset = len(self.scenarios)
        old, r = self.row(step)
        replaced = self.blocks[-1]
        old_cols, old_flat, until = self.cols, self.flat, min(replaced.end, step + EXTEND_ROWS)
        new_arrays, new_cols, new_flat = other.row(0)[0], other.cols, other.flat
        self.scenarios += other.scenarios
        self._n = np.concatenate([self._n, other._n])
        self._sparse = np.concatenate([self._sparse, other._sparse])
        self._stores.update({e + offset: store for e, store in other._stores.items()})
        self.start = np.concatenate([self.start, other.start + step])
        self.rows = np.concatenate([self.rows, other.rows])
        self.law_seconds = np.concatenate([self.law_seconds, other.law_seconds])
        self.law_timed = np.concatenate([self.law_timed, other.law_timed])
        self._camera += other._camera
        before = len(self._running)
        self._set_running(np.concatenate([self._running, other._running + offset]), columns=False)
        block = self._add_block(step, until)  # the running episodes' columns are all of its columns
        split = before if block.dense else int(block.sizes[:before].sum())
        for f, a in block.arrays.items():
            mine, theirs = (old_flat, new_flat) if f in _PER_OBSTACLE else (old_cols, new_cols)
            cut = split if f in _PER_OBSTACLE else before
            # Dense and flat blocks hold the same numbers in two shapes.
            a[0, :cut] = np.reshape(old[f][r, mine], a[0, :cut].shape)
            a[0, cut:] = np.reshape(new_arrays[f][0, theirs], a[0, cut:].shape)
        # The replaced block is never written again: keep its rows up to this step only (the rest is freed).
        replaced.arrays = {f: a[: r + 1].copy() for f, a in replaced.arrays.items()}
        replaced.end = replaced.start + r + 1

    def forget(self, episodes: Sequence[int]) -> None:
        """These episodes (finished, their records taken) are never read again: what only they hold goes, so a
        buffer that takes new episodes without end (uav_mj.rl.vector_env) holds only what the flying ones need."""
        for e in np.asarray(episodes, dtype=int).tolist():
            self._finished.add(e)
            self.scenarios[e] = None
            self._camera[e] = []
            self._stores.pop(e, None)
        newest = self.blocks[-1] if self.blocks else None
        self.blocks = [b for b in self.blocks if b is newest or not self._finished.issuperset(b.columns.tolist())]

    def add_panorama(self, episode: int, time: float, panorama: np.ndarray) -> None:
        self._camera[episode].append((time, panorama))

    def view(self, episode: int) -> LaneView:
        return LaneView(self, episode)

    @staticmethod
    def _column(block: _Block, episode: int) -> int | None:
        column = int(np.searchsorted(block.columns, episode))
        return column if column < len(block.columns) and block.columns[column] == episode else None

    def _pieces(self, episode: int):
        """(block, first row, last row + 1, column) of each block holding rows of this episode, in time order. Where
        two blocks hold a step (a block added when new episodes joined repeats the step it starts at), the newer
        one's row is the episode's (it has the command that followed)."""
        first, last = int(self.start[episode]), int(self.start[episode] + self.rows[episode])
        holding = [(b, c) for b in self.blocks if (c := self._column(b, episode)) is not None]
        for i, (block, column) in enumerate(holding):
            hi = min(block.end, last, holding[i + 1][0].start if i + 1 < len(holding) else last)
            lo = max(block.start, first)
            if lo < hi:
                yield block, lo - block.start, hi - block.start, column

    def locate(self, k: int, episode: int) -> tuple[_Block, int, int]:
        """The block holding the episode's row k, the row and the episode's column there."""
        step = int(self.start[episode]) + k
        for block in reversed(self.blocks):
            if block.start <= step < block.end and (column := self._column(block, episode)) is not None:
                return block, step - block.start, column
        raise IndexError(f"row {k} of episode {episode} is not recorded")

    def finish(self, episode: int, outcome: str, error: str | None = None) -> EpisodeRecord:
        """The episode's record. The buffer then lets go of what only finished episodes use: older blocks lose
        their finished columns once half of them are (the newest, which the running episodes write, stays)."""
        record = self._record(episode, outcome, error)
        self._finished.add(int(episode))
        self._camera[episode] = []
        self._stores.pop(int(episode), None)
        kept = []
        for block in self.blocks[:-1]:
            live = np.array([c not in self._finished for c in block.columns.tolist()], dtype=bool)
            if live.any():
                kept.append(block if 2 * live.sum() > len(live) else _compacted(block, np.flatnonzero(live)))
        self.blocks[:-1] = kept
        return record

    def _record(self, episode: int, outcome: str, error: str | None) -> EpisodeRecord:
        s = self.scenarios[episode]
        cut: dict[str, Any] = {}  # the record's arrays (ObstacleSeries for a big world's per-obstacle fields)
        pieces = list(self._pieces(episode))
        for f in (*_PER_STEP, "xy"):
            cut[f] = np.concatenate([b.arrays[f][lo:hi, column] for b, lo, hi, column in pieces])
        if self._sparse[episode]:
            cut.update(self._stores[int(episode)].series(int(self.rows[episode])))
        else:
            for f in _PER_OBSTACLE:
                cut[f] = np.concatenate([b.obstacles_of(f, slice(lo, hi), column) for b, lo, hi, column in pieces])
            cut["visible"] = cut["visible"] > 0.5
        cut["sensed"] = cut["sensed"] > 0.5
        frames = self._camera[episode]
        camera = np.stack([p for _, p in frames]) if frames else np.zeros((0, 0, 0), dtype=np.uint8)
        return EpisodeRecord(
            scenario=s,
            outcome=outcome,
            error=error,
            camera_time=np.array([t for t, _ in frames]),
            camera=camera,
            law_wall_s=float(self.law_seconds[episode]) if self.law_timed[episode] else math.nan,
            **cut,
        )


class LaneView:
    """One lane's rows as they grow, read-only: `arrays[field][k]` (and `[k, i]` per obstacle), `rows`, `scenario`.
    What a live viewer reads during an episode (uav_mj.outputs.rrd.LiveStream)."""

    def __init__(self, buffer: RecordBuffer, lane: int) -> None:
        self._buffer, self._lane = buffer, lane
        self.scenario = buffer.scenarios[lane]
        self.arrays = _Fields(buffer, lane)

    @property
    def rows(self) -> int:
        return int(self._buffer.rows[self._lane])


class _Fields:
    def __init__(self, buffer: RecordBuffer, lane: int) -> None:
        self._buffer, self._lane = buffer, lane

    def __getitem__(self, field: str) -> _Field:
        return _Field(self._buffer, self._lane, field)


class _Field:
    def __init__(self, buffer: RecordBuffer, lane: int, field: str) -> None:
        self._buffer, self._lane, self._field = buffer, lane, field

    def __getitem__(self, index):
        k, *rest = index if isinstance(index, tuple) else (index,)
        block, r, column = self._buffer.locate(int(k), self._lane)
        values = block.arrays[self._field]
        if self._field in _PER_OBSTACLE:
            store = self._buffer._stores.get(self._lane)
            obstacles = (
                store.row(int(k), self._field) if store is not None else block.obstacles_of(self._field, r, column)
            )
            return obstacles[tuple(rest)] if rest else obstacles
        return values[(r, column, *rest)]

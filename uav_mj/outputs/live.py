"""Live streaming of a growing episode to a Rerun viewer (`LiveStream`, `tasks.run --spawn | --connect`).

It never holds up the episode for long: connecting, sending and flushing have bounded waits, and a viewer that is
missing, unreachable or dies gives one warning line while the episode flies on (docs/running.md, "Live view"). The
scene and the layout are the saved recording's (`uav_mj.outputs.rrd`).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
import warnings
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Self

import numpy as np
import rerun as rr

from uav_mj.geometry import positions_at
from uav_mj.outputs.record import LaneView
from uav_mj.outputs.rrd import (
    APP_ID,
    ARROW_LENGTH_M,
    TIMELINE,
    default_blueprint,
    display_xy,
    live_obstacles,
    log_scene,
)
from uav_mj.scenario import Scenario


class LiveStream:
    """`run_episode(env, on_step=LiveStream(...))`: stream the growing record to a viewer, decimated.

    Every `decimation` control steps (default 20, i.e. 1 s of sim time at the paper's 0.05 s period) the newest row
    is logged with per-row `log` calls: the uav pose, heading and turn rate, widths and expansion rates (estimate
    and truth) and the applied command. It reads the builder's arrays and nothing else, so the simulation is the
    same with or without it. Connect to a running viewer with `connect="rerun+http://127.0.0.1:9876/proxy"`
    (`ADDRESS_FORM`; `parse_address` checks it), or spawn one (the default; `connect` wins when both are given).
    Pass the scenario to show the scene before the first step (otherwise it is taken from the builder). Call
    `close()` (or use it as a context manager) at the end.

    It never holds up the episode for long: connecting waits at most `timeout_s` (the viewer's port must answer;
    a spawned viewer must open it), and `close()` waits at most about `timeout_s` for the flush and the
    disconnect together. A viewer that is missing, unreachable, exits, or stops answering turns streaming off
    with one message to `warn` (default: a RuntimeWarning) and `failure` says why; the episode goes on unchanged.
    """

    ADDRESS_FORM = "rerun+http://HOST:PORT/proxy"
    DEFAULT_TIMEOUT_S = 3.0
    SPAWN_PORT = 9876  # rerun's own default: a viewer started by hand is found there too
    _ADDRESS = re.compile(r"(rerun|rerun\+https?)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([0-9]{1,5})/proxy")
    _SLICE_S = 0.2  # flush in short waits, so Ctrl-C is seen between them
    _EARLY_EXIT_S = 0.5  # a spawned viewer that exits this soon after it listens has failed

    def __init__(
        self,
        scenario: Scenario | None = None,
        *,
        spawn: bool = True,
        connect: str | None = None,
        decimation: int = 20,
        name: str | None = None,
        recording_id: str | None = None,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        warn: Callable[[str], None] | None = None,
    ) -> None:
        if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
            raise ValueError(f"decimation must be an integer >= 1 (control steps per logged row), got {decimation!r}")
        if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be a finite number of seconds > 0, got {timeout_s!r}")
        if connect is None and not spawn:
            raise ValueError(f"LiveStream needs a viewer: spawn=True, or connect={self.ADDRESS_FORM!r}")
        self.decimation = decimation
        self.timeout_s = float(timeout_s)
        self.failure: str | None = None  # why streaming stopped, if it did
        self._warn = warn if warn is not None else (lambda m: warnings.warn(m, RuntimeWarning, stacklevel=4))
        self._name = name
        self._started = False
        self._builder: LaneView | None = None
        self._logged = -1  # newest row logged so far
        self._closed = False
        self.rows_logged = 0
        self._rec: rr.RecordingStream | None = None
        if connect is not None:
            url, (host, port) = connect, self.parse_address(connect)
        else:
            url, host, port = f"rerun+http://127.0.0.1:{self.SPAWN_PORT}/proxy", "127.0.0.1", self.SPAWN_PORT
        if (connect is not None or self._spawn_viewer()) and self._answers(host, port, url):
            self._rec = rr.RecordingStream(APP_ID, recording_id=recording_id or uuid.uuid4().hex)
            self._rec.connect_grpc(url)
        if scenario is not None:  # known up front: the viewer shows the scene before the first step
            self._start(scenario)

    # -------------------------------------------------------------------------------------------- connecting

    @classmethod
    def parse_address(cls, url: object) -> tuple[str, int]:
        """(host, port) of a viewer address, or ValueError saying the accepted form."""
        m = cls._ADDRESS.fullmatch(url) if isinstance(url, str) else None
        if m is None or not 0 < int(m[3]) < 65536:
            raise ValueError(
                f"must have the form {cls.ADDRESS_FORM} (scheme rerun+http, rerun+https or rerun), "
                "e.g. rerun+http://127.0.0.1:9876/proxy"
            )
        return m[2].strip("[]"), int(m[3])

    @staticmethod
    def viewer_executable() -> str | None:
        """The `rerun` viewer: next to this Python first (a venv run without activating it has no venv on PATH,
        and that viewer matches this SDK), then on PATH."""
        beside = Path(sys.executable).with_name("rerun.exe" if os.name == "nt" else "rerun")
        if beside.is_file() and os.access(beside, os.X_OK):
            return str(beside)
        return shutil.which("rerun")

    def _fail(self, message: str) -> None:
        """Streaming is off from here on; say so once."""
        if self.failure is None:
            self.failure = message
            self._warn(message)

    def _answers(self, host: str, port: int, url: str) -> bool:
        try:
            socket.create_connection((host, port), timeout=self.timeout_s).close()
            return True
        except OSError as exc:
            self._fail(
                f"live view off: no viewer answers at {url} ({exc.strerror or exc or 'timed out'}); "
                "the episode is flown and saved as usual"
            )
            return False

    def _spawn_viewer(self) -> bool:
        """Start a viewer listening on SPAWN_PORT (unless one already does); False, after one message, if it
        cannot start or exits (no display) before it listens."""
        try:
            socket.create_connection(("127.0.0.1", self.SPAWN_PORT), timeout=0.2).close()
            return True
        except OSError:
            pass
        exe = self.viewer_executable()
        if exe is None:
            self._fail(
                f"live view off: no `rerun` viewer on PATH or next to {sys.executable} (it comes with "
                "rerun-sdk); the episode is flown and saved as usual"
            )
            return False
        if sys.platform.startswith("linux") and not any(
            os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")
        ):
            # It would start, listen for a moment, then exit: no window can open without a display.
            self._fail(
                "live view off: no display (DISPLAY and WAYLAND_DISPLAY are unset), so no viewer window can "
                "open (connect to a viewer elsewhere instead); the episode is flown and saved as usual"
            )
            return False
        # Its own session: it outlives this run (the user closes it) and no Ctrl-C meant for the run reaches it.
        # Its stderr goes to an unnamed file, read only if it exits before it listens.
        env = {**os.environ, "RERUN_APP_ONLY": "true", "RUST_LOG": "error"}
        with tempfile.TemporaryFile() as log:
            try:
                proc = subprocess.Popen(
                    [exe, "--port", str(self.SPAWN_PORT), "--bind", "127.0.0.1", "--expect-data-soon"],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=log,
                    env=env,
                    start_new_session=True,
                )
            except OSError as exc:
                self._fail(f"live view off: the viewer {exe} cannot start ({exc.strerror or exc})")
                return False
            deadline = time.monotonic() + self.timeout_s
            while True:
                try:
                    socket.create_connection(("127.0.0.1", self.SPAWN_PORT), timeout=0.2).close()
                    # It listens before it opens its window; one that cannot (a bad DISPLAY) exits soon after.
                    proc.wait(self._EARLY_EXIT_S)
                except OSError:
                    pass
                except subprocess.TimeoutExpired:
                    return True
                if proc.poll() is not None:
                    log.seek(0)
                    self._fail(
                        f"live view off: the spawned viewer exited at once (status {proc.returncode}: "
                        f"{self._last_error(log.read())}); the episode is flown and saved as usual"
                    )
                    return False
                if time.monotonic() > deadline:
                    proc.kill()
                    self._fail(
                        f"live view off: the spawned viewer did not listen on port {self.SPAWN_PORT} "
                        f"within {self.timeout_s:g} s; the episode is flown and saved as usual"
                    )
                    return False
                time.sleep(0.05)

    @staticmethod
    def _last_error(output: bytes) -> str:
        """The reason in the viewer's last error line: "... mod.rs:765: neither WAYLAND_DISPLAY nor ... DISPLAY is
        set." -> its last clause."""
        lines = [re.sub(r"\x1b\[[0-9;]*m", "", x).strip() for x in output.decode("utf-8", "replace").splitlines()]
        lines = [x for x in lines if x]
        errors = [x for x in lines if x.startswith("Error")] or lines
        if not errors:
            return "no message"
        reason = errors[-1].rsplit(": ", 1)[-1].rstrip(".")
        if "DISPLAY" in reason or "X server" in reason:
            reason += "; no window can open here"
        return reason

    # -------------------------------------------------------------------------------------------- streaming

    def _start(self, scenario: Scenario) -> None:
        self._started = True
        # Moving obstacles: (start centres, velocities), to place them at each logged row's time.
        self._motion = (
            None
            if not scenario.moving_obstacles
            else (
                np.array([o.position for o in scenario.obstacles], dtype=float),
                np.array([o.velocity for o in scenario.obstacles], dtype=float),
            )
        )
        if self._rec is None:
            return
        self._rec.send_blueprint(default_blueprint(scenario))
        self._rec.send_recording_name(self._name or f"{scenario.name} · live")
        log_scene(self._rec, scenario)
        self._rec.log(
            "summary",
            rr.TextDocument(
                f"# {scenario.name} (live)\n\nStreaming every {self.decimation} control steps; the saved .rrd holds "
                "the full-rate episode.",
                media_type=rr.MediaType.MARKDOWN,
            ),
            static=True,
        )

    def __call__(self, builder: LaneView) -> None:
        if self._rec is None:
            return
        try:
            if self._builder is None:
                self._builder = builder
                if not self._started:
                    self._start(builder.scenario)
                self._log_row(0)
            newest = builder.rows - 1
            if newest - self._logged >= self.decimation:
                self._log_row(newest)
        except RuntimeError as exc:  # rerun raises RuntimeError for a broken connection: the episode goes on
            self._fail(f"live view off: the stream to the viewer failed ({exc}); the episode is not affected")
            self._drop(self.timeout_s)

    def _log_row(self, k: int) -> None:
        builder, rec = self._builder, self._rec
        assert builder is not None and rec is not None  # its callers (__call__, close) check both
        a = builder.arrays
        rec.set_time(TIMELINE, duration=float(a["time"][k]))
        p = display_xy(a["xy"][k])
        psi = float(a["heading"][k])
        rec.log(
            "world/uav",
            rr.Points2D(positions=p),
            rr.Arrows2D(origins=p, vectors=ARROW_LENGTH_M * np.array([[np.cos(psi), -np.sin(psi)]])),
            rr.Ellipses2D.from_fields(centers=np.repeat(p, 2, axis=0)),
        )
        rec.log("world/path/flown", rr.Points2D(positions=p))
        if self._motion is not None:
            rec.log(
                "world/obstacles",
                rr.Ellipses2D.from_fields(centers=display_xy(positions_at(*self._motion, float(a["time"][k])))),
            )
        rec.log("state/heading", rr.Scalars(np.degrees(psi)))
        rec.log("state/turn_rate", rr.Scalars(np.degrees(a["turn_rate"][k])))
        if builder.scenario.uav.fixed_wing:
            rec.log("state/bank/achieved", rr.Scalars(np.degrees(a["bank"][k])))
        for i, o in enumerate(live_obstacles(builder.scenario)):
            for quantity, estimate, truth in (
                ("width", "width", "true_width"),
                ("expansion_rate", "width_rate", "true_width_rate"),
            ):
                if a["visible"][k, i] > 0.5:
                    rec.log(f"sensor/{o.name}/{quantity}/estimate", rr.Scalars(np.degrees(a[estimate][k, i])))
                rec.log(f"sensor/{o.name}/{quantity}/truth", rr.Scalars(np.degrees(a[truth][k, i])))
        if k > 0:  # row k's command is not known yet; the one before it is
            rec.set_time(TIMELINE, duration=float(a["time"][k - 1]))
            rec.log("control/command/applied", rr.Scalars(a["applied"][k - 1]))
        self._logged = k
        self.rows_logged += 1

    # -------------------------------------------------------------------------------------------- closing

    def close(self, flush: bool = True) -> None:
        """Log the final row, flush, and disconnect, in about `timeout_s` at most. A viewer that went away or does
        not take the data only gives the one message: the episode is done. `flush=False` (an interrupted run):
        disconnect without waiting for the data to arrive."""
        if self._closed:
            return
        self._closed = True
        if self._rec is None:
            return
        deadline = time.monotonic() + self.timeout_s
        try:
            if flush:
                if self._builder is not None and self._builder.rows - 1 > self._logged:
                    self._log_row(self._builder.rows - 1)
                self._flush(deadline)
        except RuntimeError as exc:  # rerun raises RuntimeError when the gRPC connection is severed
            self._fail(f"live view: the stream to the viewer failed ({exc}); the episode is not affected")
        finally:
            # Interrupted: a moment for a clean disconnect, and no message about a viewer nobody waits for now.
            self._drop(max(1.0, deadline - time.monotonic()) if flush else self._SLICE_S, report=flush)

    def _flush(self, deadline: float) -> None:
        while True:
            try:
                wait = max(0.0, min(self._SLICE_S, deadline - time.monotonic()))
                self._rec.flush(timeout_sec=wait)  # type: ignore[union-attr]
                return
            except RuntimeError as exc:
                if "timed out" not in str(exc):
                    self._fail(f"live view: the stream to the viewer failed ({exc}); the episode is not affected")
                    return
                if time.monotonic() >= deadline:
                    self._fail(
                        f"live view: the viewer did not take the stream within {self.timeout_s:g} s; "
                        "the episode is not affected"
                    )
                    return

    def _drop(self, wait_s: float, report: bool = True) -> None:
        """Disconnect, waiting at most `wait_s`. rerun's disconnect waits on a viewer that stopped answering for as
        long as it stays so, hence the thread."""
        rec, self._rec = self._rec, None
        if rec is None:
            return
        worker = threading.Thread(target=rec.disconnect, name="uav-mj-live-disconnect", daemon=True)
        del rec  # the thread holds the stream now: dropping it here could wait as long as disconnect
        worker.start()
        worker.join(wait_s)
        if worker.is_alive():
            # rerun's exit handler would wait on this stream too; every file sink of ours is flushed and closed
            # when its recording is saved, so skipping it loses nothing.
            rr.unregister_shutdown()
            if report:
                self._fail(f"live view: the viewer did not close the connection within {self.timeout_s:g} s")

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close(flush=exc_type is None)

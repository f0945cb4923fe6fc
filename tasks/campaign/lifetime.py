"""Campaign workers never outlive their driver, even one killed by SIGKILL (no cleanup code of its runs then).

- Local pool (`follow_driver`, the pool's initializer): each worker watches the driver's pid from a thread and exits
  when it is gone; on Linux the kernel also kills it when its parent, the forkserver, dies (PR_SET_PDEATHSIG). The
  forkserver and multiprocessing's resource tracker exit by themselves once no worker holds their pipes open.
- Ray (`Reaper`): a local instance's daemons fate-share with the raylet, but its agents wait ~60 s on the dead GCS
  before exiting. `python -m tasks.campaign.lifetime DRIVER_PID [FOLDER]` runs beside the driver, notes every Ray
  process
  (`_is_ray`) among the driver's descendants started since it began, and when the driver's pipe to it closes (at
  `Reaper.stop()` after `ray.shutdown()`, or when the driver dies) kills those still running and removes FOLDER
  (Ray's session files). It needs psutil (a dependency of ray).

This module imports nothing heavy: the reaper starts in a fraction of a second.
"""

from __future__ import annotations

import ctypes
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

WATCH_PERIOD_S = 0.5
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _start_time(pid: int) -> str | None:
    """A process's start time (Linux /proc), to tell the driver from a later process given its pid."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) ": state is field 3, starttime field 22
    return None if fields[0] in ("Z", "X") else fields[19]


def _alive(pid: int, started: str | None) -> bool:
    if started is not None:  # Linux: a zombie (killed, not yet reaped) counts as dead
        return _start_time(pid) == started
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def follow_driver(driver_pid: int) -> None:
    """Pool initializer: this worker exits when the driver process is gone."""
    if sys.platform.startswith("linux"):
        parent = os.getppid()
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != parent:  # the parent died before the request took effect
            os._exit(1)
    started = _start_time(driver_pid)

    def watch() -> None:
        while _alive(driver_pid, started):
            time.sleep(WATCH_PERIOD_S)
        os._exit(1)  # nobody is left to take the results; an episode in flight is abandoned

    threading.Thread(target=watch, name="uav-mj-follow-driver", daemon=True).start()


class Reaper:
    """The reaper process for this driver: start it before the processes it is to clean up, `stop()` it after.
    `remove`: a folder it deletes at the end too."""

    def __init__(self, remove: str | None = None) -> None:
        root = str(Path(__file__).resolve().parents[1])  # `tasks` importable wherever the driver runs from
        path = os.environ.get("PYTHONPATH")
        env = {**os.environ, "PYTHONPATH": root + (os.pathsep + path if path else "")}
        # The pipe's write end stays in this process only (not inheritable): its EOF is this process's death.
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "tasks.campaign.lifetime", str(os.getpid()), *([remove] if remove else [])],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
            start_new_session=True,
        )  # a Ctrl-C meant for the driver spares it
        self._proc.stdout.readline()  # type: ignore[union-attr]  # "ready": it notes processes from now on
        self.pid = self._proc.pid

    def stop(self, timeout_s: float = 10.0) -> None:
        """Close the pipe: it kills what is left of the driver's children it noted, and exits."""
        self._proc.stdin.close()  # type: ignore[union-attr]
        try:
            self._proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._proc.stdout.close()  # type: ignore[union-attr]


def _is_ray(p) -> bool:
    """Ray's executables and scripts live in its package folder; its workers and agents rename themselves ray::*."""
    try:
        cmdline = p.cmdline()
    except Exception:  # psutil.Error: gone, or not ours to read
        return False
    marker = f"{os.sep}ray{os.sep}"
    return bool(cmdline) and (cmdline[0].startswith("ray::") or any(marker in arg for arg in cmdline))


def reap(driver_pid: int, remove: str | None = None) -> None:
    """The reaper's body: note the driver's Ray descendants until stdin closes, then kill those still running and
    delete `remove`."""
    import shutil

    import psutil

    me = os.getpid()
    since = time.time()
    try:
        driver = psutil.Process(driver_pid)
    except psutil.NoSuchProcess:
        return
    noted: dict[int, psutil.Process] = {}
    print("ready", flush=True)
    while True:
        try:
            for p in driver.children(recursive=True):
                if p.pid not in noted and p.pid != me and p.create_time() >= since - 1.0 and _is_ray(p):
                    noted[p.pid] = p
        except psutil.Error:
            pass  # the driver is gone: stdin is at EOF too
        ready, _, _ = select.select([sys.stdin], [], [], WATCH_PERIOD_S / 2)
        if ready and not os.read(sys.stdin.fileno(), 1024):
            break
    for p in noted.values():
        try:
            p.kill()  # psutil checks the pid still names the process it noted
        except psutil.Error:
            pass
    if remove:
        psutil.wait_procs(list(noted.values()), timeout=5.0)  # none of them writes into it any more
        shutil.rmtree(remove, ignore_errors=True)


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    reap(int(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else None)

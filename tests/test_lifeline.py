"""Pool workers die with the command that started them : real processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from atglab.processes import process_stats

# A command whose two tasks write a heartbeat forever, as trials write parts: after the command
# is killed, nothing may write any more. BEAT is the task; each driver maps it on an executor.
BEAT = """
import os, sys, time

def beat(path):
    while True:
        with open(path, "a") as fh:
            fh.write(f"{os.getpid()}\\n")
        time.sleep(0.05)
"""

# On a 2-worker local pool.
DRIVER = (
    BEAT
    + """
if __name__ == "__main__":
    from analyze.trials.runner import LocalProcessPool  # here: the workers need not import it

    list(LocalProcessPool(2).map(beat, [sys.argv[1], sys.argv[1]]))
"""
)


def _session(sid: int) -> list[int]:
    """Pids of the live (not zombie) processes in session `sid`."""
    return [pid for pid, fields in process_stats() if int(fields[3]) == sid and fields[0] != "Z"]


def _start_driver(tmp_path: Path, source: str) -> tuple[subprocess.Popen, Path]:
    """Run `source` as a command in its own session; its two tasks append their pids to beats."""
    script = tmp_path / "driver.py"
    script.write_text(source)
    beats = tmp_path / "beats.txt"
    env = os.environ | {"PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    driver = subprocess.Popen(
        [sys.executable, str(script), str(beats)], env=env, start_new_session=True
    )
    return driver, beats


def _both_beating(beats: Path) -> bool:
    return beats.exists() and len(set(beats.read_text().split())) == 2


def _wait(predicate, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.1)
    return predicate()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_die_when_the_command_is_killed(tmp_path: Path) -> None:
    driver, beats = _start_driver(tmp_path, DRIVER)
    try:
        assert _wait(lambda: _both_beating(beats), 60), "the two workers never started"
        assert len(_session(driver.pid)) >= 4  # command, forkserver, resource tracker, 2 workers
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
        gone = _wait(lambda: not _session(driver.pid), 10)
        left = _session(driver.pid)
        assert gone, f"processes outlived the killed command: {left}"
        size = beats.stat().st_size
        time.sleep(0.3)
        assert beats.stat().st_size == size  # and nothing writes any more
    finally:
        for pid in _session(driver.pid):
            os.kill(pid, signal.SIGKILL)


# On a local Ray with 2 CPUs.
RAY_DRIVER = (
    BEAT
    + """
if __name__ == "__main__":
    from analyze.trials.ray_executor import RayExecutor

    list(RayExecutor(num_cpus=2).map(beat, [sys.argv[1], sys.argv[1]]))
"""
)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_local_ray_and_its_agents_die_when_the_command_is_killed(tmp_path: Path) -> None:
    """Ray's DashboardAgent and RuntimeEnvAgent outlived a SIGKILL of the command by
    over a minute; the lifeline's watchdog takes the whole tree down."""
    pytest.importorskip("ray", reason="Ray is the optional extra [cluster]")
    driver, beats = _start_driver(tmp_path, RAY_DRIVER)
    try:
        assert _wait(lambda: _both_beating(beats), 120), "the two Ray tasks never started"
        before = _session(driver.pid)
        assert len(before) >= 6  # command, GCS, raylet, agents, 2 workers, ...
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
        gone = _wait(lambda: not _session(driver.pid), 15)
        left = {pid: Path(f"/proc/{pid}/cmdline").read_bytes()[:60] for pid in _session(driver.pid)}
        assert gone, f"processes outlived the killed command: {left}"
    finally:
        for pid in _session(driver.pid):
            os.kill(pid, signal.SIGKILL)

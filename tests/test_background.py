"""collect.background: the io thread's and recording writer's scheduling policy."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from collect.background import POLICY_ENV, lower_priority

linux_only = pytest.mark.skipif(sys.platform != "linux", reason="per-thread scheduling is Linux's")


def _policy_in_thread() -> tuple[int, int]:
    """(scheduling policy, nice) of a fresh thread after lower_priority()."""
    out: list[tuple[int, int]] = []

    def body() -> None:
        lower_priority()
        tid = threading.get_native_id()
        out.append((os.sched_getscheduler(tid), os.getpriority(os.PRIO_PROCESS, tid)))

    t = threading.Thread(target=body)
    t.start()
    t.join()
    return out[0]


@linux_only
def test_default_is_a_normal_thread(monkeypatch) -> None:
    monkeypatch.delenv(POLICY_ENV, raising=False)
    before = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    assert _policy_in_thread() == (os.SCHED_OTHER, before)


@linux_only
def test_idle_policy_is_sched_idle_and_leaves_the_main_thread(monkeypatch) -> None:
    monkeypatch.setenv(POLICY_ENV, "idle")
    assert _policy_in_thread()[0] == os.SCHED_IDLE
    assert os.sched_getscheduler(threading.get_native_id()) != os.SCHED_IDLE


def test_unknown_policy_is_one_line_error(tmp_path: Path) -> None:
    env = dict(os.environ, **{POLICY_ENV: "fast"})
    out = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "-m", "collect", "--steps", "2", "--out", str(out), "--quiet"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "collect: error: ATGLAB_BACKGROUND='fast': expected one of normal, idle"
    ]
    assert not out.exists()


@pytest.mark.slow
@linux_only
def test_a_collect_beside_busy_processes_keeps_a_fair_share(tmp_path: Path) -> None:
    """Beside two busy processes on this 2-core machine the collector's fair share is about half
    the machine, so a collect takes about twice its quiet time; background work starved at
    SCHED_IDLE stalled it (25 of 100 actions in 7.5 minutes). A generous bound, so that only a
    stall fails: at most 5x the quiet time, over 30 actions (speed itself is measured by
    `python -m bench.load`)."""
    config = tmp_path / "tiny.toml"
    config.write_text("commit_every = 5\n[world.camera]\nwidth = 160\nheight = 120\n")

    def collect(name: str) -> float:
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "collect", "--steps", "30", "--config", str(config)]
            + ["--out", str(tmp_path / name), "--quiet"],
            check=True,
            timeout=900,
        )
        return time.perf_counter() - start

    quiet = collect("quiet")
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        loaded = collect("loaded")
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
    assert loaded <= 5 * quiet, f"{loaded:.1f} s beside two busy processes, {quiet:.1f} s quiet"

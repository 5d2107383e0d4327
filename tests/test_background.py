"""collect.background: background work at low priority, boosted while the main thread waits."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from collect import background
from collect.background import BACKGROUND_NICE, POLICY_ENV, lower_priority, waiting

linux_only = pytest.mark.skipif(sys.platform != "linux", reason="per-thread scheduling is Linux's")


def _can_leave_idle() -> bool:
    """Whether this process may raise a thread out of SCHED_IDLE (CAP_SYS_NICE or RLIMIT_NICE)."""
    out: list[bool] = []

    def body() -> None:
        tid = threading.get_native_id()
        os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            out.append(True)
        except PermissionError:
            out.append(False)

    t = threading.Thread(target=body)
    t.start()
    t.join()
    return out[0]


class _Worker:
    """A thread that runs lower_priority(), then reports its policy whenever asked."""

    def __init__(self) -> None:
        self._ask = threading.Event()
        self._answer: list[tuple[int, int]] = []
        self._answered = threading.Event()
        self._stop = False
        self.thread = threading.Thread(target=self._body)
        self.thread.start()

    def _body(self) -> None:
        lower_priority()
        while True:
            self._ask.wait()
            self._ask.clear()
            if self._stop:
                return
            tid = threading.get_native_id()
            self._answer.append((os.sched_getscheduler(tid), os.getpriority(os.PRIO_PROCESS, tid)))
            self._answered.set()

    def state(self) -> tuple[int, int]:
        """(scheduling policy, nice) of the worker now."""
        self._answered.clear()
        self._ask.set()
        self._answered.wait(10)
        return self._answer[-1]

    def stop(self) -> None:
        self._stop = True
        self._ask.set()
        self.thread.join()


def _policy_of_worker(body: Callable[[_Worker], None]) -> None:
    worker = _Worker()
    try:
        body(worker)
    finally:
        worker.stop()


@linux_only
def test_default_boost_is_idle_and_normal_while_waiting(monkeypatch) -> None:
    monkeypatch.delenv(POLICY_ENV, raising=False)
    main = threading.get_native_id()

    def check(worker: _Worker) -> None:
        if not _can_leave_idle():  # no way back: background work stays at normal priority
            assert worker.state()[0] == os.SCHED_OTHER
            return
        assert worker.state()[0] == os.SCHED_IDLE
        with waiting():
            assert worker.state()[0] == os.SCHED_OTHER
            with waiting():  # nested waits keep the boost until the outer one ends
                pass
            assert worker.state()[0] == os.SCHED_OTHER
        assert worker.state()[0] == os.SCHED_IDLE
        assert os.sched_getscheduler(main) == os.SCHED_OTHER  # the main thread is untouched

    _policy_of_worker(check)


@linux_only
def test_waiting_forgets_threads_that_ended(monkeypatch) -> None:
    monkeypatch.delenv(POLICY_ENV, raising=False)
    _policy_of_worker(lambda worker: None)
    with waiting():  # the ended worker's id may belong to another thread by now: not touched
        pass
    assert all(t.is_alive() for t in background._threads_registered)


@linux_only
def test_waiting_boosts_a_registered_child_process(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.delenv(POLICY_ENV, raising=False)
    if not _can_leave_idle():
        pytest.skip("this process may not raise a thread out of SCHED_IDLE")
    ready = tmp_path / "ready"
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import pathlib, sys, time; from collect.background import lower_priority; "
            f"lower_priority(); pathlib.Path({str(ready)!r}).touch(); time.sleep(60)",
        ],
    )
    try:
        for _ in range(200):
            if ready.exists():
                break
            time.sleep(0.05)
        background.register_process(child)
        assert os.sched_getscheduler(child.pid) == os.SCHED_IDLE
        with waiting():
            assert os.sched_getscheduler(child.pid) == os.SCHED_OTHER
        assert os.sched_getscheduler(child.pid) == os.SCHED_IDLE
    finally:
        child.kill()
        child.wait()
    with waiting():  # a dead child is dropped
        pass
    assert child not in background._processes_registered


@linux_only
@pytest.mark.parametrize(
    ("name", "expected"),
    [("idle", os.SCHED_IDLE), ("normal", os.SCHED_OTHER), ("nice", os.SCHED_OTHER)],
)
def test_other_policies(monkeypatch, name: str, expected: int) -> None:
    monkeypatch.setenv(POLICY_ENV, name)
    before = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    def check(worker: _Worker) -> None:
        policy, nice = worker.state()
        assert policy == expected
        assert nice == (min(19, before + BACKGROUND_NICE) if name == "nice" else before)
        with waiting():  # no boost outside "boost"
            assert worker.state()[0] == expected

    _policy_of_worker(check)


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
        "collect: error: ATGLAB_BACKGROUND='fast': expected one of boost, normal, batch, idle, nice"
    ]
    assert not out.exists()

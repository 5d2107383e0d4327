"""collect.background: the io thread and the recording writer run at background priority."""

from __future__ import annotations

import os
import sys
import threading

import pytest

from collect.background import BACKGROUND_NICE, POLICY_ENV, lower_priority

linux_only = pytest.mark.skipif(sys.platform != "linux", reason="per-thread scheduling is Linux's")


def _in_thread() -> tuple[int, int]:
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
def test_default_is_sched_idle(monkeypatch) -> None:
    monkeypatch.delenv(POLICY_ENV, raising=False)
    policy, _ = _in_thread()
    assert policy == os.SCHED_IDLE
    # the calling (main) thread is untouched
    assert os.sched_getscheduler(threading.get_native_id()) != os.SCHED_IDLE


@linux_only
def test_nice_policy_raises_nice_only(monkeypatch) -> None:
    monkeypatch.setenv(POLICY_ENV, "nice")
    before = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    policy, nice = _in_thread()
    assert policy == os.SCHED_OTHER
    assert nice == min(19, before + BACKGROUND_NICE)

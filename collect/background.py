"""The priority of the collector's background work: the io thread and the recording writer.

A collector's critical path is its main thread (control loops, rendering, perception, the
learner); PNG encoding, commits and the recording writer only have to keep up on average. The
collector bounds how far they may fall behind (collect.collector.SegmentLog); once the bound is
reached the main thread waits for them, so they must get their share of the CPU whatever else
runs on the machine.

`ATGLAB_BACKGROUND` chooses the policy:
- "normal" (default): the scheduler's default, a fair share for every thread.
- "idle": SCHED_IDLE, preempted at once when any normal thread wakes. On a quiet machine it
  leaves the cores to the main thread and the renderer; beside other busy processes it gets no
  CPU at all, and the collector stalls behind it (docs/studies.md; `python -m bench.load` times
  both quiet and beside busy processes).
The data written are the same under either.
"""

from __future__ import annotations

import os
import threading

from atglab.errors import AtgError

POLICY_ENV = "ATGLAB_BACKGROUND"
POLICIES = ("normal", "idle")


def policy() -> str:
    """The policy in force: ATGLAB_BACKGROUND, or "normal"."""
    name = os.environ.get(POLICY_ENV, "normal")
    if name not in POLICIES:
        raise AtgError(f"{POLICY_ENV}={name!r}: expected one of {', '.join(POLICIES)}")
    return name


def lower_priority() -> None:
    """Put the calling thread (and what it starts later) at the background policy."""
    if policy() == "idle":
        try:
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_IDLE, os.sched_param(0))
        except (OSError, AttributeError):  # not Linux, or refused: a normal thread
            pass

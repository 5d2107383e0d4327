"""Background work yields the CPU to the simulation.

A collector's critical path is its main thread (control loops, rendering, perception, the
learner); PNG encoding, commits and the recording writer only have to keep up on average. On a
machine with few cores they should fill the time the main thread leaves idle instead of slowing
it down. The collector bounds how far they may fall behind (collect.collector.SegmentLog), so the
priority never costs more than that bounded memory.

Linux's SCHED_IDLE does this best: a SCHED_IDLE thread runs at a tiny weight and is preempted at
once when a normal thread (the main thread, llvmpipe's rendering threads) wakes up. A plain nice
value only shares the CPU out more unevenly. Measured side by side with `python -m
bench.collector --pairs 3` (docs/collector.md, Speed): overhead_ratio 1.16, 1.15, 1.22 against
1.27, 1.26, 1.26 with nice +10, and two collects at once finish sooner too (41.3 and 39.6 s
against 44.8 and 42.3 s). `ATGLAB_BACKGROUND=nice` selects the nice +10 policy (for such
comparisons, or where SCHED_IDLE is refused); the data written are the same under either.
"""

from __future__ import annotations

import os
import threading

BACKGROUND_NICE = 10  # added to the process's nice value (so at most 19)
POLICY_ENV = "ATGLAB_BACKGROUND"  # "idle" (default) or "nice"


def lower_priority() -> None:
    """Put the calling thread (and what it starts later) at background priority.

    SCHED_IDLE where the platform allows it, else (or with ATGLAB_BACKGROUND=nice) the thread's
    nice value raised by BACKGROUND_NICE (Linux: both are per thread)."""
    tid = threading.get_native_id()
    if os.environ.get(POLICY_ENV, "idle") != "nice":
        try:
            os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
            return
        except (OSError, AttributeError):  # not Linux, or refused: fall back to nice
            pass
    try:
        nice = os.getpriority(os.PRIO_PROCESS, tid)
        os.setpriority(os.PRIO_PROCESS, tid, min(19, nice + BACKGROUND_NICE))
    except OSError:  # a platform without per-thread nice: same results, only slower
        pass

"""Background work yields the CPU to the simulation.

A collector's critical path is its main thread (control loops, rendering, perception, the
learner); PNG encoding, commits and the recording writer only have to keep up on average. On a
machine with few cores, giving them a lower scheduling priority lets the main thread run whenever
it can, so they fill the time it leaves idle instead of slowing it down. The collector bounds
how far they may fall behind (collect.collector.SegmentLog), so the priority never costs memory.
"""

from __future__ import annotations

import os
import threading

BACKGROUND_NICE = 10  # added to the process's nice value (so at most 19)


def lower_priority() -> None:
    """Lower the calling thread's priority by BACKGROUND_NICE (Linux: nice is per thread)."""
    tid = threading.get_native_id()
    try:
        nice = os.getpriority(os.PRIO_PROCESS, tid)
        os.setpriority(os.PRIO_PROCESS, tid, min(19, nice + BACKGROUND_NICE))
    except OSError:  # a platform without per-thread nice: same results, only slower
        pass

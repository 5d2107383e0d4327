"""Background work yields the CPU to the simulation, but never more than its fair share.

A collector's critical path is its main thread (control loops, rendering, perception, the
learner); PNG encoding, commits and the recording writer only have to keep up on average. On a
machine with few cores they should fill the time the main thread leaves idle instead of slowing
it down. The collector bounds how far they may fall behind (collect.collector.SegmentLog); once
the bound is reached the main thread waits for them.

Policies (`ATGLAB_BACKGROUND`):
- "boost" (default): background threads and the recording writer run at SCHED_IDLE, preempted
  at once when the main thread or the renderer wakes; while the main thread waits for them
  (`waiting()`), they run at normal priority. SCHED_IDLE alone starves them whenever any other
  process on the machine is runnable, and the main thread then waits forever; the boost hands
  them the main thread's share instead. Raising a thread out of SCHED_IDLE needs CAP_SYS_NICE or
  an RLIMIT_NICE that allows nice 0; where it is refused, background work runs at normal
  priority throughout ("normal").
- "normal": the scheduler's default for every thread.
- "batch": SCHED_BATCH, a normal thread's share without its wake-up preemption.
- "idle": SCHED_IDLE without the boost; "nice": nice +10. Both lose their share under load
  (docs/studies.md) and remain for the comparison `python -m bench.load` makes.
The data written are the same under every policy.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import threading
from collections.abc import Iterator
from pathlib import Path

from atglab.errors import AtgError

BACKGROUND_NICE = 10  # "nice": added to the process's nice value (so at most 19)
POLICY_ENV = "ATGLAB_BACKGROUND"
POLICIES = ("boost", "normal", "batch", "idle", "nice")

_lock = threading.Lock()
# What `waiting()` boosts: threads of this process and child processes, each dropped once gone
# (a thread id or pid is reused by the kernel, and a reused one must not be touched).
_threads_registered: list[threading.Thread] = []
_processes_registered: list[subprocess.Popen] = []
_boosted = 0  # nesting depth of waiting()


def policy() -> str:
    """The policy in force: ATGLAB_BACKGROUND, or "boost"."""
    name = os.environ.get(POLICY_ENV, "boost")
    if name not in POLICIES:
        raise AtgError(f"{POLICY_ENV}={name!r}: expected one of {', '.join(POLICIES)}")
    return name


def _set_idle(tid: int) -> bool:
    try:
        os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
        return True
    except (OSError, AttributeError):  # not Linux, refused, or the thread is gone
        return False


def _set_normal(tid: int) -> bool:
    try:
        os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        return True
    except (OSError, AttributeError):
        return False


def lower_priority() -> None:
    """Put the calling thread (and what it starts later) at background priority."""
    tid = threading.get_native_id()
    name = policy()
    if name == "boost":
        # Only where the way back is allowed: a thread that cannot be raised again must not
        # go idle.
        if _set_idle(tid) and _set_normal(tid) and _set_idle(tid):
            with _lock:
                _threads_registered.append(threading.current_thread())
                if _boosted:
                    _set_normal(tid)
    elif name == "idle":
        _set_idle(tid)
    elif name == "batch":
        with contextlib.suppress(OSError, AttributeError):  # not Linux
            os.sched_setscheduler(tid, os.SCHED_BATCH, os.sched_param(0))
    elif name == "nice":
        with contextlib.suppress(OSError):  # a platform without per-thread nice
            nice = os.getpriority(os.PRIO_PROCESS, tid)
            os.setpriority(os.PRIO_PROCESS, tid, min(19, nice + BACKGROUND_NICE))


def register_process(process: subprocess.Popen) -> None:
    """Have `waiting()` boost every thread of a child process too (one that put itself at
    background priority with `lower_priority()`)."""
    if policy() == "boost":
        with _lock:
            _processes_registered.append(process)


def _registered_tids() -> list[int]:
    """The live registered threads' ids, and every thread of each live registered process;
    the dead are dropped."""
    _threads_registered[:] = [t for t in _threads_registered if t.is_alive()]
    _processes_registered[:] = [p for p in _processes_registered if p.poll() is None]
    tids = [t.native_id for t in _threads_registered if t.native_id is not None]
    for process in _processes_registered:
        with contextlib.suppress(OSError):  # it exited meanwhile
            tids += [int(t.name) for t in Path(f"/proc/{process.pid}/task").iterdir()]
    return tids


@contextlib.contextmanager
def waiting() -> Iterator[None]:
    """Around a wait of the main thread for background work: that work runs at normal priority
    meanwhile, so it gets the share the waiting thread leaves (a no-op but under "boost")."""
    global _boosted
    with _lock:
        _boosted += 1
        if _boosted == 1:
            for tid in _registered_tids():
                _set_normal(tid)
    try:
        yield
    finally:
        with _lock:
            _boosted -= 1
            if _boosted == 0:
                for tid in _registered_tids():
                    _set_idle(tid)

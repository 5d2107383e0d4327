"""Worker processes that die with the command that started them (issue 11, item 8).

A process pool's workers are children of the forkserver, not of the command, so when the command
is killed with SIGKILL nothing tells them: they (and the forkserver's resource tracker, which waits
for them) live on and keep writing trials into the folders that a rerun is resuming. A worker
therefore watches the command itself. `die_with(pid)`, run as the pool's initializer:

- asks the kernel to SIGKILL this process when its own parent dies (`prctl(PR_SET_PDEATHSIG)`),
  which covers the forkserver going away;
- starts a daemon thread blocked on a pidfd of the command (Linux >= 5.3), which becomes readable
  the moment the command exits, however it ends; the thread then SIGKILLs this process. Where pidfds
  are missing it polls the pid every half second instead.

SIGKILL, not a clean exit: the worker may be inside a part write, and a killed writer is exactly
the case the collector is built to survive (atomic parts, `--resume`).
"""

from __future__ import annotations

import ctypes
import os
import select
import signal
import sys
import threading
import time

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_POLL_S = 0.5


def die_with(pid: int) -> None:
    """Make this process die (SIGKILL) as soon as process `pid` is gone."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        _kill_self()  # the command died before this worker finished starting
    except (AttributeError, OSError):
        fd = None  # no pidfds here: poll instead
    threading.Thread(target=_watch, args=(pid, fd), name="lifeline", daemon=True).start()


def _watch(pid: int, fd: int | None) -> None:
    if fd is not None:
        select.select([fd], [], [])  # readable once the process has exited
    else:
        while _alive(pid):
            time.sleep(_POLL_S)
    _kill_self()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _kill_self() -> None:
    os.kill(os.getpid(), signal.SIGKILL)

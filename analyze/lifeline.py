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

A local Ray started by the command is a tree of processes that Ray itself mostly takes down with
the command, but two of its agents (DashboardAgent, RuntimeEnvAgent: children of the raylet)
outlived a SIGKILL of the command by over a minute (issue 14). `reap_tree_with(pid)` starts a
small watchdog process, outside the tree, that keeps a list of the command's descendants
(rescanned every second) and SIGKILLs the ones still alive the moment the command is gone.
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

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_POLL_S = 0.5
_RESCAN_S = 0.5  # how often the watchdog refreshes its list of the command's descendants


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


_watchdogs: dict[int, subprocess.Popen] = {}


def reap_tree_with(pid: int) -> subprocess.Popen | None:
    """Start the watchdog that SIGKILLs `pid`'s descendants once `pid` is gone (Linux only;
    one per pid, however often it is asked for).

    It runs in a session of its own (a Ctrl-C of the terminal leaves it to do its job) and ends
    by itself after the command does, whether it ended cleanly or not.
    """
    if pid in _watchdogs and _watchdogs[pid].poll() is None:
        return _watchdogs[pid]
    if not Path("/proc", str(pid)).is_dir():
        return None
    # The tree as it is now goes along, so that a kill before the first rescan still reaps it.
    now = [f"{child}:{start}" for child, start in sorted(_descendants(pid, _processes()))]
    _watchdogs[pid] = subprocess.Popen(
        [sys.executable, "-m", "analyze.lifeline", str(pid), *now],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    return _watchdogs[pid]


def _processes() -> dict[int, tuple[int, int]]:
    """pid -> (parent pid, start time in clock ticks) of every process, from /proc."""
    table = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue  # gone meanwhile
        # Fields after the command name, which may hold spaces and parentheses.
        fields = stat[stat.rindex(")") + 2 :].split()
        table[int(entry.name)] = (int(fields[1]), int(fields[19]))
    return table


def _descendants(pid: int, table: dict[int, tuple[int, int]]) -> set[tuple[int, int]]:
    """(pid, start time) of every process below `pid`."""
    children: dict[int, list[int]] = {}
    for child, (parent, _) in table.items():
        children.setdefault(parent, []).append(child)
    found, stack = set(), list(children.get(pid, []))
    while stack:
        child = stack.pop()
        found.add((child, table[child][1]))
        stack.extend(children.get(child, []))
    return found


def _reap_tree(pid: int, known: set[tuple[int, int]]) -> None:
    try:
        fd: int | None = os.pidfd_open(pid)
    except ProcessLookupError:
        fd = None  # already gone: reap what we were given
    except (AttributeError, OSError):
        return  # no pidfds here: leave the tree to Ray
    while fd is not None:
        known |= _descendants(pid, _processes())
        if select.select([fd], [], [], _RESCAN_S)[0]:  # readable: the command has exited
            break
    me = os.getpid()  # started by the command, so one of its descendants too
    known = {(child, start) for child, start in known if child != me}
    table = _processes()
    for child, start in known:
        if child in table and table[child][1] == start:  # the same process, not a reused pid
            try:
                os.kill(child, signal.SIGKILL)
            except ProcessLookupError:
                pass


if __name__ == "__main__":
    pairs = (arg.split(":") for arg in sys.argv[2:])
    _reap_tree(int(sys.argv[1]), {(int(child), int(start)) for child, start in pairs})

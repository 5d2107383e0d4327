"""The recording writer's own process: Rerun segments are built off the simulation's GIL.

Building a segment's recording is Python work (about 14 ms an action: the graph views, the value
matrix, Rerun's Arrow conversion). On a thread it competes with the simulation's control loop for
the interpreter lock, so the two run one after the other; in a child process it runs on the second
core beside the simulation. The bytes written are the same either way (`write_segment` is one
function of its arguments).

The child comes from a forkserver that has imported the recording code already, so a run (or a
test) pays the imports once per process, not once per run. It ignores SIGINT and SIGTERM: the
collector handles them by committing what it has, and the child must live to write that. It is
killed when its parent (the forkserver, which exits with the collector) goes, so a killed
collector never leaves a writer behind that could rename a recording into a run folder that a
`--resume` is writing. It runs at background priority (collect/background.py).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import signal
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from collect.background import lower_priority

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _child_setup() -> None:
    lower_priority()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the child then exits when its pipe closes
        pass


def _write(path: Path, run_id: str, args: tuple, kwargs: dict[str, Any]) -> None:
    from collect.recording import write_segment

    write_segment(path, run_id, *args, **kwargs)


def _ready() -> None:
    import collect.recording  # noqa: F401  (imported while the simulation starts)


class RecordingWriter:
    """`write_segment` in one child process, calls in order. Started in the constructor (from the
    calling thread, which should outlive it); `close()` waits for what was submitted."""

    def __init__(self) -> None:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["collect.recording"])
        self._pool = ProcessPoolExecutor(
            max_workers=1, mp_context=context, initializer=_child_setup
        )
        self._pool.submit(_ready)  # start the child now, not at the first commit

    def write(self, path: Path, run_id: str, *args: Any, **kwargs: Any) -> None:
        """Write one segment's recording to `path` (see `write_segment`), waiting for it."""
        self._pool.submit(_write, path, run_id, args, kwargs).result()

    def close(self) -> None:
        self._pool.shutdown(wait=True)

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

"""Fault injection for executor tests: a task wrapper whose first attempt kills its own worker.

The first call anywhere (a marker file created with O_EXCL decides, across processes) lets the
run commit `after_commits` segments for real, then SIGKILLs the worker process from inside the
commit, as an OOM kill or a lost node would. Every later call (the retry) runs the task plainly.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class DieOnce:
    fn: Callable[[Any], Any]
    marker: Path
    after_commits: int = 1

    def __call__(self, task: Any) -> Any:
        try:
            os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return self.fn(task)  # not the first attempt: run normally
        from collect.logbook import RunDir

        original = RunDir.commit
        done = [0]

        def commit(run, *args, **kwargs):
            result = original(run, *args, **kwargs)
            done[0] += 1
            if done[0] >= self.after_commits:
                os.kill(os.getpid(), signal.SIGKILL)
            return result

        RunDir.commit = commit
        return self.fn(task)

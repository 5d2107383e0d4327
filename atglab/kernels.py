"""One set of BLAS kernels on every x86-64 machine, so a seed gives the same bytes on any of them.

numpy's and scipy's OpenBLAS choose their matrix kernels by the CPU they find (Haswell, SkylakeX,
Zen, ...), and the kernels round differently in the last bits; the Kalman filter's products then
move a tag estimate, an aspect boundary and, a few actions later, every table of a run. Pinning
the AVX2 kernels (`OPENBLAS_CORETYPE=Haswell`), which every x86-64-v3 CPU runs, makes the tables
of a seed byte-identical across such machines. OpenBLAS reads the variable when numpy loads, so
every package imports atglab before anything imports numpy; a process that loaded numpy first,
or sets the variable itself, keeps its own choice. Other CPUs (no AVX2, ARM) keep OpenBLAS's own.
"""

from __future__ import annotations

import os
import platform
import sys

PINNED_CORE = "Haswell"
_VARIABLE = "OPENBLAS_CORETYPE"


def _runs_avx2() -> bool:
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return {"avx2", "fma"} <= flags
    except OSError:
        pass
    return False


def pin_blas_kernels() -> None:
    """Set OPENBLAS_CORETYPE for this process and its children unless it is too late or set."""
    if _VARIABLE in os.environ or "numpy" in sys.modules:
        return
    if platform.machine().lower() in ("x86_64", "amd64") and _runs_avx2():
        os.environ[_VARIABLE] = PINNED_CORE

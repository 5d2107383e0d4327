"""The code version stamped on every table and manifest: package version + source hash.

The hash covers the Python sources of the pipeline packages, so a resumed run refuses to mix
outputs of two different code versions.
"""

from __future__ import annotations

import functools
import hashlib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

_PACKAGES = ("atglab", "collect", "transform", "learn")


@functools.cache
def code_version() -> str:
    try:
        base = version("atg-lab")
    except PackageNotFoundError:
        base = "0+unknown"
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(path.read_bytes())
    return f"{base}+{digest.hexdigest()[:12]}"


def mujoco_version() -> str:
    try:
        return version("mujoco")
    except PackageNotFoundError:
        return "unknown"

"""Provenance records: package version, git commit and dependency versions.

Every result file pidgym writes (``pidgym evaluate --json``, ``tune``, ``campaign``) embeds
:func:`provenance` so that a number can always be traced to the code that produced it.
"""

from __future__ import annotations

import platform
import subprocess
import sys
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

from pidgym._version import __version__

_DEPENDENCIES = (
    "numpy",
    "scipy",
    "gymnasium",
    "control",
    "numba",
    "matplotlib",
    "stable-baselines3",
    "torch",
)


def _dist_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


@lru_cache(maxsize=1)
def git_commit() -> str | None:
    """Commit hash of the source tree pidgym is imported from, or ``None`` if not a git checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    commit = out.stdout.strip()
    if out.returncode != 0 or not commit:
        return None
    dirty = subprocess.run(
        ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
        capture_output=True,
        text=True,
        timeout=5,
        check=False,
    ).stdout.strip()
    return commit + ("-dirty" if dirty else "")


def provenance() -> dict[str, Any]:
    """Return a JSON-ready record of where a result came from."""
    return {
        "pidgym_version": __version__,
        "git_commit": git_commit(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "dependencies": {name: _dist_version(name) for name in _DEPENDENCIES},
    }

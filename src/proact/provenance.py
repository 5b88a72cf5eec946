"""What build produced a result: the proact version and the git commit of its checkout.

Every study writes this into its `summary.json` ("build") and at the foot of its `summary.md`,
so a figure can be traced to the code that made it (the README quotes studies of several builds).
A result folder written by another build is not re-read as if it were this one's: the commit is
there to compare.
"""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path

import numpy as np

import proact

__all__ = ["build_info", "build_line", "git_commit"]


def git_commit(where: str | Path | None = None) -> str:
    """The git commit of the checkout holding `where` (default: the proact package), with
    " (+ local changes)" when tracked files differ from it; "unknown (...)" outside a git
    checkout or without git."""
    folder = Path(where) if where is not None else Path(proact.__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(folder), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
        if head.returncode != 0:
            return "unknown (not a git checkout)"
        dirty = subprocess.run(
            ["git", "-C", str(folder), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return "unknown (git not available)"
    commit = head.stdout.strip()
    return commit + (" (+ local changes)" if dirty.stdout.strip() else "")


def build_info() -> dict[str, str]:
    """{"proact": version, "commit": `git_commit()`, "python": ..., "numpy": ...}."""
    return {
        "proact": proact.__version__,
        "commit": git_commit(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def build_line(info: dict[str, str] | None = None) -> str:
    """One markdown line naming the build (`build_info()` unless given)."""
    b = build_info() if info is None else info
    return (
        f"_Build: proact {b['proact']}, commit {b['commit']}, "
        f"Python {b['python']}, NumPy {b['numpy']}._"
    )

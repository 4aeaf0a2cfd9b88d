"""What a run was made with: the package's version and git revision, Python's and the
numerical libraries' versions, the machine. No I/O beyond asking git (once, cached)."""

from __future__ import annotations

import functools
import platform
import subprocess
from pathlib import Path

__all__ = ["environment", "git_revision"]


@functools.lru_cache(maxsize=1)
def git_revision() -> str | None:
    """The git commit of the package's source tree (with "+dirty" if it has changes),
    or None when it is not a git checkout (an installed wheel)."""
    here = Path(__file__).resolve().parent
    root = next((p for p in (here, *here.parents) if (p / ".git").exists()), None)
    if root is None:
        return None
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return (rev + ("+dirty" if dirty else "")) if rev else None


@functools.lru_cache(maxsize=1)
def environment() -> dict:
    """``{"version", "git", "python", "numpy", "scipy", "numba", "platform"}``."""
    import numba
    import numpy
    import scipy
    from . import __version__
    return {"version": __version__, "git": git_revision(), "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__, "numba": numba.__version__,
            "platform": platform.platform()}

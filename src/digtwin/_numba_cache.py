"""Where numba keeps its compiled kernels, found before any kernel is declared.

numba caches a kernel beside its source (``__pycache__``) or, where that cannot be
written (a package installed by another user), in the user's cache folder
(``~/.cache/numba``). With neither writable (a service account whose HOME does not
exist) it refuses to declare a cached kernel at all, and ``import digtwin`` failed
with "cannot cache function ...: no locator available". Then the kernels go to a
private folder of this user under the temporary directory (made 0700, used only if
it is this user's own, not a link, and nobody else can write it: numba's cache files
are pickles, which run code when loaded). ``NUMBA_CACHE_DIR``, when set to a folder
that can be written, is numba's and is kept.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

__all__ = ["ensure_cache_dir"]


def _writable(folder: Path) -> bool:
    """Whether a file can be made in `folder` (made if missing), as numba tries it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def _private(folder: Path) -> bool:
    """`folder` made, or found, as this user's own: a folder (not a link), owned by
    this user, writable by nobody else."""
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        st = os.lstat(folder)
    except OSError:
        return False
    return (stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and not st.st_mode & 0o022
            and _writable(folder))


def _user_cache_dir() -> Path:
    # numba's _UserWideCacheLocator: appdirs' user cache folder of the app "numba"
    from numba.misc.appdirs import user_cache_dir
    return Path(user_cache_dir(appname="numba"))


def ensure_cache_dir(package: Path | None = None) -> str | None:
    """Point numba at a writable cache folder when neither its in-tree nor its user-wide
    one can be written; returns the folder chosen (None: numba's own choice stands)."""
    from numba.core import config
    given = os.environ.get("NUMBA_CACHE_DIR") or config.CACHE_DIR
    if given and _writable(Path(given)):
        return None
    package = Path(__file__).parent if package is None else package
    trees = [Path(root) / "__pycache__" for root, _, files in os.walk(package)
             if "__init__.py" in files and not root.endswith("__pycache__")]
    if not given and all(_writable(t) for t in trees):
        return None
    try:
        user = _user_cache_dir()
    except Exception:           # noqa: BLE001 - numba's helper, whatever HOME holds
        user = None
    if not given and user is not None and _writable(user):
        return None
    try:
        folder = Path(tempfile.gettempdir()) / f"digtwin-numba-{os.getuid()}"
        if not _private(folder):
            folder = Path(tempfile.mkdtemp(prefix="digtwin-numba-"))     # 0700, new: this run only
    except OSError:             # no temporary directory can be written either: numba's own error stands
        return None
    os.environ["NUMBA_CACHE_DIR"] = str(folder)      # for worker processes (a sweep's)
    config.CACHE_DIR = str(folder)
    return str(folder)

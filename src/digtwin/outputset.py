"""Output sets: a command's files appear together or not at all.

A command that writes a folder (``--out X``) writes its whole set into a staging folder
beside X (``.X.staging-<pid>-<id>``), then writes ``manifest.json`` (every file's name,
size and SHA-256, the run's id and command line) last, and swaps the staging folder in
for X in one step: ``renameat2(RENAME_EXCHANGE)`` on Linux, which exchanges the two
folders atomically; elsewhere (or on a file system that refuses it) X is first renamed
aside to ``.X.old-<id>`` and the staging folder renamed to X, and a later run puts the
old set back if it finds X missing beside its ``.old`` folder. SIGINT and SIGTERM (and
the other signals of digtwin_early.ENDING) are held back while the swap runs, so an
interrupted command leaves X holding the complete previous set (and the staging folder
removed), a finished one the complete new set.

Files outside the folder that belong to the same run (``--write-rig``, ``--learned``)
are staged beside their targets and renamed into place in the same held-back step,
before the folder, each old file kept aside (a hard link) until the folder is in: a
file that cannot be replaced, or a folder that cannot be swapped, puts back what was
replaced, so the folder and its files land together or not at all.

A folder is one command's set: files in X that no set of digtwin's listed (a user's
notes) are carried into the new set by hard link (copied where links fail); a folder
holding subfolders, or the working folder itself and its parents, is refused before
the command runs. :func:`verify` tells a complete set from anything else.

This is an edge module (files); the numerical core never imports it.
"""

from __future__ import annotations

import ctypes
import datetime
import errno
import glob
import hashlib
import json
import os
import re
import shutil
import signal
import sys
import uuid
from pathlib import Path

from digtwin_early import ENDING

from ._files import refuse_relative_without_working_folder, shown_path, working_folder
from .errors import ParameterError

__all__ = ["OutputSet", "check_output_folder", "verify", "MANIFEST", "run_id"]

#: the manifest's file name inside a set
MANIFEST = "manifest.json"
_FORMAT = "digtwin output set"
_VERSION = 1
_RUN_ID = uuid.uuid4().hex[:12]


def run_id() -> str:
    """This process's run id (in every manifest it writes)."""
    return _RUN_ID


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _plain_name(name) -> bool:
    """A name a manifest may list: a file directly in its folder."""
    return (isinstance(name, str) and name not in ("", ".", "..", MANIFEST) and "/" not in name
            and os.sep not in name and "\0" not in name)


#: the keys of a manifest digtwin writes
_MANIFEST_KEYS = {"format", "version", "run_id", "command", "created", "files", "foreign", "external"}


def _manifest_problem(tree) -> str:
    """What makes `tree` (a manifest read as JSON) not one digtwin writes; "" if nothing.
    Only a plain name inside the folder may be listed, once, with its size and SHA-256;
    a set lists at least one file of its own."""
    if not isinstance(tree, dict) or tree.get("format") != _FORMAT:
        return "it is not a digtwin manifest"
    if type(tree.get("version")) is not int or tree["version"] != _VERSION:     # not true, not 1.0
        return f"its version {tree.get('version')!r:.40} is not {_VERSION}"
    if not (isinstance(tree.get("run_id"), str) and re.fullmatch(r"[0-9a-f]{12}", tree["run_id"])):
        return f"its run id {tree.get('run_id')!r:.40} is not one digtwin gives (12 hexadecimal digits)"
    extra = sorted(set(tree) - _MANIFEST_KEYS)
    if extra:
        return f"it holds {extra[0]!r:.40}, a key digtwin does not write"
    missing = sorted(_MANIFEST_KEYS - set(tree))
    if missing:
        return f"it lacks {missing[0]!r}, a key digtwin writes"
    if not (tree["command"] is None or isinstance(tree["command"], str)):
        return f"its command {tree['command']!r:.40} is not a command line"
    try:
        datetime.datetime.fromisoformat(tree["created"])
    except (TypeError, ValueError):
        return f"its time of creation {tree['created']!r:.40} is not one digtwin writes (ISO 8601)"
    files, foreign, external = tree["files"], tree["foreign"], tree["external"]
    if not isinstance(files, list) or not files:
        return "it lists no files of the set"
    if not isinstance(foreign, list):
        return "its foreign files are not a list"
    if not (isinstance(external, list) and all(isinstance(p, str) and p and "\0" not in p for p in external)):
        return f"its files outside the folder {external!r:.60} are not a list of paths"
    if len(set(external)) != len(external):
        twice = next(p for p in external if external.count(p) > 1)
        return f"it lists {twice!r:.60} outside the folder twice"
    seen = set()
    for e in files:
        if not isinstance(e, dict):
            return f"its entry {str(e)[:40]!r} is not a name, a size and a SHA-256"
        if set(e) != {"name", "size", "sha256"}:
            odd = sorted(set(e) - {"name", "size", "sha256"}, key=str)
            what = (f"holds {odd[0]!r:.40}, a key digtwin does not write" if odd else
                    f"lacks {sorted({'name', 'size', 'sha256'} - set(e))[0]!r}")
            return f"its entry for {str(e.get('name'))[:60]!r} {what}"
        name, size, digest = e["name"], e["size"], e["sha256"]
        if not _plain_name(name):
            return f"it lists {name!r:.60}, not a file in the folder"
        if type(size) is not int or size < 0 or not (isinstance(digest, str) and len(digest) == 64
                                                     and all(c in "0123456789abcdef" for c in digest)):
            return f"its entry for {name!r:.60} has no valid size and SHA-256"
        if name in seen:
            return f"it lists {name!r:.60} twice"
        seen.add(name)
    for name in foreign:
        if not _plain_name(name):
            return f"it lists {name!r:.60} as foreign, not a file in the folder"
        if name in seen:
            return f"it lists {name!r:.60} twice"
        seen.add(name)
    return ""


#: the largest manifest read [bytes] (one of digtwin's lists a few dozen files in a few KiB)
MANIFEST_MAX = 16 << 20


def _manifest_text(path: Path) -> str:
    """The manifest's text: only a regular file of at most MANIFEST_MAX bytes is opened (a
    FIFO would block the open, a link to /dev/zero be read without end), without
    following a link. OSError / ValueError saying what it is otherwise."""
    import stat
    st = os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        raise ValueError("it is a symbolic link, not a file of the set")
    if not stat.S_ISREG(st.st_mode):
        raise ValueError("it is not a regular file (a FIFO, a device or a folder)")
    if st.st_size > MANIFEST_MAX:
        raise ValueError(f"it is {st.st_size} bytes long, more than a manifest is ({MANIFEST_MAX})")
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        data = fh.read(MANIFEST_MAX + 1)
    if len(data) > MANIFEST_MAX:
        raise ValueError(f"it is more than {MANIFEST_MAX} bytes long")
    return data.decode("utf-8")


def _once_each(pairs) -> dict:
    """A JSON object whose every key is there once (json keeps the last of two silently,
    and digtwin writes each once)."""
    tree = dict(pairs)
    if len(tree) != len(pairs):
        twice = next(k for i, (k, _) in enumerate(pairs) if k in (q for q, _ in pairs[:i]))
        raise ValueError(f"it holds the key {twice!r:.40} twice in one object")
    return tree


def _identity(path) -> tuple | None:
    """(device, inode) of `path`, None if it is not there."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _whose_manifest(folder: Path) -> tuple[bool | None, str]:
    """Whose `folder`'s manifest.json is: ``(True, "")`` digtwin's, whole or damaged (a JSON
    object with digtwin's format marker: `verify` says what is wrong with a damaged one);
    ``(False, why)`` a regular file of someone else's, which a set written there would
    replace; ``(None, "")`` none, or no file of anyone's (a FIFO, a device, a link)."""
    if not os.path.lexists(folder / MANIFEST):
        return None, ""
    try:
        tree = json.loads(_manifest_text(folder / MANIFEST))
    except UnicodeDecodeError:
        return False, "it is not UTF-8 text"
    except (ValueError, RecursionError) as exc:
        return (None, "") if str(exc).startswith("it ") else (False, "it is not JSON")
    except OSError:
        return None, ""
    if isinstance(tree, dict) and tree.get("format") == _FORMAT:
        return True, ""
    return False, "it is not a digtwin manifest"


def _holds_a_set(folder: Path) -> bool:
    """True if `folder` holds a digtwin manifest, whole or damaged: a set is there."""
    return _whose_manifest(folder)[0] is True


def _set_above(path: Path, but: Path | None = None) -> Path | None:
    """The output set a folder above `path` (resolved) holds, other than `but`; None if none:
    a set or a file written there would leave that set not complete (its manifest does not
    list it, or lists what it replaces), and the set could not be written again."""
    return next((up for up in path.resolve().parents if up != but and _holds_a_set(up)), None)


def _read_manifest(folder: Path, why: list | None = None):
    """The manifest of `folder` if it is one digtwin writes, else None (the reason appended
    to `why`)."""
    try:
        tree = json.loads(_manifest_text(folder / MANIFEST), object_pairs_hook=_once_each)
    except FileNotFoundError:
        problem, tree = "there is none", None
    except OSError as exc:
        problem, tree = f"it cannot be read ({exc.strerror or exc})", None
    except ValueError as exc:       # (UnicodeDecodeError and JSONDecodeError are ValueErrors)
        problem = (str(exc) if str(exc).startswith("it ") else "it cannot be read as JSON")
        tree = None
    except RecursionError:
        problem, tree = "it nests too deeply to be read", None
    else:
        problem = _manifest_problem(tree)
    if problem:
        if why is not None:
            why.append(problem)
        return None
    return tree


def verify(folder) -> dict:
    """Check an output folder against its manifest: ``{"complete": bool, "reason": str,
    "run_id": ..., "files": [...]}``; complete when every listed file is there, a file of
    its own (not a symbolic link), with its size and hash, and nothing but foreign files
    (listed as such) is beside them."""
    from ._files import as_path, shown_path
    given = folder
    folder = as_path(folder, "folder")
    if str(given).strip() == "" or "\0" in str(given):
        raise ParameterError(f"folder = {str(given)!r:.60} " + ("is empty" if "\0" not in str(given) else
                             "holds a NUL character") + ": give the path of an output folder")
    shown = shown_path(folder)

    def incomplete(reason, tree=None):
        return {"complete": False, "reason": reason, "run_id": None if tree is None else tree["run_id"],
                "files": [] if tree is None else tree["files"]}
    if not folder.is_dir():
        return incomplete(f"{shown} " + ("is not a folder" if os.path.lexists(folder) else "does not exist"))
    why = []
    tree = _read_manifest(folder, why)
    if tree is None:
        return incomplete(f"{shown} has no digtwin manifest" if why == ["there is none"]
                          else f"{shown}'s manifest is not one digtwin writes: {why[0]}")
    for entry in tree["files"]:
        p = folder / entry["name"]
        if p.is_symlink():
            return incomplete(f"{shown_path(p)} is a symbolic link, not a file of the set", tree)
        if not p.is_file():
            return incomplete(f"{shown_path(p)} " + ("is not a regular file (a FIFO, a device or a folder)"
                                                     if os.path.lexists(p) else "is missing"), tree)
        if p.stat().st_size != entry["size"] or _sha256(p) != entry["sha256"]:
            return incomplete(f"{shown_path(p)} differs from the manifest", tree)
    listed = {e["name"] for e in tree["files"]} | set(tree.get("foreign", [])) | {MANIFEST}
    extra = sorted(p.name for p in folder.iterdir() if p.name not in listed)
    if extra:
        return incomplete(f"{shown} holds files the manifest does not list: "
                          f"{', '.join(shown_path(n) for n in extra)}", tree)
    return {"complete": True, "reason": "", "run_id": tree["run_id"], "files": tree["files"]}


#: the name of a staged file of digtwin's (``.NAME.digtwin-PID-HEX[.old].tmp``): one of a
#: process that is gone is a leftover of a run cut short; a user's ``.notes.tmp`` or
#: ``.thesis.20241225.tmp`` is not one (digtwin writes no other temporary file into a set's
#: folder: they are written in the staging folder)
_TEMPORARY = re.compile(r"\..+\.digtwin-(\d+)-[0-9a-f]{8}(?:\.old)?\.tmp")

#: the longest name [bytes] a folder or file keeps in the names of its side folders and
#: files (staging, old set, temporary): they add up to 30 characters, and a name may have
#: 255 (NAME_MAX); a longer one is shortened there with a hash of it
SIDE_NAME_MAX = 200


def side_name(name: str) -> str:
    """`name` as it appears in the names of its side folders and files: itself, or, beyond
    :data:`SIDE_NAME_MAX` bytes, its start and a hash of it (the same for the same name)."""
    if len(name.encode("utf-8", "surrogateescape")) <= SIDE_NAME_MAX:
        return name
    digest = hashlib.sha256(name.encode("utf-8", "surrogateescape")).hexdigest()[:12]
    head = name
    while len(head.encode("utf-8", "surrogateescape")) > SIDE_NAME_MAX - 13:
        head = head[:-1]
    return f"{head}~{digest}"


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def _recover(target: Path) -> None:
    """Clean what earlier runs left beside `target`: staging folders of processes that
    are gone; an ``.old`` set whose swap was cut short (put back when `target` is missing)."""
    parent = target.parent
    if not parent.is_dir():
        return
    side = glob.escape(side_name(target.name))
    for p in parent.glob(f".{side}.staging-*"):
        try:
            pid = int(p.name.rsplit("staging-", 1)[1].split("-")[0])
        except (IndexError, ValueError):
            continue
        if not _pid_alive(pid) or pid == os.getpid():
            shutil.rmtree(p, ignore_errors=True)
    for p in sorted(parent.glob(f".{side}.old-*")):
        if not target.exists():
            os.rename(p, target)
        else:
            shutil.rmtree(p, ignore_errors=True)
    for p in parent.glob(f".{side}.digtwin-*.tmp"):       # a staged external file of a dead run
        try:
            pid = int(p.name.split(".digtwin-", 1)[1].split("-")[0])
        except (IndexError, ValueError):
            continue
        if not _pid_alive(pid):
            p.unlink(missing_ok=True)


def check_parents(p: Path, given, option: str) -> None:
    """The nearest existing folder above `p` must be a folder (not a file or a device)."""
    for q in p.absolute().parents:
        if q.exists():
            if not q.is_dir():
                raise ParameterError(f"{option} = {str(given)!r}: {str(q)!r} above it is not a folder (a file or a device)")
            return


def _working_folder(p: Path, given, option: str):
    """The working folder; a relative path to write with none is refused by name."""
    refuse_relative_without_working_folder(p, f"{option} = {str(given)!r}")
    return working_folder()


def check_output_file(path, option: str) -> Path:
    """Refuse, before any work, a file to write that cannot be one: a folder, or a path
    below a file."""
    p = Path(path)
    if str(path).strip() == "":
        raise ParameterError(f"{option} = {str(path)!r}: give a file name")
    _working_folder(p, path, option)
    if p.is_dir():
        raise ParameterError(f"{option} = {str(path)!r} is a folder, not a file")
    check_parents(p, path, option)
    return p


def check_output_folder(path, option: str = "--out") -> Path:
    """Refuse, before any work, a folder digtwin must not replace: a file, the working
    folder or one of its parents, or a folder that holds subfolders."""
    p = Path(path)
    if str(path).strip() == "":
        raise ParameterError(f"{option} = {str(path)!r}: give a folder name")
    cwd = _working_folder(p, path, option)
    try:
        resolved = p.resolve()
    except (OSError, RuntimeError) as exc:
        raise ParameterError(f"{option} = {str(path)!r} cannot be resolved: {exc}") from None
    if (cwd is not None and (resolved == cwd or resolved in cwd.parents)) or resolved == Path(resolved.anchor):
        raise ParameterError(f"{option} = {str(path)!r} is the working folder or one of its parents; the "
                             "output set replaces its folder as a whole: give a folder of its own (e.g. out/run)")
    if p.exists() and not p.is_dir():
        raise ParameterError(f"{option} = {str(path)!r} is a file, not a folder")
    if p.is_symlink() and not resolved.parent.is_dir():
        # as through_link refuses a file's: a dangling link would make its whole chain of folders
        raise ParameterError(f"{option} = {str(path)!r} is a symbolic link to {str(resolved)!r}, whose folder does "
                             "not exist: make it, or give the folder itself")
    most = _name_max(resolved.parent if resolved.parent.is_dir() else (cwd or Path(resolved.anchor)))
    for part in p.parts:
        n = len(part.encode("utf-8", "surrogateescape"))
        if part != p.anchor and n > most:
            raise ParameterError(f"{option} = {str(path)[:40]!r}...: its part {part[:20]!r}... is {n} bytes long, "
                                 f"more than a name may have here ({most}): give a shorter name")
    check_parents(p, path, option)
    up = _set_above(resolved)
    if up is not None:
        raise ParameterError(f"{option} = {str(path)!r} is inside the output set {shown_path(up)} (it has a "
                             "digtwin manifest): a set written there would leave that one not complete; "
                             "give a folder outside it")
    if p.is_dir():
        theirs, why = _whose_manifest(p)
        if theirs is False:
            raise ParameterError(f"{option} = {str(path)!r} holds a {MANIFEST} digtwin did not write ({why}), "
                                 f"and the set writes its own there: move that file, or give another folder")
    if p.is_dir():
        subs = sorted(q.name for q in p.iterdir() if q.is_dir() and not q.is_symlink())
        if subs:
            sets = [s for s in subs if _holds_a_set(p / s)]
            what = ("(output sets of their own are not part of this one's)" if sets else
                    "that are not part of a digtwin output set")
            raise ParameterError(f"{option} = {str(path)!r} holds folders ({', '.join(subs[:3])}"
                                 f"{', ...' if len(subs) > 3 else ''}) {what}: give a new folder, an empty one, "
                                 "or one digtwin wrote")
    return p


def _default_name(option) -> str:
    """A file name to suggest for a file an option writes."""
    return {"--write-rig": "identified_rig.toml", "--write-spread": "spread.toml",
            "--learned": "learned.json"}.get(option or "", "file")


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    if fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):       # EINVAL, ENOSYS, EOPNOTSUPP: the file system cannot; fall back
        return False
    raise OSError(err, os.strerror(err), str(b))


#: how deep the held-back blocks are nested (a signal handler asks :func:`holding`)
_HOLD_DEPTH = [0]


def holding() -> bool:
    """True inside a held-back block: a signal handler must only note the signal, not
    raise (a signal that reached the process just before the block was entered has its
    Python-level handler run inside it, whatever the signal mask says)."""
    return _HOLD_DEPTH[0] > 0


class _Held:
    """SIGINT, SIGTERM and the other signals of ENDING held back (delivered when the block
    ends; a handler that runs inside it only notes the signal, see :func:`holding`)."""

    def __enter__(self):
        self._mask = None
        if hasattr(signal, "pthread_sigmask"):
            self._mask = signal.pthread_sigmask(signal.SIG_BLOCK, set(ENDING))
        _HOLD_DEPTH[0] += 1
        return self

    def __exit__(self, *exc):
        _HOLD_DEPTH[0] -= 1
        if self._mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, self._mask)
        return False


def through_link(path, option: str | None = None) -> Path:
    """The file to write for `path`: a symbolic link's target (the file the user keeps,
    which a rename over the link would leave as it was, the link replaced), else `path`.
    ParameterError when the link points into a folder that does not exist."""
    final = Path(path)
    if not final.is_symlink():
        return final
    what = f"{option} {final}" if option else str(final)
    try:
        os.stat(final)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ParameterError(f"{what} is a loop of symbolic links: give a file, or a link to one") from None
    target = Path(os.path.realpath(final))
    if not target.parent.is_dir():
        raise ParameterError(f"{what} is a symbolic link to {target}, whose folder does not exist: make it, or "
                             "give the file itself")
    return target


class OutputSet:
    """Stage a command's output folder (and its files elsewhere) and commit them together.

    ``with OutputSet("out/X", command="digtwin dig ...") as s:`` write into ``s.dir``
    (and to ``s.external(path)`` for a file outside the folder); leaving the block
    without an exception commits (manifest, then the swap); with one, everything staged
    is removed and X is left as it was. ``s.shown(path)`` maps a staged path to where
    it ends up. `target` None: only external files.
    """

    #: the last set this process opened (the interrupt message asks it whether it committed)
    current = None

    def __init__(self, target=None, *, command: str = "", option: str = "--out", keep: bool = False):
        self.target = None if target is None else Path(target)
        # a symbolic link to a folder: the set is staged beside the folder it points to and
        # swapped in there (the link stays, and keeps pointing to the new set)
        self.link = None
        if self.target is not None and self.target.is_symlink():
            self.link = self.target
            self.target = Path(os.path.realpath(self.target))
        elif self.target is not None and ".." in self.target.parts:
            # `up/..` is the folder above where up points, as the kernel reads it, where a
            # path's lexical parent and a name made from it (the staging folder's) would differ
            self.target = Path(os.path.realpath(self.target.parent)) / self.target.name
        self.command = command
        self.option = option
        self.keep = keep            # the old set's files the new one does not rewrite stay in it (bench, identify)
        self.dir = None
        self.committed = False
        self._external = []     # (staged, final)
        self._inside = []       # (staged, final, option): files named into the folder by an option
        self._dropped = set()   # the old set's files that the new one, keeping the rest, must not keep
        self._options = {}      # final path of an external file -> the option that named it
        self._inputs = set()    # names of files in the folder that the run reads (kept in the new set)
        self.leftover = []      # (folder, why): an old set the commit could not remove

    def __enter__(self):
        if self.target is not None:
            check_output_folder(self.target, self.option)
            made = [q for q in (self.target.parent, *self.target.parent.parents) if not q.exists()]
            try:
                self.target.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                for q in made:              # deepest first: what this set made, if still empty
                    try:
                        q.rmdir()
                    except OSError:
                        pass
                raise ParameterError(f"{self.option} = {str(self.target)!r}: its folder cannot be made "
                                     f"({exc.strerror or exc})") from None
            self._made = made               # the parents this set made, removed if it aborts empty
            _recover(self.target)
            self.dir = (self.target.parent
                        / f".{side_name(self.target.name)}.staging-{os.getpid()}-{uuid.uuid4().hex[:8]}")
            OutputSet.current = self          # first: an error making the folder names the target
            self.dir.mkdir()
            # the staging folder's handle and its parent's identity: a parent renamed during
            # the run takes the staging folder along, which abort then finds through it
            self._dir_fd = os.open(self.dir, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
            self._parent_id = _identity(self.target.parent)
        OutputSet.current = self
        return self

    def check_external(self, path, option: str | None = None) -> Path:
        """Refuse, before any work, a file outside the folder (given by `option`) that the
        set would lose or that would take the set's place: the folder itself, a folder
        above it, the set's own manifest. Returns its final path."""
        final = through_link(path, option)
        what = f"{option} = {str(path)!r}" if option else repr(str(path))
        if self.target is not None and final.resolve() == self.target.resolve():
            raise ParameterError(f"{what} is the {self.option} folder itself, which the output set replaces: "
                                 f"give a file name (e.g. {self.option} {self.target.name} and "
                                 f"{option or 'the file'} {self.target.name}/{_default_name(option)})")
        if self.target is not None and final.resolve() in self.target.resolve().parents:
            raise ParameterError(f"{what} is a folder above the {self.option} folder {str(self.link or self.target)!r}"
                                 ": give a file name")
        if self.target is not None and final.parent.resolve() == self.target.resolve() and final.name == MANIFEST:
            raise ParameterError(f"{what}: the output set of {self.option} {self.target} writes a {MANIFEST} "
                                 "of its own (the list of its files), and one of the two would be lost: give the "
                                 "file another name or put it outside the folder")
        ours = None if self.target is None else self.target.resolve()
        up = _set_above(final, but=ours)          # this run's --out it joins
        if up is not None:
            again = (f" (to go on from the one it holds, copy it out first: cp {shown_path(path)} "
                     f"{shown_path(final.name)})" if os.path.lexists(final) else "")
            raise ParameterError(f"{what} is inside the output set {shown_path(up)} (it has a digtwin "
                                 "manifest): a file written there would leave that set not complete; give a "
                                 f"path outside it{again}")
        return final

    def external(self, path, option: str | None = None) -> Path:
        """Where to write `path` (a file outside the folder, given by `option`) so that it
        lands with the set. A file named into the folder itself joins the set at the
        commit, unless the set wrote a file of that name (then nothing is committed)."""
        final = self.check_external(path, option)
        if self.target is not None and final.parent.resolve() == self.target.resolve():
            inside = self.dir / ".inside"
            inside.mkdir(exist_ok=True)
            self._inside.append((inside / final.name, final, option))
            return inside / final.name
        if self.target is not None and self.target.resolve() in final.resolve().parents:
            raise ParameterError(f"{final} lies in a subfolder of {self.option} {self.target}, which the output "
                                 "set replaces: write it into the folder itself or elsewhere")
        final.parent.mkdir(parents=True, exist_ok=True)
        _recover(final)
        staged = final.parent / f".{side_name(final.name)}.digtwin-{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp"
        self._external.append((staged, final))
        self._options[final] = option
        return staged

    def keep_input(self, path) -> bool:
        """Keep in the new set a file the run reads from the folder it replaces (a
        reference ``X/trajectory.csv`` simulated with ``--out X``), unless the new set
        writes one of that name: the run's record names it, and it must still be there.
        True if `path` lies in the folder."""
        if self.target is None or path is None:
            return False
        try:
            p = Path(os.path.realpath(path))
            inside = p.parent == Path(os.path.realpath(self.target)) and p.is_file()
        except (OSError, ValueError):
            return False
        if inside:
            self._inputs.add(p.name)
        return inside

    def places(self):
        """(path, option) of where this set writes: the folder, then each external file."""
        out = [] if self.target is None else [(self.link or self.target, self.option)]
        return out + [(final, self._options.get(final)) for _, final in self._external]

    def drop(self, names) -> list:
        """Leave the old set's files `names` out of the new set (a set that keeps what it
        does not rewrite, where a kept file would describe one it rewrote); returns those
        of them the folder holds now."""
        self._dropped |= set(names)
        if self.target is None or not self.target.is_dir():
            return []
        return sorted(n for n in names if (self.target / n).is_file())

    def shown(self, path) -> Path:
        """The final path of a staged file."""
        p = Path(path)
        for staged, final in self._external:
            if p == staged:
                return final
        for staged, final, _ in self._inside:
            if p == staged:
                return final
        if self.dir is not None:
            try:
                return (self.link or self.target) / p.relative_to(self.dir)
            except ValueError:
                pass
        return p

    def renames(self):
        """(staged, final) pairs: the staging folder and each external file."""
        out = [(staged, final) for staged, final, _ in self._inside] + list(self._external)
        if self.dir is not None:
            out.append((self.dir, self.link or self.target))     # after the files inside it
        return out

    def _manifest(self, foreign):
        # a symbolic link (a user's, carried as it was) is not a file of the set: listed as foreign
        entries = list(self.dir.iterdir())
        foreign = set(foreign) | {p.name for p in entries if p.is_symlink()}
        files = sorted(p for p in entries if p.is_file() and p.name != MANIFEST and p.name not in foreign)
        tree = {"format": _FORMAT, "version": _VERSION, "run_id": _RUN_ID, "command": self.command,
                "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "files": [{"name": p.name, "size": p.stat().st_size, "sha256": _sha256(p)}
                          for p in files],
                "foreign": sorted(foreign),
                "external": [str(final) for _, final in self._external]}
        tmp = self.dir / (MANIFEST + ".tmp")
        tmp.write_text(json.dumps(tree, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, self.dir / MANIFEST)

    def _carry_foreign(self) -> list:
        """Hard-link into the staging folder the files of the old folder no digtwin set listed."""
        if not self.target.is_dir():
            return []
        old = _read_manifest(self.target)
        ours = {MANIFEST} if old is None or self.keep else {e["name"] for e in old["files"]} | {MANIFEST}
        listed = set() if old is None else {e["name"] for e in old["files"]}
        carried = []
        for p in self.target.iterdir():
            if (p.is_dir() and not p.is_symlink()) or (p.name in ours and p.name not in self._inputs) \
                    or p.name in self._dropped or os.path.lexists(self.dir / p.name):
                continue
            m = _TEMPORARY.fullmatch(p.name)
            if m and not _pid_alive(int(m.group(1))):
                continue                   # a staged file of a digtwin run cut short
            try:                           # a symbolic link stays one (to a folder, or dangling, too)
                os.link(p, self.dir / p.name, follow_symlinks=False)
            except OSError:
                if p.is_symlink():
                    os.symlink(os.readlink(p), self.dir / p.name)
                else:
                    shutil.copy2(p, self.dir / p.name)
            if not (self.keep and p.name in listed) and p.name not in self._inputs:
                carried.append(p.name)     # foreign: kept, not listed as the set's (an input read is)
        return carried

    def _join_inside(self) -> None:
        """Move the files named into the folder by an option into the set, refusing a
        name the set itself wrote (one of the two would be lost)."""
        for staged, final, option in self._inside:
            if (self.dir / final.name).exists():
                what = f"{option} {final}" if option else str(final)
                raise ParameterError(f"{what}: the output set of {self.option} {self.target} writes a "
                                     f"{final.name} of its own, and one of the two would be lost: give the "
                                     "file another name or put it outside the folder")
        for staged, final, _ in self._inside:
            os.replace(staged, self.dir / final.name)
        if self._inside:
            os.rmdir(self.dir / ".inside")

    def commit(self) -> None:
        if self.dir is not None:
            self._join_inside()
        with _Held():
            if self.dir is not None:
                self._manifest(self._carry_foreign())
            # the files outside the folder first, each old one kept aside until the folder is
            # in: a file that cannot be replaced (or a folder that cannot be swapped) puts
            # back what was replaced, so the set and its files land together or not at all
            kept = []           # (final, its old content aside or None: it did not exist)
            try:
                for staged, final in self._external:
                    aside = None
                    if final.exists():
                        aside = staged.with_name(staged.name[:-len(".tmp")] + ".old.tmp")
                        try:
                            os.link(final, aside)
                        except OSError:
                            try:
                                shutil.copy2(final, aside)
                            except BaseException:
                                aside.unlink(missing_ok=True)
                                raise
                    try:
                        os.replace(staged, final)
                    except BaseException:
                        if aside is not None:
                            aside.unlink(missing_ok=True)
                        raise
                    kept.append((final, aside))
                if self.dir is not None:
                    self._swap_in()
            except BaseException:
                for final, aside in reversed(kept):
                    try:
                        if aside is None:
                            final.unlink(missing_ok=True)
                        else:
                            os.replace(aside, final)
                    except OSError:
                        pass
                raise
            finally:
                for _, aside in kept:
                    if aside is not None:
                        try:
                            aside.unlink(missing_ok=True)
                        except OSError:
                            pass
            self.committed = True
        self._close()

    def _swap_in(self) -> None:
        if not self.target.exists():
            os.rename(self.dir, self.target)
        elif _exchange(self.dir, self.target):
            self._remove_old(self.dir)       # now the old set
        else:
            old = self.target.parent / f".{side_name(self.target.name)}.old-{uuid.uuid4().hex[:8]}"
            os.rename(self.target, old)
            try:
                os.rename(self.dir, self.target)
            except BaseException:
                os.rename(old, self.target)
                raise
            self._remove_old(old)

    def _remove_old(self, folder: Path) -> None:
        """Remove the old set, swapped out; what cannot be removed (a file made immutable, a
        folder without write permission) is said, not left without a word."""
        errors = []
        shutil.rmtree(folder, onerror=lambda fn, path, exc: errors.append((path, exc[1])))
        if folder.exists():
            why = next((getattr(e, "strerror", None) or str(e) for _, e in errors), "unknown")
            self.leftover.append((folder, why))

    def abort(self) -> None:
        if self.committed:
            self._close()
            return
        if self.dir is not None:
            moved = self._staged_now()
            # a write after the rename made the staging path again (and its parent with it),
            # not a folder the user made there since
            remade = moved != self.dir and self.dir.is_dir()
            if moved is not None and moved != self.dir:    # its parent was renamed during the run
                shutil.rmtree(moved, ignore_errors=True)
            shutil.rmtree(self.dir, ignore_errors=True)
            parent = self.target.parent
            if remade and _identity(parent) not in (None, self._parent_id):
                try:
                    parent.rmdir()                           # empty: made by that write
                except OSError:
                    pass
            for q in getattr(self, "_made", ()):            # deepest first; kept if anything is in it
                try:
                    q.rmdir()
                except OSError:
                    break
            self._close()
        for staged, _ in self._external:
            try:
                staged.unlink()
            except OSError:
                pass

    def parent_moved(self) -> bool:
        """True if the folder X is written into was renamed or removed during the run."""
        pid = getattr(self, "_parent_id", None)
        return pid is not None and _identity(self.target.parent) != pid

    def _staged_now(self) -> Path | None:
        """Where the staging folder is now (its parent may have been renamed), through its
        handle (Linux's /proc/self/fd); its first path where that cannot be told, None if
        it is gone."""
        fd = getattr(self, "_dir_fd", None)
        if fd is None:
            return self.dir
        try:
            real = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            return self.dir
        return None if real.endswith(" (deleted)") else Path(real)

    def _close(self) -> None:
        fd, self._dir_fd = getattr(self, "_dir_fd", None), None
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()
        return False


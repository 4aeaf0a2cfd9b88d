"""The command line: verify (is an output folder the complete set its manifest lists?)."""

from __future__ import annotations

from pathlib import Path

from .._files import shown_path
from ._common import _UsageError, _print


def _cmd_verify(args):
    from ..outputset import verify
    if args.folder.strip() == "":
        raise _UsageError(f"FOLDER = {args.folder!r}: give a folder name (e.g. out/dig)")
    folder = Path(args.folder)
    if not folder.is_dir():
        raise _UsageError(f"FOLDER = {args.folder!r} " + ("is not a folder" if folder.exists() else "does not exist")
                          + ": give an output folder digtwin wrote (e.g. out/dig)")
    v = verify(folder)
    text = (f"{shown_path(args.folder)}: complete ({len(v['files'])} files of run {v['run_id']})" if v["complete"]
            else f"{shown_path(args.folder)}: not complete: {v['reason']}")
    _print(args, v, text)
    if not v["complete"]:
        raise SystemExit(1)          # as cmp and diff: 1 is "not the same", 2 a bad input

"""Staged output directories: a command's files appear in ``--out DIR`` all at once or not at all.

A command writes into a fresh stage directory next to the target; when it
finishes (verified or not) the files are moved into the target, replacing
files of the same name; when it fails, the stage is removed and the target is
left as it was ("nothing written half-way").
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from cpgdesign.design.errors import SpecError

__all__ = ["staged_output"]


@contextlib.contextmanager
def staged_output(out_dir: str | Path):
    """Context manager yielding a stage directory whose files are moved into ``out_dir`` on success.

    Parameters
    ----------
    out_dir : str or Path
        Target directory (created if missing).

    Yields
    ------
    Path
        Stage directory to write into.

    Raises
    ------
    SpecError
        If ``out_dir`` exists and is not a directory, or cannot be created.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SpecError(f"--out {out}: exists and is not a directory")
    parent = out.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.stage-", dir=parent))
    except OSError as exc:
        raise SpecError(f"--out {out}: cannot create ({exc.strerror})") from None
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    out.mkdir(parents=True, exist_ok=True)
    for src in sorted(stage.rglob("*")):
        dst = out / src.relative_to(stage)
        if src.is_dir():
            dst.mkdir(parents=True, exist_ok=True)
        else:
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
    shutil.rmtree(stage, ignore_errors=True)

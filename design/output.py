"""Staged output directories: a command's files appear in ``--out DIR`` all at once or not at all.

A command writes into a fresh stage directory next to the target; when it
finishes (verified or not) the files are moved into the target, replacing
files of the same name; when it fails, the stage is removed and the target is
left as it was ("nothing written half-way").
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from cpgdesign.design.errors import SpecError

__all__ = ["staged_output", "json_safe", "write_json", "cpgdesign_version"]


def cpgdesign_version() -> str:
    """Installed cpgdesign version (``"unknown"`` outside an install)."""
    try:
        from importlib.metadata import version

        return version("cpgdesign")
    except Exception:  # pragma: no cover - not installed
        return "unknown"


def json_safe(obj):
    """Plain-JSON form of nested dicts/lists with numpy scalars: non-finite floats become ``null``.

    JSON has no NaN or infinity; ``json.dumps`` would write invalid ``NaN`` tokens.
    """
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def write_json(path, obj) -> Path:
    """Write ``json_safe(obj)`` as indented JSON (strict: no NaN) with a final newline."""
    path = Path(path)
    path.write_text(json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path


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

"""``verify.json`` of a verification run: the one place its :class:`VerifyDocument` is made.

The run (:func:`cpgdesign.verification.run.verify`) collects what it measured in a
:class:`Findings` (values by ``verify.json`` key, the failed checks in the order they were
found, wall times); :func:`verify_document` turns the run's header and its findings into
the document, and :func:`build_failure_document` does the same for C that did not build.
Nothing here writes a file: the command adapter (:mod:`cpgdesign.cli.commands.verify`)
writes the document through :meth:`VerifyDocument.write`.
"""

from __future__ import annotations

import math
import os
import time
from contextlib import contextmanager
from pathlib import Path

from cpgdesign.design.documents import VerifyDocument

from .build import Manifest
from .cosim import Scenario

__all__ = ["Findings", "report_header", "verify_document", "build_failure_document", "status_bit_counts",
           "status_phrase", "STATUS_ORDER"]


class Findings:
    """What a run has measured so far.

    Attributes
    ----------
    values : dict
        ``verify.json`` keys (JSON names) and their values.
    failed : list of str
        The checks that failed, one line each, in the order they were made.
    timings : dict
        Wall time of each part of the run (s), ``verify.json`` ``timings_s``.
    """

    def __init__(self):
        self.values: dict = {}
        self.failed: list[str] = []
        self.timings: dict = {}

    def add(self, **values) -> None:
        """Record ``verify.json`` keys (a later value replaces an earlier one)."""
        self.values.update(values)

    def fail(self, *messages: str) -> None:
        """Record failed checks."""
        self.failed.extend(messages)

    @contextmanager
    def timed(self, name: str):
        """Time the ``with`` block as ``timings[name]`` (not recorded when the block raises)."""
        tic = time.perf_counter()
        yield
        self.timings[name] = time.perf_counter() - tic


def report_header(manifest: Manifest, sc: Scenario, target: str, design_path) -> dict:
    """The keys every ``verify.json`` has, whatever the run found: what was verified, where, how long.

    The four contract metrics start as null and are replaced by the run's values.

    Parameters
    ----------
    manifest : Manifest
        Of the generated directory.
    sc : Scenario
    target : str
    design_path : path
        The design.json the run used; recorded relative to ``manifest.gendir`` (``design.json``
        for the copy codegen writes), so that verify.json stays true when the directories
        are moved or archived.

    Returns
    -------
    dict
    """
    m = manifest
    return {"target": target, "scenario": sc.name, "max_rel_error": None, "discretization_error": None,
            "tracking_error": None, "effort_ratio": None, "name": m.name, "controller": m.controller, "real": m.real,
            "dt": m.dt, "t_end": sc.t_end, "samples": int(math.floor(sc.t_end / m.dt + 1e-9)) + 1,
            "scenario_description": sc.description, "scenario_source": sc.source,
            "design": Path(os.path.relpath(Path(design_path).resolve(), Path(m.gendir).resolve())).as_posix()}


def verify_document(header: dict, found: Findings) -> VerifyDocument:
    """``verify.json`` of a finished run: ``pass`` when no check failed.

    Parameters
    ----------
    header : dict
        :func:`report_header`.
    found : Findings

    Returns
    -------
    VerifyDocument

    Raises
    ------
    SpecError
        A value the schema does not allow (a bug of the run, not bad input).
    """
    doc = {**header, **found.values, "timings_s": dict(found.timings), "failed": list(found.failed),
           "pass": not found.failed}
    return VerifyDocument.parse(doc, VerifyDocument.FILE)


def build_failure_document(header: dict, error: Exception) -> VerifyDocument:
    """``verify.json`` of a run whose C did not build: failed, with the compiler's message."""
    doc = {**header, "pass": False, "failed": [f"build: {str(error).splitlines()[0]}"], "build_error": str(error)}
    return VerifyDocument.parse(doc, VerifyDocument.FILE)


#: The status bits named first, most severe first; the others follow in the manifest's order.
STATUS_ORDER = ("FAULT", "SATURATED", "INPUT_REJECTED")


def status_bit_counts(counts: dict) -> list[tuple[str, int]]:
    """The status bits that were set, with their counts: :data:`STATUS_ORDER` first, then the others.

    Parameters
    ----------
    counts : dict
        ``verify.json`` ``status_counts`` (``nonzero_steps`` and one count per bit name).

    Returns
    -------
    list of (str, int)
        ``(bit name, steps)`` for each bit with a nonzero count.
    """
    names = [k for k in STATUS_ORDER if k in counts] + [k for k in counts
                                                         if k not in STATUS_ORDER and k != "nonzero_steps"]
    return [(k, int(counts[k])) for k in names if counts[k]]


def status_phrase(counts: dict | None) -> str:
    """The status bits of a run in a few words, :func:`status_bit_counts` order.

    ``"FAULT 14149, SATURATED 2308 (16457 nonzero-status steps)"``; ``"no bit set"`` for a
    clean run; ``"not run"`` without counts (the C did not build).

    Parameters
    ----------
    counts : dict or None
        ``verify.json`` ``status_counts``.

    Returns
    -------
    str
    """
    if not counts:
        return "not run"
    bits = status_bit_counts(counts)
    if not bits and not counts.get("nonzero_steps"):
        return "no bit set"
    return f"{', '.join(f'{k} {n}' for k, n in bits)} ({counts.get('nonzero_steps', 0)} nonzero-status steps)"

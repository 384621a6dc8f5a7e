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
import time
from contextlib import contextmanager

from cpgdesign.design.documents import VerifyDocument

from .build import Manifest
from .cosim import Scenario

__all__ = ["Findings", "report_header", "verify_document", "build_failure_document"]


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
        The design.json the run used.

    Returns
    -------
    dict
    """
    m = manifest
    return {"target": target, "scenario": sc.name, "max_rel_error": None, "discretization_error": None,
            "tracking_error": None, "effort_ratio": None, "name": m.name, "controller": m.controller, "real": m.real,
            "dt": m.dt, "t_end": sc.t_end, "samples": int(math.floor(sc.t_end / m.dt + 1e-9)) + 1,
            "scenario_description": sc.description, "scenario_source": sc.source, "design": str(design_path)}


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

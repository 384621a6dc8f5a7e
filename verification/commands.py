"""The names of the verification layer in one place (kept for existing imports).

The run is :func:`cpgdesign.verification.run.verify` with
:class:`~cpgdesign.verification.settings.VerifySettings`; the metrics are in
:mod:`cpgdesign.verification.metrics`, the scenarios in
:mod:`cpgdesign.verification.scenarios`, ``verify.json`` is made by
:mod:`cpgdesign.verification.report` and ``verify.png`` drawn by
:mod:`cpgdesign.verification.plots`.  The ``cpgdesign verify`` command (files, summary,
exit status) is :func:`cpgdesign.cli.commands.verify.run_verify`.
"""

from __future__ import annotations

from .metrics import aligned_error, one_step_error, switch_on_metrics, tracking_error, window_metrics
from .run import VerifyResult, find_design, verify
from .settings import (CONSISTENCY_MAX, DISCRETIZATION_MAX, DOUBLE_ONE_STEP_MAX, TARGETS, VerifySettings,
                       one_step_threshold)

__all__ = ["verify", "VerifySettings", "find_design", "VerifyResult", "CONSISTENCY_MAX",
           "DISCRETIZATION_MAX", "DOUBLE_ONE_STEP_MAX", "one_step_threshold", "one_step_error", "aligned_error",
           "TARGETS", "window_metrics", "tracking_error", "switch_on_metrics"]


"""Re-certification of a ``design.json`` from its own parameters: what ``codegen`` trusts.

``cpgdesign codegen`` does not believe a design's ``verified`` flag: a hand-edited file
can say ``true`` over conditions that fail, or carry a gain that no design produced.
:func:`recertify` recomputes the certificate from the inputs the document states (the
plant, the target, the human and the controller's parameters) with the design layer's
own functions, the same calls :func:`~cpgdesign.design.rio.design.design_rio`,
:func:`~cpgdesign.design.rio.modal.procedure.design_multi` and
:func:`~cpgdesign.design.aho.design.design_aho` make for the chosen parameters (no
``mu`` / ``h`` sweep, no gain sweep), and compares it with what the document records.
Each controller kind has its own re-certification, the ``certify`` of its module
(:mod:`.rio`: Theorem 2; :mod:`.rio_modal`: Theorem 3; :mod:`.aho`: Lemma 1), declared by the
kind (:attr:`cpgdesign.design.kinds.ControllerKind.certify`); this module holds what they
share and the entry :func:`recertify`.

Three kinds of :class:`Check`: a ``condition`` (the recomputed verdict against the
document's ``conditions``), the ``claim`` (``verified`` and ``failed`` against the
recomputed verdicts) and a ``value`` (a recorded number against the recomputed one,
within ``|a - b| <= VALUE_ATOL + VALUE_RTOL max(|a|, |b|)``: the recomputation is
the same arithmetic, so it agrees to rounding, measured bit for bit on the bundled
designs).  A document passes when every check does
(:attr:`Certificate.ok`); :meth:`Certificate.problem` is the one-line reason otherwise.

Measured cost (2 shared cores, after the imports, :attr:`Certificate.timings`): 1-DOF RIO
0.65 s (``physical_load``) to 0.9 s (``thesis_sec26``), mostly the 10001-point zeta scan of
(27); the Floquet bound (orbit and monodromy at 2x and 4x the steps, unexpanded CasADi
loops) 0.01 s; the 2-DOF modal RIO 1.8 s (0.9 s of it the full loop); the AHO 0.1 s
(``thesis_fig33``) to 0.25 s (``thesis_fig34``), the bound's two tighter CVODES runs included.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from cpgdesign.design.documents.precision import BOUND_RTOL
from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import KINDS

__all__ = ["Check", "Certificate", "Recorder", "recertify", "claim", "tolerance_checks", "default_steps", "ABSENT",
           "VALUE_RTOL", "VALUE_ATOL"]

#: Relative tolerance of a recorded value against its recomputation.
VALUE_RTOL = 1e-6
#: Absolute tolerance of a recorded value against its recomputation (values near 0, such as zeta).
VALUE_ATOL = 1e-12


@dataclass(frozen=True)
class Check:
    """One comparison of the re-certification.

    Attributes
    ----------
    name : str
        The condition or key, for example ``"routh"``, ``"params.g"``, ``"mode 2: floquet"``.
    kind : {"condition", "claim", "value"}
    ok : bool
        The document agrees with the recomputation.
    recorded : object
        What the document says (JSON-like).
    computed : object
        What the recomputation gives.
    message : str
        One line: what was compared and, when not ``ok``, how they disagree.
    """

    name: str
    kind: str
    ok: bool
    recorded: object
    computed: object
    message: str


@dataclass(frozen=True)
class Certificate:
    """The recomputed certificate of a design and its comparison with the document.

    Attributes
    ----------
    controller : str
        The design's kind.
    label : str
        The file name used in messages.
    conditions : dict of str to bool
        The recomputed conditions, by the document's names (per mode ``"routh (mode 2)"``).
    checks : tuple of Check
        Every comparison, in the order made.
    timings : dict of str to float
        Wall time of each part (s) and ``"total"``.
    """

    controller: str
    label: str
    conditions: dict
    checks: tuple
    timings: dict = field(default_factory=dict)

    @property
    def holds(self) -> bool:
        """Every recomputed condition holds."""
        return all(self.conditions.values())

    @property
    def failed_conditions(self) -> list[str]:
        """The recomputed conditions that do not hold."""
        return [k for k, v in self.conditions.items() if not v]

    @property
    def disagreements(self) -> list[Check]:
        """The checks where the document and the recomputation disagree."""
        return [c for c in self.checks if not c.ok]

    @property
    def ok(self) -> bool:
        """The document agrees with the recomputation everywhere."""
        return not self.disagreements

    def problem(self) -> str | None:
        """One line naming the first disagreement (and how many more), or None when :attr:`ok`."""
        bad = self.disagreements
        if not bad:
            return None
        more = "" if len(bad) == 1 else f" (and {len(bad) - 1} more: {', '.join(c.name for c in bad[1:])})"
        return f"{self.label}: certificate re-check: {bad[0].message}{more}"

    def summary(self) -> str:
        """One line: agreed or not, the recomputed verdict and the time taken."""
        verdict = "all conditions hold" if self.holds else "fails " + ", ".join(self.failed_conditions)
        state = "agrees with design.json" if self.ok else f"{len(self.disagreements)} disagreement(s)"
        return (f"{self.label}: certificate recomputed ({self.controller}: {verdict}; {state}; "
                f"{self.timings.get('total', 0.0):.2f} s)")


# ----------------------------------------------------------------------------- helpers
class Recorder:
    """Collects the checks, the recomputed conditions and the timings of one re-certification."""

    def __init__(self, prefix: str = ""):
        self.prefix = prefix
        self.checks: list[Check] = []
        self.conditions: dict[str, bool] = {}
        self.timings: dict[str, float] = {}

    def name(self, name: str) -> str:
        return f"{self.prefix}{name}"

    @contextmanager
    def timed(self, part: str):
        tic = time.perf_counter()
        try:
            yield
        finally:
            key = self.name(part)
            self.timings[key] = self.timings.get(key, 0.0) + time.perf_counter() - tic

    def condition(self, name: str, computed: bool, recorded, why: str) -> None:
        """A recomputed condition against the document's verdict ``recorded`` (None: not recorded)."""
        computed = bool(computed)
        self.conditions[name] = computed
        if recorded is None:
            ok, text = True, f"{self.name(name)} recomputed {_verdict(computed)} ({why})"
        else:
            ok = bool(recorded) == computed
            text = (f"{self.name(name)}: recomputed {_verdict(computed)} ({why}), design.json says "
                    f"{_verdict(bool(recorded))}")
        self.checks.append(Check(self.name(name), "condition", ok, recorded, computed, text))

    def value(self, name: str, recorded, computed, what: str = "recomputed", rtol: float = VALUE_RTOL) -> None:
        """A recorded number (or sequence, or None) against its recomputation, to ``rtol`` (:data:`VALUE_RTOL`;
        a key design.json states to :data:`~cpgdesign.design.documents.precision.BOUND` is compared to
        :data:`~cpgdesign.design.documents.precision.BOUND_RTOL`)."""
        ok = _close(recorded, computed, rtol)
        text = f"{self.name(name)}: design.json has {_show(recorded)}, {what} {_show(computed)}"
        if not ok:
            text = _where(self.name(name), recorded, computed, what) or text
            text += f" (rtol {rtol:g})"
        self.checks.append(Check(self.name(name), "value", ok, recorded, computed, text))

    def claim(self, name: str, ok: bool, recorded, computed, text: str) -> None:
        self.checks.append(Check(self.name(name), "claim", bool(ok), recorded, computed, text))


def _verdict(flag: bool) -> str:
    return "holds" if flag else "fails"


def _show(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, float, np.floating, np.integer)):
        return f"{float(v):.10g}"
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):  # a value that is not a number (an edited file): shown as JSON would
        text = repr(v)
        return text if len(text) <= 40 else text[:37] + "..."
    if arr.size > 6:
        return f"array{list(arr.shape)} (max |.| {np.nanmax(np.abs(arr)):.6g})"
    return "[" + ", ".join(f"{x:.8g}" for x in arr.ravel()) + "]"


def _where(name: str, recorded, computed, what: str) -> str | None:
    """For arrays of the same shape: the entry that differs most, as one line (else None)."""
    try:
        x, y = np.asarray(recorded, dtype=float), np.asarray(computed, dtype=float)
    except (TypeError, ValueError):
        return None
    if x.ndim == 0 or x.shape != y.shape or x.size <= 1:
        return None
    idx = np.unravel_index(int(np.nanargmax(np.abs(x - y))), x.shape)
    at = "[" + ", ".join(str(int(i)) for i in idx) + "]"
    return f"{name}{at}: design.json has {x[idx]:.10g}, {what} {y[idx]:.10g}"


def _finite_or_none(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def _close(a, b, rtol: float = VALUE_RTOL) -> bool:
    a, b = _finite_or_none(a), _finite_or_none(b)
    if a is None or b is None:
        return a is None and b is None
    try:
        x = np.asarray(a, dtype=float)
        y = np.asarray(b, dtype=float)
    except (TypeError, ValueError):
        return False
    if x.shape != y.shape:
        return False
    both_nan = np.isnan(x) & np.isnan(y)
    tol = VALUE_ATOL + rtol * np.maximum(np.abs(x), np.abs(y))
    # a matrix is compared on its own scale (entries near 0 next to large ones)
    if x.ndim >= 1 and x.size > 1:
        tol = VALUE_ATOL + rtol * max(float(np.nanmax(np.abs(x))), float(np.nanmax(np.abs(y))))
    return bool(np.all(both_nan | (np.abs(x - y) <= tol)))


def claim(rec: Recorder, doc, failed_names: list[str]) -> None:
    """``verified`` (and ``failed``, if recorded) against the recomputed conditions."""
    holds = not failed_names
    if bool(doc.verified) != holds:
        why = ("recomputed " + ", ".join(failed_names) + " do not hold") if failed_names else "every recomputed condition holds"
        rec.claim("verified", False, doc.verified, holds,
                  f"verified: design.json says {str(bool(doc.verified)).lower()}, but {why}"
                  + _failed_note(doc))
    else:
        rec.claim("verified", True, doc.verified, holds, f"verified: {str(holds).lower()}, as recomputed")


def _failed_note(doc) -> str:
    failed = getattr(doc, "failed", None)
    return f" (its own failed list: {', '.join(failed)})" if failed else ""


def tolerance_checks(rec: Recorder, recorded: dict, bound) -> None:
    """``floquet_tolerance`` and its ``floquet_tolerance_method`` (each when recorded) against the recomputed bound."""
    if recorded.get("floquet_tolerance", ABSENT) is not ABSENT:
        rec.value("floquet_tolerance", recorded["floquet_tolerance"], bound.bound,
                  "the recomputed error bound of floquet_max is", rtol=BOUND_RTOL)
    method = recorded.get("floquet_tolerance_method")  # a ToleranceMethod record (schema-checked) or None
    if method is not None:
        rec.value("floquet_tolerance_method.values", method.values,
                  [v if math.isfinite(v) else None for v in bound.values])
        ok = method.regime == bound.regime
        rec.claim("floquet_tolerance_method.regime", ok, method.regime, bound.regime,
                  f"floquet_tolerance_method.regime: design.json says {method.regime!r}, recomputed {bound.regime!r}")


#: Marks a key the document does not have (an old file), unlike a recorded null.
ABSENT = object()


def default_steps() -> int:
    """The orbit's RK4 steps per period where a document records none (the design's default)."""
    from cpgdesign.design.analysis.orbit import DEFAULT_STEPS

    return DEFAULT_STEPS


# ----------------------------------------------------------------------------- entry
def recertify(doc, label: str | None = None) -> Certificate:
    """Recompute a design's certificate from its parameters and compare it with the document.

    Parameters
    ----------
    doc : DesignDocument
        A ``design.json`` document (:func:`cpgdesign.design.documents.load_design`).
    label : str, optional
        File name for messages (default: the document's path, else ``"design.json"``).

    Returns
    -------
    Certificate
        :attr:`Certificate.ok` when the document agrees with the recomputation;
        :meth:`Certificate.problem` says where it does not.  A parameter for which the
        design layer finds no orbit gives a failing condition, not an exception.

    Raises
    ------
    SpecError
        An unknown controller kind.
    """
    if label is None:
        label = str(doc.source_path) if getattr(doc, "source_path", None) is not None else "design.json"
    kind = KINDS.get(doc.controller)
    if kind is None:
        raise SpecError(f"{label}: controller: cannot re-check the certificate of {doc.controller!r}")
    tic = time.perf_counter()
    cert = kind.certify(doc, label)
    cert.timings["total"] = time.perf_counter() - tic
    return cert

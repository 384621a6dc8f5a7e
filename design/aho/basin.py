"""Entrainment away from the natural oscillation: the run from the default initial state, and a basin estimate.

Lemma 1 and the Floquet multipliers of :mod:`cpgdesign.design.aho.lemma` are *local*: they
certify the natural oscillation (3.22)/(3.31) against small perturbations.  Whether the loop
gets there from where it starts is a separate, measured question:

* :func:`entrainment_check` simulates the loop from one initial state (``aho design``: the
  default initial state of :func:`cpgdesign.design.aho.choose.default_initial_state`, the
  generated C's ``<name>_init`` with the plant at rest) and applies :data:`CRITERION`;
* :func:`basin_estimate` does the same on a grid of initial estimates, ``y1(0)`` from 0.3 to
  3 times ``omega`` and ``y2(0)`` from 0 to 2 times ``d`` (:data:`Y1_FACTORS`,
  :data:`Y2_FACTORS`), the rest of the state as the default, and reports the fraction that
  entrains.  All grid points are integrated together in one CVODES run (tolerance
  ``1e-8``).

**Criterion** (1 %): at the end of the run ``| |y1| - omega | <= 0.01 omega``, every
damping estimate within 1 % of its scale (``|d|``, or for ``y3`` the largest of ``|d|,
|delta|``), the first modal coordinate's amplitude ``sqrt(z1^2 + (z1'/omega)^2)`` within 1 %
of ``alpha`` and no estimate moving by more than 1 % of its scale over the last tenth of the
run.  ``|y1|`` admits the mirror orbit ``y1 = -omega`` (the same plant motion, see
:func:`cpgdesign.design.aho.simulate.summarize`).
"""

from __future__ import annotations

import copy
import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cpgdesign.design.aho.simulate import ENTRAINED, MIRROR, simulate_entrainment, summarize
from cpgdesign.design.errors import NumericalError
from cpgdesign.design.models.aho import ControllerModel, entrainment_loop, entrainment_target

__all__ = ["CRITERION", "Y1_FACTORS", "Y2_FACTORS", "CRITERION_TEXT", "EntrainmentCheck", "BasinEstimate",
           "entrainment_errors", "entrainment_check", "basin_estimate"]

#: Relative band of "entrained" (issue 19: "within 1 %").
CRITERION = 0.01
#: Basin grid: initial frequency estimates ``y1(0) / omega``.
Y1_FACTORS = (0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0)
#: Basin grid: initial damping estimates ``y2(0) / d``.
Y2_FACTORS = (0.0, 0.5, 1.0, 2.0)
#: The criterion in one line (``summary.json`` and ``design.json`` carry it).
CRITERION_TEXT = ("at t_end: | |y1| - omega | <= 1 % of omega; y2 (and y3) within 1 % of |d| (of max(|d|, |delta|)); "
                  "the modal amplitude sqrt(z1^2 + (z1'/omega)^2) within 1 % of alpha; no estimate moving by more than "
                  "1 % of its scale over the last tenth of the run")


def _scale_vector(truth: np.ndarray) -> np.ndarray:
    """Scale of each estimate's error: ``omega`` for ``y1``, ``|d|`` for ``y2``, ``max(|d|, |delta|)`` for ``y3``."""
    group = float(np.max(np.abs(truth[1:]))) if truth.size > 1 else 1.0
    out = np.empty_like(truth, dtype=float)
    out[0] = abs(truth[0])
    out[1] = abs(truth[1]) or group
    out[2:] = group
    return np.where(out > 0, out, 1.0)


def entrainment_errors(estimates, truth, amplitude_ratio=None) -> dict:
    """Relative errors of the final estimates (``y1`` by its magnitude) and of the amplitude.

    Parameters
    ----------
    estimates, truth : array_like
        ``(y1, y2, y3...)`` at the end and their true values.
    amplitude_ratio : float, optional
        The oscillation's amplitude over ``alpha``.

    Returns
    -------
    dict
        ``{"y1": .., "y2": .., "y3_i": .., "amplitude": ..}`` (relative errors) and ``"max"``.
    """
    est, tru = np.asarray(estimates, dtype=float), np.asarray(truth, dtype=float)
    sc = _scale_vector(tru)
    err = np.abs(est - tru) / sc
    err[0] = abs(abs(est[0]) - abs(tru[0])) / sc[0]
    names = ["y1", "y2"] + [f"y3_{i + 1}" for i in range(tru.size - 2)]
    out = {k: float(v) for k, v in zip(names, err)}
    if amplitude_ratio is not None:
        out["amplitude"] = float(abs(amplitude_ratio - 1.0)) if np.isfinite(amplitude_ratio) else float("inf")
    out["max"] = float(max(out.values()))
    return out


@dataclass
class EntrainmentCheck:
    """A run from one initial state, judged by :data:`CRITERION`.

    Attributes
    ----------
    initial_state : ndarray
    t_end : float
    outcome : str
        :func:`~cpgdesign.design.aho.simulate.summarize`'s outcome, or ``"integration failed"``.
    entrained : bool
        Outcome entrained (or mirror) and every error within :data:`CRITERION`.
    errors : dict or None
        :func:`entrainment_errors` of the final estimates (None when the run failed).
    final_estimates, true_values : dict or None
    reason : str
    """

    initial_state: np.ndarray
    t_end: float
    outcome: str
    entrained: bool
    errors: dict | None
    final_estimates: dict | None
    true_values: dict | None
    reason: str

    def to_dict(self) -> dict:
        """JSON-ready record (``design.json`` ``entrainment``)."""
        return {"initial_state": [float(v) for v in self.initial_state], "t_end": float(self.t_end),
                "outcome": self.outcome, "entrained": self.entrained, "criterion": CRITERION_TEXT,
                "errors": self.errors, "final_estimates": self.final_estimates, "true_values": self.true_values,
                "reason": self.reason}


#: The last checks by their exact inputs (:func:`entrainment_check`), at most :data:`_CHECKS_KEPT`.
_CHECKS: OrderedDict = OrderedDict()
_CHECKS_KEPT = 8


def _check_key(controller: ControllerModel, M, D, K, X0: np.ndarray, t_end: float) -> str:
    """The exact inputs of one check, hashed: the loop's serialized Function (every constant of the controller to
    the bit), the controller's gains, state names and modal maps, the plant, the initial state and the horizon."""
    h = hashlib.sha256(entrainment_loop(controller).f.serialize().encode())
    h.update(repr(sorted((k, None if v is None else float(v).hex()) for k, v in controller.gains.items())).encode())
    h.update(repr(tuple(controller.state_names)).encode())
    for a in (controller.t_in, controller.t_out, M, D, K, X0, t_end):
        arr = np.ascontiguousarray(a, dtype=float)
        h.update(repr(arr.shape).encode() + arr.tobytes())
    return h.hexdigest()


def entrainment_check(controller: ControllerModel, M, D, K, X0, t_end: float) -> EntrainmentCheck:
    """Simulate the loop from ``X0`` for ``t_end`` and judge it by :data:`CRITERION`.

    A failed integration (CVODES error, non-finite state) is a run that did not entrain,
    never an exception.  The run is deterministic, so a check asked again with the same inputs
    (bit for bit: codegen's recertification of a design in the process that designed it, or of
    the same design.json again) is a copy of the one computed before (the last
    :data:`_CHECKS_KEPT` are kept), not a second 300 000-step CVODES run.
    """
    X0 = np.asarray(X0, dtype=float)
    key = _check_key(controller, M, D, K, X0, t_end)
    if key not in _CHECKS:
        _CHECKS[key] = _run_check(controller, M, D, K, X0, t_end)
        while len(_CHECKS) > _CHECKS_KEPT:
            _CHECKS.popitem(last=False)
    _CHECKS.move_to_end(key)
    return copy.deepcopy(_CHECKS[key])


def _run_check(controller: ControllerModel, M, D, K, X0: np.ndarray, t_end: float) -> EntrainmentCheck:
    """:func:`entrainment_check` computed."""
    try:
        res = simulate_entrainment(controller, [(0.0, M, D, K)], X0, t_end)
    except NumericalError as exc:
        return EntrainmentCheck(X0, t_end, "integration failed", False, None, None, None, str(exc))
    summ = summarize(res)
    truth = res.segments[-1].truth
    if truth is None:
        return EntrainmentCheck(X0, t_end, summ.outcome, False, None, summ.final_estimates, None,
                                summ.diagnosis.get("reason", ""))
    final = np.array([summ.final_estimates[k] for k in res.estimate_names])
    amp = summ.amplitude.get("z_modal")
    errors = entrainment_errors(final, truth, None if amp is None else amp / res.amplitude)
    ok = summ.outcome in (ENTRAINED, MIRROR) and errors["max"] <= CRITERION
    reason = summ.diagnosis.get("reason", "")
    if summ.outcome in (ENTRAINED, MIRROR) and not ok:
        worst = max((k for k in errors if k != "max"), key=lambda k: errors[k])
        reason = f"within 5 % but not 1 %: {worst} error {errors[worst]:.3g}"
    return EntrainmentCheck(X0, t_end, summ.outcome, bool(ok), errors, summ.final_estimates, summ.true_values,
                            reason)


@dataclass
class BasinEstimate:
    """The fraction of a grid of initial estimates from which the loop entrains.

    Attributes
    ----------
    y1_factors, y2_factors : tuple of float
        The grid, as multiples of ``omega`` and of ``d``.
    omega, d : float
    entrained : ndarray of bool, shape (len(y1_factors), len(y2_factors))
    t_end : float
    """

    y1_factors: tuple
    y2_factors: tuple
    omega: float
    d: float
    entrained: np.ndarray
    t_end: float

    @property
    def fraction(self) -> float:
        """Entrained points over all points."""
        return float(np.mean(self.entrained))

    def to_dict(self) -> dict:
        """JSON-ready ``basin`` record (``summary.json``): grid, fraction, criterion."""
        return {
            "grid": {"y1_0": [f * self.omega for f in self.y1_factors], "y2_0": [f * self.d for f in self.y2_factors],
                     "y1_0_over_omega": list(self.y1_factors), "y2_0_over_d": list(self.y2_factors),
                     "rest": "z = z' = 0, x = (0, alpha), y3 = 0 (the default initial state)"},
            "entrained": self.entrained.tolist(),
            "fraction": self.fraction,
            "points": int(self.entrained.size),
            "t_end": self.t_end,
            "criterion": CRITERION_TEXT,
        }

    def line(self) -> str:
        """One line for the command's output and the report."""
        return (f"basin: {self.fraction:.0%} of {self.entrained.size} initial estimates entrain within 1 % "
                f"(y1(0) = {min(self.y1_factors):g} .. {max(self.y1_factors):g} x omega, y2(0) = "
                f"{min(self.y2_factors):g} .. {max(self.y2_factors):g} x d, t_end = {self.t_end:.4g} s)")


def basin_estimate(controller: ControllerModel, M, D, K, t_end: float, y1_factors=Y1_FACTORS,
                   y2_factors=Y2_FACTORS, tol: float = 1e-8) -> BasinEstimate:
    """Integrate the loop from every grid point at once and judge each by :data:`CRITERION`.

    Parameters
    ----------
    controller : ControllerModel
    M, D, K : array_like
        The plant (no schedule).
    t_end : float
        Horizon of every run (s).
    y1_factors, y2_factors : sequence of float
        The grid of ``y1(0) / omega`` and ``y2(0) / d``.
    tol : float
        CVODES tolerance.

    Returns
    -------
    BasinEstimate
    """
    M, D, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, D, K))
    tgt = entrainment_target(controller, M, D, K)
    if tgt is None:
        raise NumericalError("basin: the plant has no natural oscillation for this controller")
    loop = entrainment_loop(controller)
    n, nX = controller.n, loop.nX
    alpha = controller.gains["amplitude"]
    pts = [(a, b) for a in y1_factors for b in y2_factors]
    X0 = np.zeros((nX, len(pts)))
    for j, (a, b) in enumerate(pts):
        X0[2 * n + 1, j] = alpha
        X0[2 * n + 2, j] = a * tgt.omega
        X0[2 * n + 3, j] = b * tgt.d
    late, end = _integrate_columns(loop.f, X0, (M, D, K), t_end, tol)
    truth = tgt.estimates
    sc = _scale_vector(truth)
    t_in0 = controller.t_in[0]
    ok = np.zeros(len(pts), dtype=bool)
    for j in range(len(pts)):
        if not (np.all(np.isfinite(end[:, j])) and np.all(np.isfinite(late[:, j]))):
            continue  # this run failed: not entrained
        y_end, y_late = end[2 * n + 2:, j], late[2 * n + 2:, j]
        z1, z1d = t_in0 @ end[:n, j], t_in0 @ end[n:2 * n, j]
        ratio = np.hypot(z1, z1d / tgt.omega) / alpha
        err = entrainment_errors(y_end, truth, ratio)
        moving = np.max(np.abs(y_end - y_late) / sc)
        ok[j] = err["max"] <= CRITERION and moving <= CRITERION
    return BasinEstimate(tuple(float(v) for v in y1_factors), tuple(float(v) for v in y2_factors), tgt.omega, tgt.d,
                         ok.reshape(len(y1_factors), len(y2_factors)), float(t_end))


def _integrate_columns(f: ca.Function, X0: np.ndarray, params, t_end: float, tol: float):
    """States at ``0.9 t_end`` and ``t_end`` of ``X' = f(X, *params)`` from each column of ``X0``.

    All columns in one CVODES run; if that run fails (one column diverging stops it), each
    column alone, a failed one giving NaN.
    """
    nX, N = X0.shape

    def run(cols: np.ndarray):
        X = ca.SX.sym("X", nX, cols.shape[1])
        rhs = f.map(cols.shape[1])(X, *params)
        integ = ca.integrator("aho_basin", "cvodes", {"x": ca.vec(X), "ode": ca.vec(rhs)}, 0.0,
                              [0.9 * t_end, t_end], {"abstol": tol, "reltol": tol, "max_num_steps": 10**7})
        try:
            out = integ(x0=ca.DM(cols.reshape(-1, order="F")))["xf"].full()
        except RuntimeError:
            return None
        return out if np.all(np.isfinite(out)) else None

    out = run(X0)
    if out is not None:
        return tuple(out[:, i].reshape(nX, N, order="F") for i in range(2))
    late, end = np.full((nX, N), np.nan), np.full((nX, N), np.nan)
    for j in range(N):
        o = run(X0[:, j:j + 1])
        if o is not None:
            late[:, j], end[:, j] = o[:, 0], o[:, 1]
    return late, end

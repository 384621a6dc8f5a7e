"""ARX models of sampled plant data (thesis App. A): least squares, instrumental variables (IV4) with AIC order selection, decimation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cpgdesign.design.errors import SpecError

__all__ = ["ARXModel", "decimation_factor", "decimate", "fit_arx", "fit_arx_iv4", "IVOrderSelection", "select_iv4_order"]


@dataclass(frozen=True)
class ARXModel:
    """ARX model (A.1): ``y_k + sum a_i y_{k-i} = sum b_i u_{k-i}``.

    Attributes
    ----------
    a : ndarray, shape (N,)
    b : ndarray, shape (N + 1,)
    tau : float
    r2 : float
        One-step-ahead R^2 of the equation error.
    rms : float
        RMS of the equation error.
    condition : float
        Condition number of the (column-scaled) regressor matrix; for IV4, of the
        regressors projected on the instruments.
    estimator : str
        ``"arx"`` (least squares) or ``"iv4"`` (:func:`fit_arx_iv4`).
    """

    a: np.ndarray
    b: np.ndarray
    tau: float
    r2: float
    rms: float
    condition: float
    estimator: str = "arx"

    @property
    def order(self) -> int:
        """N."""
        return self.a.size

    def ss(self):
        """Discrete state space of thesis Appendix A: ``A = [-a  Sigma]``, ``B = b_{1..N} - a b_0``, ``C = [1 0..0]``, ``D = b_0``."""
        import control

        N = self.order
        A = np.zeros((N, N))
        A[:, 0] = -self.a
        A[: N - 1, 1:] = np.eye(N - 1)
        B = (self.b[1:] - self.a * self.b[0]).reshape(N, 1)
        C = np.zeros((1, N))
        C[0, 0] = 1.0
        return control.ss(A, B, C, [[self.b[0]]], self.tau)

    def tf(self):
        """Discrete transfer function ``(b_0 z^N + ... + b_N) / (z^N + a_1 z^{N-1} + ... + a_N)``."""
        import control

        return control.tf(self.b, np.r_[1.0, self.a], self.tau)


def decimation_factor(tau: float, w_hi: float, oversampling: float, n: int, order: int) -> int:
    """Decimation factor ``q`` putting the Nyquist frequency ``pi / (q tau)`` near ``oversampling`` times ``w_hi``.

    At most such that ``10 (2 order + 1)`` samples remain.
    """
    q = int(math.floor(math.pi / (tau * oversampling * w_hi)))
    return max(1, min(q, n // (10 * (2 * order + 1))))


def decimate(x: np.ndarray, q: int) -> np.ndarray:
    """Means of consecutive blocks of ``q`` samples (a boxcar prefilter, then every q-th sample).

    The same filter is applied to input and output, so the plant's transfer
    function is unchanged while the equation-error noise of the ARX fit is
    averaged down and the sampling no longer far exceeds the plant's band
    (hand-written with numpy).
    """
    if q == 1:
        return x
    n = (x.size // q) * q
    return x[:n].reshape(-1, q).mean(axis=1)


def _regressors(u: np.ndarray, y: np.ndarray, order: int, start: int) -> tuple[np.ndarray, np.ndarray]:
    """ARX regressor rows ``[-y_{k-1..k-N}, u_{k..k-N}]`` and targets ``y_k`` for ``k = start..n-1``."""
    rows = np.arange(start, y.size)
    Y = np.column_stack([y[rows - i] for i in range(1, order + 1)])
    U = np.column_stack([u[rows - i] for i in range(0, order + 1)])
    return np.hstack([-Y, U]), y[rows]


def _arx_model(theta: np.ndarray, u: np.ndarray, y: np.ndarray, order: int, tau: float, condition: float,
               estimator: str) -> ARXModel:
    """ARXModel with the one-step (equation-error) R^2 and RMS of ``theta`` on the unfiltered data."""
    Phi, target = _regressors(u, y, order, order)
    r = target - Phi @ theta
    tss = float(np.sum((target - target.mean()) ** 2))
    return ARXModel(a=theta[:order], b=theta[order:], tau=tau, r2=1 - float(r @ r) / tss if tss > 0 else math.nan,
                    rms=math.sqrt(float(r @ r) / r.size), condition=condition, estimator=estimator)


def fit_arx(u: np.ndarray, y: np.ndarray, order: int, tau: float) -> ARXModel:
    """Least-squares ARX fit of order N (thesis Appendix A) with numpy ``lstsq`` (see the module notes)."""
    if order < 1:
        raise SpecError(f"--order: must be >= 1 (got {order})")
    Phi, target = _regressors(u, y, order, order)
    scale = np.linalg.norm(Phi, axis=0)
    if np.any(scale == 0):
        raise SpecError("plant CSV: the input or the output is identically zero")
    theta, _, _, sv = np.linalg.lstsq(Phi / scale, target, rcond=None)
    return _arx_model(theta / scale, u, y, order, tau, float(sv[0] / sv[-1]), "arx")


def _iv_solve(Phi: np.ndarray, Z: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
    """IV estimate ``Z^T Phi theta = Z^T target`` as ``(Q^T Phi) theta = Q^T target``, ``Z = Q R`` (numpy QR, lstsq).

    Multiplying by ``R^-T`` leaves the solution unchanged and avoids forming the
    product of two ill-conditioned matrices; columns are scaled first.
    """
    scale = np.linalg.norm(Phi, axis=0)
    Q, _ = np.linalg.qr(Z / np.linalg.norm(Z, axis=0))
    theta, _, _, sv = np.linalg.lstsq(Q.T @ (Phi / scale), Q.T @ target, rcond=None)
    return theta / scale, float(sv[0] / sv[-1])


def _simulate_arx(theta: np.ndarray, u: np.ndarray, order: int) -> np.ndarray | None:
    """Noise-free output ``B(q) / A(q) u`` of an ARX model from rest (scipy ``lfilter``); None if it diverges."""
    from scipy.signal import lfilter

    with np.errstate(over="ignore", invalid="ignore"):
        x = lfilter(theta[order:], np.r_[1.0, theta[:order]], u)
    return x if np.all(np.isfinite(x)) and np.max(np.abs(x)) < 1e150 else None


def fit_arx_iv4(u: np.ndarray, y: np.ndarray, order: int, tau: float,
                arx: ARXModel | None = None) -> tuple[ARXModel, str]:
    """Four-step instrumental-variable refinement (IV4) of the ARX model (A.1).

    Ljung, *System Identification* (2nd ed., 1999), sec. 7.6 (instrumental
    variables) and sec. 15.3 (the IV4 algorithm), with the regressor
    ``phi_k = [-y_{k-1..k-N}, u_{k..k-N}]``:

    1. least-squares ARX ``theta_1`` (:func:`fit_arx`, or ``arx`` when given);
    2. instruments ``zeta_k = [-x_{k-1..k-N}, u_{k..k-N}]`` with ``x = B_1/A_1 u``,
       the noise-free simulated output, and the IV estimate ``theta_2`` of
       ``sum zeta_k (y_k - phi_k^T theta) = 0``;
    3. an AR model ``L(q) w = e`` of order ``2N + 1`` of the residual
       ``w = A_2(q) y - B_2(q) u`` (least squares);
    4. instruments from ``x = B_2/A_2 u``; ``y``, ``u`` and ``x`` prefiltered by
       ``L(q)``; the IV estimate of step 2 again.

    The instruments depend on ``u`` only, so output noise uncorrelated with the
    input does not bias the estimate (step 4's prefilter lowers its variance).
    Hand-written with numpy (``qr``, ``lstsq``) and scipy (``lfilter``) because
    neither python-control nor scipy has an IV estimator.

    Returns
    -------
    (ARXModel, str)
        The refined model (``estimator = "iv4"``) and ``"iv4"``; or the
        least-squares model and ``"arx: <why IV4 was not used>"`` when a
        simulated output diverges or an IV system is singular.
    """
    from scipy.signal import lfilter

    arx = arx or fit_arx(u, y, order, tau)
    theta = np.r_[arx.a, arx.b]
    N, nl = order, 2 * order + 1
    Phi, target = _regressors(u, y, N, N)
    for step in (2, 4):
        x = _simulate_arx(theta, u, N)
        if x is None:
            return arx, f"arx: IV4 step {step}: the simulated ARX model diverges (unstable poles)"
        if step == 2:
            Phi_f, Z, target_f = Phi, _regressors(u, x, N, N)[0], target
        else:
            w = lfilter(np.r_[1.0, theta[:N]], [1.0], y) - lfilter(theta[N:], [1.0], u)
            W, wt = _regressors(np.zeros_like(w), w, nl, N + nl)
            ell, *_ = np.linalg.lstsq(W[:, :nl], wt, rcond=None)
            L = np.r_[1.0, ell]                   # W holds -w_{k-i}: w_k + sum l_i w_{k-i} = e_k
            yf, uf, xf = (lfilter(L, [1.0], s) for s in (y, u, x))
            Phi_f, target_f = _regressors(uf, yf, N, N + nl)
            Z = _regressors(uf, xf, N, N + nl)[0]
        if not np.all(np.linalg.norm(Z, axis=0) > 0):
            return arx, f"arx: IV4 step {step}: an instrument is identically zero"
        theta, cond = _iv_solve(Phi_f, Z, target_f)
        if not (np.all(np.isfinite(theta)) and cond < 1e12):
            return arx, f"arx: IV4 step {step}: the instrument equations are singular (condition {cond:.3g})"
    return _arx_model(theta, u, y, N, tau, cond, "iv4"), "iv4"


@dataclass(frozen=True)
class IVOrderSelection:
    """Result of :func:`select_iv4_order`.

    Attributes
    ----------
    model : ARXModel
        The IV4 model of the selected order, or the least-squares ARX model of
        the requested order when no IV4 model could be computed.
    estimator : str
        ``"iv4"`` or ``"arx: <why>"``.
    candidates : dict
        Order -> ``{"sim_rms", "aic"}`` of each IV4 model, or ``{"skipped": why}``.
    """

    model: ARXModel
    estimator: str
    candidates: dict


def select_iv4_order(u: np.ndarray, y: np.ndarray, max_order: int, tau: float,
                     arx: ARXModel | None = None) -> IVOrderSelection:
    """IV4 models of orders ``1..max_order``; the one with the smallest AIC of its simulation error.

    IV needs the model order of the data: when it exceeds the order of the
    system (an order-4 ARX of the second-order plant (1)), the instrument matrix
    ``E zeta phi^T`` is singular (Ljung, sec. 7.6: no common factors of ``A``
    and ``B``) and the estimate is noise (measured: unstable models).  So every
    order up to the requested one is estimated and the order is chosen by
    Akaike's criterion ``M log V_n + 2 (2 n + 1)`` on the simulated-output
    error ``V_n = mean (y - B_n/A_n u)^2`` (Ljung, sec. 16.4), the criterion
    output noise does not bias.  Least-squares ARX of ``max_order`` (``arx``)
    when no order gives a usable IV4 model.
    """
    candidates, best = {}, None
    for n in range(1, max_order + 1):
        model, how = fit_arx_iv4(u, y, n, tau)
        if how != "iv4":
            candidates[n] = {"skipped": how.removeprefix("arx: ")}
            continue
        x = _simulate_arx(np.r_[model.a, model.b], u, n)
        v = float(np.mean((y - x) ** 2)) if x is not None else math.inf
        if not (math.isfinite(v) and v > 0):
            candidates[n] = {"skipped": "the simulated output diverges"}
            continue
        aic = y.size * math.log(v) + 2 * (2 * n + 1)
        candidates[n] = {"sim_rms": math.sqrt(v), "aic": aic}
        if best is None or aic < candidates[best[0]]["aic"]:
            best = (n, model)
    if best is None:
        return IVOrderSelection(arx or fit_arx(u, y, max_order, tau), "arx: no order gives a usable IV4 model",
                                candidates)
    return IVOrderSelection(best[1], "iv4", candidates)

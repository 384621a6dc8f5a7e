"""The statistics of an output-error fit: the Gauss-Newton covariance with its autocorrelation inflation,
the Fisher-information identifiability check, residual whiteness (Ljung-Box), held-out blocks, the noise
level of a smooth signal and ``R^2``.

Hand-written with numpy (the chi^2 tail of scipy.stats); the fits of
:mod:`cpgdesign.design.identify.output_error` use them, and every public name here is importable from
there as well.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["autocorrelation", "ljung_box", "profile_jacobian", "gauss_newton_covariance", "fisher_check",
           "holdout_mask", "r2", "neighbour_noise"]



def autocorrelation(r: np.ndarray, lags: int) -> np.ndarray:
    """Sample autocorrelations of ``r`` at lags 1..``lags`` (numpy)."""
    r = np.asarray(r, float) - np.mean(r)
    d = float(r @ r)
    if d <= 0:
        return np.zeros(lags)
    return np.array([float(r[:-j] @ r[j:]) / d for j in range(1, lags + 1)])


def ljung_box(r: np.ndarray, lags: int = 20) -> tuple[float, float]:
    """Ljung-Box statistic ``Q = n (n + 2) sum rho_j^2 / (n - j)`` and its chi^2(lags) p-value (scipy.stats)."""
    from scipy.stats import chi2

    n = r.size
    rho = autocorrelation(r, lags)
    Q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    return Q, float(chi2.sf(Q, lags))


def profile_jacobian(J: np.ndarray, cols: list[int], nuisance: list[int]) -> np.ndarray:
    """The columns ``cols`` of ``J`` with the nuisance columns (the initial state) projected out.

    ``P J_c`` with ``P = I - J_n J_n^+`` (numpy pseudo-inverse, relative cut 1e-10): the
    Fisher information of the parameters with the initial state estimated too, whose
    inverse is the parameters' block of the full inverse; a nuisance column that the
    record does not determine (the position offset of a spring-less plant seen in
    velocity) drops out instead of making the information singular.
    """
    Jc = J[:, cols]
    if not nuisance:
        return Jc
    Jn = J[:, nuisance]
    return Jc - Jn @ (np.linalg.pinv(Jn, rcond=1e-10) @ Jc)


def gauss_newton_covariance(J: np.ndarray, r: np.ndarray, cols: list[int], nuisance: list[int],
                            channels: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
    """Gauss-Newton covariance ``s^2 (J_p' J_p)^-1`` of the columns ``cols``, inflated for autocorrelation.

    Parameters
    ----------
    J : ndarray (N, p)
        Residual Jacobian (rows of zero weight are zero and do not count).
    r : ndarray (N,)
        Residuals at the estimate.
    cols : list of int
        Columns of the estimated parameters.
    nuisance : list of int
        Columns also estimated but not reported (the initial state), profiled out (:func:`profile_jacobian`).
    channels : ndarray of int (N,), optional
        Output channel of each row; the autocorrelation is taken per channel in
        time order and the largest AR(1) factor ``(1 + rho) / (1 - rho)`` is used.

    Returns
    -------
    (ndarray, float, float)
        Covariance (len(cols) square), the inflation factor (>= 1) and ``s^2``.
    """
    used = np.any(J != 0, axis=1) | (r != 0)
    N = int(np.count_nonzero(used))
    Jp = profile_jacobian(J, cols, nuisance)
    s2 = float(r @ r) / max(N - len(cols) - len(nuisance), 1)
    infl = 1.0
    chans = np.zeros(r.size, int) if channels is None else channels
    for ch in np.unique(chans[used]):
        rc = r[used & (chans == ch)]
        if rc.size > 10:
            rho = float(autocorrelation(rc, 1)[0])
            if rho > 0:
                infl = max(infl, (1 + rho) / (1 - rho))
    cov = s2 * infl * np.linalg.pinv(Jp.T @ Jp, rcond=1e-14)
    return cov, infl, s2


def fisher_check(J: np.ndarray, cols: list[int], nuisance: list[int], names: list[str], cond_max: float
                 ) -> tuple[float, list]:
    """Condition number of the column-scaled profiled Jacobian and, when ``>= cond_max``, the combinations
    of parameters it cannot separate (:func:`~cpgdesign.design.identify.lsq._collinearity`)."""
    from cpgdesign.design.identify.lsq import _collinearity

    Jp = profile_jacobian(J, cols, nuisance)
    norms = np.linalg.norm(Jp, axis=0)
    S = np.where(norms > 0, 1 / np.where(norms > 0, norms, 1), 1.0)
    return _collinearity(Jp * S, norms, list(range(len(cols))), list(names), S, cond_max)


def holdout_mask(n: int, blocks: int = 8, every: int = 4, offset: int = 2) -> np.ndarray:
    """True on the held-out samples: block ``offset``, ``offset + every``, ... of ``blocks`` equal blocks."""
    edges = np.linspace(0, n, blocks + 1).astype(int)
    mask = np.zeros(n, bool)
    for b in range(offset, blocks, every):
        mask[edges[b]:edges[b + 1]] = True
    return mask


def r2(y: np.ndarray, yhat: np.ndarray) -> float:
    """``1 - sum (y - yhat)^2 / sum (y - mean y)^2`` (nan for a constant ``y``)."""
    tss = float(np.sum((y - np.mean(y)) ** 2))
    return 1 - float(np.sum((y - yhat) ** 2)) / tss if tss > 0 else math.nan



def neighbour_noise(t: np.ndarray, y: np.ndarray) -> float:
    """Noise level of a smooth signal from its deviation from the linear interpolation of its two neighbours.

    ``e_i = y_i - (a y_{i-1} + (1 - a) y_{i+1})`` with ``a`` the interpolation
    weight has variance ``sigma^2 (1 + a^2 + (1 - a)^2)`` for white noise; the
    signal's own curvature adds ``~h^2 y'' / 8``, negligible at the sampling
    steps of a record.  Hand-written (numpy).
    """
    if y.size < 3:
        return 0.0
    a = (t[2:] - t[1:-1]) / (t[2:] - t[:-2])
    e = y[1:-1] - (a * y[:-2] + (1 - a) * y[2:])
    return math.sqrt(float(np.mean(e**2 / (1 + a**2 + (1 - a) ** 2))))


def _whiteness(r: np.ndarray, rms: float, floor: float) -> dict:
    """A residual channel's RMS, lag-1 autocorrelation and Ljung-Box p-value (20 lags), and whether its RMS is at
    the noise ``floor``."""
    _, pval = ljung_box(r, 20)
    return {"rms": float(rms), "lag1_autocorrelation": float(autocorrelation(r, 1)[0]), "ljung_box_p": pval,
            "at_noise_floor": bool(rms <= floor)}

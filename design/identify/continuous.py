"""From a discrete-time ARX model to the continuous second-order plant: d2c (ZOH, Tustin), the excited band, the (m, d, k) fit and python-control's balanced reduction.
"""

from __future__ import annotations

import math

import numpy as np

from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.identify.lsq import constrained_lstsq

__all__ = ["d2c_zoh", "d2c_tustin", "excited_band", "fit_mdk", "SlycotMissingError", "BALRED_METHOD", "balanced_reduction"]


def d2c_zoh(sysd) -> tuple[object, str]:
    """Continuous-time state space whose zero-order-hold sampling is ``sysd``; Tustin when there is none.

    Hand-written with numpy, because no well-kept library has the inverse of ZOH
    sampling: python-control has only ``sample_system`` (continuous -> discrete,
    scipy's ``cont2discrete``), scipy has no d2c.
    ``A_d = V diag(lambda) V^-1``, ``A_c = V diag(log(lambda) / tau) V^-1``,
    ``B_c = V diag(1 / psi_i) V^-1 B_d / tau`` with ``psi_i = (lambda_i - 1) / log(lambda_i)``
    (1 when ``lambda_i = 1``), ``C_c = C_d``, ``D_c = D_d``.

    Returns
    -------
    (StateSpace, str)
        The continuous model and the method used (``"zoh"`` or ``"tustin: <why>"``).
    """
    import control

    ssd = control.ss(sysd)
    Ad, Bd, Cd, Dd, tau = ssd.A, ssd.B, ssd.C, ssd.D, ssd.dt
    lam, V = np.linalg.eig(Ad)
    why = None
    if np.any((np.abs(lam.imag) <= 1e-12 * np.maximum(np.abs(lam), 1e-300)) & (lam.real <= 0)):
        why = "A_d has an eigenvalue on the negative real axis (no real matrix logarithm)"
    elif np.linalg.cond(V) > 1e10:
        why = "A_d is not diagonalizable to working accuracy"
    if why is None:
        mu = np.log(lam.astype(complex))
        psi = np.where(np.abs(mu) < 1e-8, 1.0 + mu / 2, (lam - 1) / np.where(np.abs(mu) < 1e-8, 1.0, mu))
        Vi = np.linalg.inv(V)
        Ac = (V * (mu / tau)) @ Vi
        Bc = (V / psi) @ Vi @ Bd / tau
        if np.max(np.abs(Ac.imag)) <= 1e-8 * max(np.max(np.abs(Ac)), 1.0):
            return control.ss(Ac.real, Bc.real, Cd, Dd), "zoh"
        why = "the matrix logarithm of A_d is not real"
    return d2c_tustin(sysd), f"tustin: {why}"


def d2c_tustin(sysd):
    """Continuous-time state space by the inverse bilinear (Tustin) map ``z = (a + s) / (a - s)``, ``a = 2 / tau``.

    Hand-written with numpy, because neither python-control (``sample_system``
    is continuous -> discrete only) nor scipy (``cont2discrete``) has a d2c.
    ``A_c = a M (A_d - I)``, ``B_c = M B_d``, ``C_c = 2 a C_d M``,
    ``D_c = D_d - C_d M B_d`` with ``M = (A_d + I)^-1``.  The trapezoidal rule behind
    it treats the input as varying linearly between samples, which suits smoothly
    varying recorded inputs (and block-averaged ones, see :func:`decimate`).
    """
    import control

    ssd = control.ss(sysd)
    Ad, Bd, Cd, Dd, tau = ssd.A, ssd.B, ssd.C, ssd.D, ssd.dt
    I = np.eye(Ad.shape[0])
    if np.min(np.abs(np.linalg.eigvals(Ad) + 1)) < 1e-12:
        raise NumericalError("plant identification: the ARX model has a pole at z = -1 (no Tustin equivalent); "
                             "try a lower --order")
    M = np.linalg.inv(Ad + I)
    a = 2.0 / tau
    return control.ss(a * M @ (Ad - I), M @ Bd, 2 * a * Cd @ M, Dd - Cd @ M @ Bd)


def excited_band(u: np.ndarray, tau: float, lo_q: float = 0.01, hi_q: float = 0.99) -> tuple[float, float]:
    """Band [rad/s] holding the ``lo_q`` to ``hi_q`` quantiles of the input's periodogram energy (no DC)."""
    U = np.abs(np.fft.rfft(u - u.mean())) ** 2
    w = 2 * np.pi * np.fft.rfftfreq(u.size, tau)
    U[0] = 0.0
    c = np.cumsum(U)
    if c[-1] <= 0:
        raise SpecError("plant CSV: the input u_total is constant (nothing is excited)")
    c /= c[-1]
    lo = w[max(int(np.searchsorted(c, lo_q)), 1)]
    hi = w[min(int(np.searchsorted(c, hi_q)), w.size - 1)]
    return float(lo), float(max(hi, 2 * lo))


def _freqresp(sys, w: np.ndarray) -> np.ndarray:
    return np.asarray(sys(1j * w)).reshape(-1)


def fit_mdk(G, band: tuple[float, float], output: str, n_freq: int = 200) -> tuple[dict, float]:
    """(m, d, k) of ``(m s^2 + d s + k)^-1`` (``s`` times it for velocity) from ``G``'s frequency response.

    Linear least squares of the impedance's relative error (module notes, step 4)
    with ``m, d, k >= 0`` as bounds of the proxsuite QP.

    Returns
    -------
    (dict, float)
        ``{"m", "d", "k"}`` and the relative RMS frequency-response difference over the band.
    """
    w = np.logspace(math.log10(band[0]), math.log10(band[1]), n_freq)
    Gw = _freqresp(G, w)
    P = Gw / (1j * w) if output == "zdot" else Gw
    cols = np.column_stack([-(w**2) * P, 1j * w * P, P])       # (m, d, k)
    A = np.vstack([cols.real, cols.imag])
    b = np.r_[np.ones(w.size), np.zeros(w.size)]
    fit = constrained_lstsq(A, b, ("m", "d", "k"), lower={"m": 0.0, "d": 0.0, "k": 0.0})
    mdk = fit.values()
    if not mdk["m"] > 0:
        raise NumericalError("plant identification: the frequency-response fit gives m = 0; the band "
                             f"{band[0]:.3g}..{band[1]:.3g} rad/s may not excite the inertia (try a wider chirp)")
    G2 = 1.0 / (mdk["k"] - mdk["m"] * w**2 + 1j * mdk["d"] * w)
    if output == "zdot":
        G2 = G2 * 1j * w
    err = float(np.sqrt(np.mean(np.abs(G2 / Gw - 1) ** 2)))
    return mdk, err


class SlycotMissingError(NumericalError, ImportError):
    """slycot (SLICOT wrappers that ``control.balred`` calls) is not installed.

    A :class:`NumericalError` (the command line prints it on one line) and an
    ``ImportError`` (what python-control itself raises for a missing slycot).
    """


def _require_slycot() -> None:
    import importlib

    try:
        importlib.import_module("slycot")
    except ImportError as exc:
        raise SlycotMissingError("plant identification: the balanced reduction calls control.balred, which needs "
                                 "slycot (SLICOT); install it with: pip install 'slycot>=0.6'") from exc


#: ``method`` of :func:`control.balred` used for the reported order-2 model (see :func:`balanced_reduction`).
BALRED_METHOD = "matchdc"


def balanced_reduction(sysc, order: int = 2, method: str = BALRED_METHOD) -> tuple[object, str]:
    """Order-``order`` balanced reduction of a continuous model with :func:`control.balred` (SLICOT, via slycot).

    ``method = "matchdc"`` (default) is the balanced singular perturbation
    approximation (SLICOT AB09ND): the eliminated states are set to their steady
    state instead of to zero, so the stable part's DC gain is kept exactly.  That
    suits a mechanical plant identified for a controller working at ~1 rad/s: the
    static compliance ``1/k`` (position) or ``1/d`` (velocity, ``k = 0``) of the
    reduced model is the full model's, while ``"truncate"`` (AB09AD/AB09MD) is
    exact at infinite frequency, where the ARX/Tustin model is least reliable
    (noise bias, frequency warping near Nyquist).  Both obey the same bound
    ``sigma_{r+1} <= ||G_s - G_{s,r}||_inf <= 2 sum_{i>r} sigma_i`` on the stable part.

    Unstable and marginal poles (``Re s >= 0``, e.g. the integrator ``s = 0`` of a
    position output with ``k = 0``, paper model (23)): ``control.balred`` does the
    stable/antistable split of Hsu and Hou (real Schur form) itself, reduces the
    stable part and keeps the others exactly (SLICOT's ``alpha = 0`` boundary);
    measured on ``1/(s (1.18 s + 25.8))`` with two poles at -1000 and the integrator
    moved to ``s = +-1e-13``, ``+-1e-9``: the pole is kept and the band response is
    unchanged.  When more than ``order`` poles are unstable SLICOT returns a
    larger model (with a warning, not the ValueError python-control documents):
    that case is reported as not reducible.

    Parameters
    ----------
    sysc : StateSpace or TransferFunction
        Continuous-time model.
    order : int
    method : {"matchdc", "truncate"}

    Returns
    -------
    (StateSpace or None, str)
        The reduced model (None when there is nothing to reduce or it cannot be
        reduced to ``order``) and a note saying which.

    Raises
    ------
    SlycotMissingError
        slycot is not installed.
    """
    import warnings

    import control

    sysc = control.ss(sysc)
    n = sysc.nstates
    if n <= order:
        return None, f"the full model has {n} <= {order} states: nothing to reduce"
    n_unstable = int(np.sum(np.linalg.eigvals(sysc.A).real >= 0))
    if n_unstable > order:
        return None, f"{n_unstable} poles with Re s >= 0 (kept exactly by balred) exceed order {order}"
    _require_slycot()
    from slycot.exceptions import SlycotResultWarning

    with warnings.catch_warnings():
        # SLICOT's own count of the unstable part may differ from the one above for a pole at Re s ~ 0;
        # then it raises the order with this warning, and the result is refused below.
        warnings.simplefilter("ignore", SlycotResultWarning)
        red = control.balred(sysc, order, method=method)
    if red.nstates > order:
        return None, f"control.balred kept {red.nstates} > {order} states (unstable part larger than the order)"
    how = f"control.balred(method={method!r})"
    if n_unstable:
        how += f"; {n_unstable} pole(s) with Re s >= 0 kept exactly, the stable part reduced"
    return red, how

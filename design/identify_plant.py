"""Plant identification from recorded CSV data: ARX (thesis Appendix A), continuous model, (m, d, k) of eq. (1).

Pipeline (paper Appendix C: ARX fits of the rig, then balanced truncation and an
approximation of the frequency response down to the simple model (23)):

1. Read ``t, u_total`` and the output ``zdot`` (velocity, the paper's choice) or
   ``z`` (position); when both are present ``zdot`` is used.  Non-uniform samples
   are linearly interpolated onto a uniform grid with the median step (ARX needs
   a fixed sampling time tau).
2. ARX model (A.1) of order N, ``y_k + sum_{i=1..N} a_i y_{k-i} = sum_{i=0..N} b_i u_{k-i}``,
   by linear least squares.  numpy ``lstsq`` (LAPACK SVD on the regressor matrix)
   rather than a proxsuite QP: the problem has no constraints, and a QP works on
   the normal equations ``Phi^T Phi`` whose condition number is the square of
   ``Phi``'s (ARX regressors at fast sampling are nearly collinear).
   Before the fit both signals are block-averaged (:func:`decimate`) down to a
   Nyquist frequency of ``oversampling`` times the excited band: ARX at a sampling
   rate far above the plant's band is very sensitive to output noise.
3. Discrete -> continuous (``hold`` option): for a smoothly varying input
   (default) the inverse Tustin map (:func:`d2c_tustin`), the trapezoidal rule
   matching an input that varies between samples; for an input held by a DAC
   (``hold = "zoh"``, no decimation) the exact inverse of zero-order-hold sampling
   via the matrix logarithm (:func:`d2c_zoh`; Tustin when A_d has an eigenvalue
   on the negative real axis).  Both written by hand with numpy.  On a smooth
   chirp the ZOH inverse puts a half-sample delay into the model (measured: m
   2.6 % low at 13 ms steps, 0.1 % with Tustin).
4. Second-order mechanical model ``(m s^2 + d s + k)^-1`` (position) or
   ``s (m s^2 + d s + k)^-1`` (velocity) by a frequency-response fit of the full
   continuous model over the band the input excites (1 % to 99 % of the input's
   periodogram energy): ``min sum |G(jw) / (jw)^q (k - m w^2 + j d w) - 1|^2``, the
   relative error of the impedance, linear in (m, d, k); solved with proxsuite
   (:func:`~cpgdesign.design.identify.constrained_lstsq`) with the physical bounds
   ``m, d, k >= 0``.  The order-2 balanced truncation of the full model
   (square-root method; Gramians by ``control.lyap``; hand-written, since
   ``control.balred`` needs slycot) is reported alongside when the full model is
   stable.
5. Quality: the second-order model is simulated along the record
   (``control.forced_response``) from the recorded initial state; the fit is
   accepted (exit 0) when its simulation R^2 >= ``r2_min`` and its frequency
   response is within ``fr_max`` (relative RMS) of the full model over the band.

Examples
--------
>>> status = run_identify_plant("chirp.csv", "out", order=4)   # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from .errors import NumericalError, SpecError
from .identify import constrained_lstsq, local_poly_derivatives, read_csv

__all__ = [
    "PLANT_INPUT",
    "PLANT_OUTPUTS",
    "PlantOptions",
    "PlantRecord",
    "ARXModel",
    "PlantIdentification",
    "load_plant_data",
    "decimation_factor",
    "decimate",
    "fit_arx",
    "d2c_zoh",
    "d2c_tustin",
    "excited_band",
    "fit_mdk",
    "balanced_truncation",
    "identify_plant",
    "plant_toml",
    "run_identify_plant",
]

#: Force column of a plant CSV.
PLANT_INPUT = "u_total"
#: Output columns (velocity preferred).
PLANT_OUTPUTS = ("zdot", "z")


@dataclass(frozen=True)
class PlantOptions:
    """Settings of the plant identification.

    Attributes
    ----------
    r2_min : float
        Smallest simulation R^2 of the second-order model accepted.
    fr_max : float
        Largest relative RMS difference between the second-order and the full
        model's frequency responses over the excited band.
    n_freq : int
        Frequencies (log spaced) of the (m, d, k) fit.
    oversampling : float
        With ``hold = "smooth"`` the record is decimated (:func:`decimate`) until its
        Nyquist frequency is about this many times the top of the excited band.
    hold : str
        ``"smooth"`` (default): the input varies continuously between samples (a
        recorded force); decimation, ARX, Tustin d2c.  ``"zoh"``: the input is held
        between samples (a DAC command at the recorded rate); no decimation, ARX,
        exact ZOH inverse by the matrix logarithm (:func:`d2c_zoh`).
    """

    r2_min: float = 0.9
    fr_max: float = 0.2
    n_freq: int = 200
    oversampling: float = 10.0
    hold: str = "smooth"

    def __post_init__(self):
        if self.hold not in ("smooth", "zoh"):
            raise SpecError(f"plant options: hold must be 'smooth' or 'zoh' (got {self.hold!r})")
        if not self.oversampling > 1:
            raise SpecError(f"plant options: oversampling must be > 1 (got {self.oversampling})")


@dataclass(frozen=True)
class PlantRecord:
    """A plant record on a uniform grid.

    Attributes
    ----------
    t, u, y : ndarray
        Uniform time grid, force, output.
    tau : float
        Sampling time.
    output : str
        ``"zdot"`` or ``"z"``.
    z0, zdot0 : float
        Initial position (0 if only velocity was recorded) and velocity.
    resampled : bool
        Whether the record was interpolated onto the grid.
    source : str
    n_raw : int
        Rows of the file.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    tau: float
    output: str
    z0: float
    zdot0: float
    resampled: bool
    source: str
    n_raw: int


def load_plant_data(path: str | Path, order: int) -> PlantRecord:
    """Read ``t, u_total, zdot | z`` and put the record on a uniform grid.

    Raises
    ------
    SpecError
        Bad file (see :func:`~cpgdesign.design.identify.read_csv`) or too short for the order.
    """
    cols = read_csv(path, ("t", PLANT_INPUT), one_of=[PLANT_OUTPUTS], min_rows=max(20, 10 * (2 * order + 1)))
    t = cols["t"]
    output = "zdot" if "zdot" in cols else "z"
    dt = np.diff(t)
    tau = float(np.median(dt))
    uniform = bool(dt.max() - dt.min() <= 1e-6 * tau)
    if uniform:
        tg, u, y = t, cols[PLANT_INPUT], cols[output]
    else:
        n = int(math.floor((t[-1] - t[0]) / tau + 1e-9)) + 1
        tg = t[0] + tau * np.arange(n)
        u, y = np.interp(tg, t, cols[PLANT_INPUT]), np.interp(tg, t, cols[output])
    half = min(10, (t.size - 1) // 2)
    if output == "zdot":
        zdot0 = float(cols["zdot"][0])
        z0 = float(cols["z"][0]) if "z" in cols else 0.0
    else:
        z0 = float(cols["z"][0])
        zdot0 = float(local_poly_derivatives(t, cols["z"], half)[0][0])
    return PlantRecord(t=tg, u=u, y=y, tau=tau, output=output, z0=z0, zdot0=zdot0, resampled=not uniform,
                       source=str(path), n_raw=t.size)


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
        Condition number of the regressor matrix.
    """

    a: np.ndarray
    b: np.ndarray
    tau: float
    r2: float
    rms: float
    condition: float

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


def fit_arx(u: np.ndarray, y: np.ndarray, order: int, tau: float) -> ARXModel:
    """Least-squares ARX fit of order N (thesis Appendix A) with numpy ``lstsq`` (see the module notes)."""
    if order < 1:
        raise SpecError(f"--order: must be >= 1 (got {order})")
    n = y.size
    rows = np.arange(order, n)
    Y = np.column_stack([y[rows - i] for i in range(1, order + 1)])
    U = np.column_stack([u[rows - i] for i in range(0, order + 1)])
    Phi = np.hstack([-Y, U])
    target = y[rows]
    scale = np.linalg.norm(Phi, axis=0)
    if np.any(scale == 0):
        raise SpecError("plant CSV: the input or the output is identically zero")
    theta, *_ = np.linalg.lstsq(Phi / scale, target, rcond=None)
    sv = np.linalg.svd(Phi / scale, compute_uv=False)
    theta = theta / scale
    r = target - Phi @ theta
    tss = float(np.sum((target - target.mean()) ** 2))
    return ARXModel(a=theta[:order], b=theta[order:], tau=tau, r2=1 - float(r @ r) / tss if tss > 0 else math.nan,
                    rms=math.sqrt(float(r @ r) / r.size), condition=float(sv[0] / sv[-1]))


def d2c_zoh(sysd) -> tuple[object, str]:
    """Continuous-time state space whose zero-order-hold sampling is ``sysd``; Tustin when there is none.

    Hand-written with numpy: ``A_d = V diag(lambda) V^-1``, ``A_c = V diag(log(lambda) / tau) V^-1``,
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

    Hand-written with numpy: ``A_c = a M (A_d - I)``, ``B_c = M B_d``, ``C_c = 2 a C_d M``,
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


def balanced_truncation(sysc, order: int = 2):
    """Square-root balanced truncation of a stable continuous model (Gramians by ``control.lyap``).

    Hand-written (numpy Cholesky/SVD) because ``control.balred`` needs slycot.

    Returns
    -------
    StateSpace or None
        None when ``sysc`` is not asymptotically stable or has at most ``order`` states.
    """
    import control

    A, B, C, D = sysc.A, sysc.B, sysc.C, sysc.D
    if A.shape[0] <= order or np.any(np.linalg.eigvals(A).real >= 0):
        return None
    try:
        Wc = control.lyap(A, B @ B.T)
        Wo = control.lyap(A.T, C.T @ C)
        Lc = np.linalg.cholesky(0.5 * (Wc + Wc.T))
        Lo = np.linalg.cholesky(0.5 * (Wo + Wo.T))
    except (np.linalg.LinAlgError, ValueError):
        return None
    U, s, Vt = np.linalg.svd(Lo.T @ Lc)
    S = np.diag(s[:order] ** -0.5)
    T = Lc @ Vt[:order].T @ S            # x = T x_r
    Ti = S @ U[:, :order].T @ Lo.T       # x_r = Ti x
    return control.ss(Ti @ A @ T, Ti @ B, C @ T, D)


def _tf_dict(sys) -> dict:
    import control

    tf = control.tf(sys)
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    return {"num": num.tolist(), "den": den.tolist(), "poles": _complex_list(np.roots(den))}


def _complex_list(z) -> list:
    return [[float(v.real), float(v.imag)] for v in np.sort_complex(np.asarray(z, dtype=complex))]


@dataclass
class PlantIdentification:
    """Result of :func:`identify_plant`.

    Attributes
    ----------
    record : PlantRecord
    arx : ARXModel
    full : StateSpace
        Continuous model of order N.
    d2c : str
        Method of the discrete-to-continuous conversion.
    mdk : dict
        m, d, k of (1).
    band : (float, float)
    fr_error : float
        Relative RMS difference of the second-order model from the full one over the band.
    sim_r2 : float
        R^2 of the simulated second-order model against the record.
    balanced : StateSpace or None
    accepted : bool
    failed : list of str
    """

    record: PlantRecord
    arx: ARXModel
    full: object
    d2c: str
    mdk: dict
    band: tuple
    fr_error: float
    sim_r2: float
    balanced: object
    accepted: bool
    failed: list
    options: PlantOptions

    def reduced(self):
        """The second-order mechanical model (position or velocity output) as a transfer function."""
        import control

        m, d, k = self.mdk["m"], self.mdk["d"], self.mdk["k"]
        return control.tf([1.0, 0.0] if self.record.output == "zdot" else [1.0], [m, d, k])

    def to_dict(self) -> dict:
        """``identified.json``."""
        from .output import cpgdesign_version, json_safe

        rec, arx = self.record, self.arx
        tfs = {"arx": {"num": arx.b.tolist(), "den": np.r_[1.0, arx.a].tolist(), "dt": rec.tau,
                       "variable": "z (discrete, descending powers)"},
               "full": {**_tf_dict(self.full), "order": arx.order, "d2c": self.d2c},
               "reduced": {**_tf_dict(self.reduced()), "order": 2,
                           "method": "frequency-response fit of the mechanical impedance (m s^2 + d s + k)"},
               "balanced_truncation": None if self.balanced is None else {**_tf_dict(self.balanced), "order": 2}}
        doc = {"kind": "plant", "source": rec.source, "n_samples": rec.n_raw, "output": rec.output,
               "input": PLANT_INPUT, "sampling": {"tau": rec.tau, "resampled": rec.resampled, "n_grid": rec.t.size},
               "m": self.mdk["m"], "d": self.mdk["d"], "k": self.mdk["k"],
               "transfer_functions": tfs,
               "fit": {"arx_one_step_r2": arx.r2, "arx_rms": arx.rms, "arx_condition": arx.condition,
                       "band": list(self.band), "fr_error": self.fr_error, "sim_r2": self.sim_r2},
               "accepted": self.accepted, "failed": list(self.failed),
               "thresholds": {"r2_min": self.options.r2_min, "fr_max": self.options.fr_max},
               "tool": {"name": "cpgdesign", "version": cpgdesign_version()}}
        return json_safe(doc)


def _simulate_mdk(rec: PlantRecord, mdk: dict) -> np.ndarray:
    import control

    m, d, k = mdk["m"], mdk["d"], mdk["k"]
    A = np.array([[0.0, 1.0], [-k / m, -d / m]])
    C = np.array([[0.0, 1.0]]) if rec.output == "zdot" else np.array([[1.0, 0.0]])
    sys = control.ss(A, [[0.0], [1.0 / m]], C, [[0.0]])
    res = control.forced_response(sys, rec.t - rec.t[0], rec.u, initial_state=[rec.z0, rec.zdot0])
    return np.asarray(res.outputs).reshape(-1)


def identify_plant(rec: PlantRecord, order: int = 4, options: PlantOptions | None = None) -> PlantIdentification:
    """ARX of ``order``, continuous model, second-order (m, d, k) fit and its checks (module notes).

    Raises
    ------
    SpecError
        ``order`` < 1, or a constant input.
    NumericalError
        No usable (m, d, k) (zero inertia).
    """
    options = options or PlantOptions()
    band = excited_band(rec.u, rec.tau)
    if options.hold == "zoh":
        q = 1
        arx = fit_arx(rec.u, rec.y, order, rec.tau)
        full, how = d2c_zoh(arx.ss())
    else:
        q = decimation_factor(rec.tau, band[1], options.oversampling, rec.t.size, order)
        arx = fit_arx(decimate(rec.u, q), decimate(rec.y, q), order, rec.tau * q)
        full, how = d2c_tustin(arx.ss()), "tustin"
    mdk, fr_err = fit_mdk(full, band, rec.output, options.n_freq)
    ysim = _simulate_mdk(rec, mdk)
    tss = float(np.sum((rec.y - rec.y.mean()) ** 2))
    sim_r2 = 1 - float(np.sum((rec.y - ysim) ** 2)) / tss if tss > 0 else math.nan
    bal = balanced_truncation(full, 2)
    failed = []
    if not sim_r2 >= options.r2_min:
        failed.append(f"simulated second-order model R^2 = {sim_r2:.4g} < {options.r2_min:g}")
    if not fr_err <= options.fr_max:
        failed.append(f"second-order model differs from the order-{order} model by {fr_err:.3g} (relative RMS) "
                      f"> {options.fr_max:g} over {band[0]:.3g}..{band[1]:.3g} rad/s: the plant is not (1)-like there")
    return PlantIdentification(record=rec, arx=arx, full=full, d2c=how, mdk=mdk, band=band, fr_error=fr_err,
                               sim_r2=sim_r2, balanced=bal, accepted=not failed, failed=failed, options=options)


def plant_toml(ident: PlantIdentification) -> str:
    """``plant.toml``: a ``[plant]`` table (eq. 1) to paste into a spec."""
    mdk = ident.mdk
    return "\n".join([
        f"# Plant (1) identified from {ident.record.source} by cpgdesign identify plant:",
        f"# ARX order {ident.arx.order}, continuous by {ident.d2c.split(':')[0]}, second-order fit over "
        f"{ident.band[0]:.3g}..{ident.band[1]:.3g} rad/s; simulation R^2 = {ident.sim_r2:.4g}",
        "[plant]", f"m = {float(mdk['m'])!r}", f"d = {float(mdk['d'])!r}", f"k = {float(mdk['k'])!r}", ""])


def run_identify_plant(csv_path: str | Path, out_dir: str | Path, order: int = 4, log: TextIO | None = None,
                       options: PlantOptions | None = None) -> int:
    """``cpgdesign identify plant CSV [--order N]``: identified.json and plant.toml.

    Returns
    -------
    int
        0 accepted (simulation R^2 >= r2_min and frequency-response error <= fr_max), 3 otherwise
        (reasons printed to ``log``, stdout by default).
    """
    log = log or sys.stdout
    if order < 1:
        raise SpecError(f"--order: must be >= 1 (got {order})")
    ident = identify_plant(load_plant_data(csv_path, order), order, options)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "identified.json").write_text(json.dumps(ident.to_dict(), indent=2) + "\n")
    (out / "plant.toml").write_text(plant_toml(ident))
    src = Path(csv_path).name
    mdk = ident.mdk
    print(f"{src}: ARX order {order} ({ident.d2c}), one-step R^2 = {ident.arx.r2:.6g}; "
          f"m = {mdk['m']:.4g}, d = {mdk['d']:.4g}, k = {mdk['k']:.4g}; simulation R^2 = {ident.sim_r2:.4g}, "
          f"frequency-response error {ident.fr_error:.3g} over {ident.band[0]:.3g}..{ident.band[1]:.3g} rad/s",
          file=log)
    if ident.accepted:
        print(f"{src}: accepted", file=log)
    for why in ident.failed:
        print(f"{src}: NOT accepted: {why}", file=log)
    return 0 if ident.accepted else 3

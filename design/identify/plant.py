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
   The least-squares ARX fit is an equation-error fit: output noise enters the
   regressors ``y_{k-i}`` and biases it.  By default (``estimator = "iv4"``) it
   is refined by the four-step instrumental-variable method IV4 (:func:`fit_arx_iv4`;
   Ljung, *System Identification*, 2nd ed. 1999, sec. 7.6 and 15.3), whose
   instruments are the noise-free simulated output of the previous fit: consistent
   under output noise of any colour that is uncorrelated with the input.
3. Discrete -> continuous (``hold`` option): for a smoothly varying input
   (default) the inverse Tustin map (:func:`d2c_tustin`), the trapezoidal rule
   matching an input that varies between samples; for an input held by a DAC
   (``hold = "zoh"``, no decimation) the exact inverse of zero-order-hold sampling
   via the matrix logarithm (:func:`d2c_zoh`; Tustin when A_d has an eigenvalue
   on the negative real axis).  Both written by hand with numpy: python-control
   offers only the forward direction (``control.sample_system``, scipy's
   ``cont2discrete``) and neither it nor scipy has a d2c.  On a smooth
   chirp the ZOH inverse puts a half-sample delay into the model (measured: m
   2.6 % low at 13 ms steps, 0.1 % with Tustin).
4. Second-order mechanical model ``(m s^2 + d s + k)^-1`` (position) or
   ``s (m s^2 + d s + k)^-1`` (velocity) by a frequency-response fit of the full
   continuous model over the band the input excites (1 % to 99 % of the input's
   periodogram energy): ``min sum |G(jw) / (jw)^q (k - m w^2 + j d w) - 1|^2``, the
   relative error of the impedance, linear in (m, d, k); solved with proxsuite
   (:func:`~cpgdesign.design.identify.human.constrained_lstsq`) with the physical bounds
   ``m, d, k >= 0``.  The order-2 balanced reduction of the full model by
   ``control.balred`` (SLICOT through slycot; method ``"matchdc"``, unstable and
   marginal poles kept exactly, see :func:`balanced_reduction`) is reported
   alongside.
5. Quality: the second-order model is simulated along the record
   (``control.forced_response``); its initial state is the least-squares fit of
   the free responses to the record (the recorded first sample and a derivative
   of a noisy position are poor initial states: 2 % position noise put the
   simulation R^2 at 0.86 with m, d, k within 2 %); the fit is
   accepted (exit 0) when its simulation R^2 >= ``r2_min`` and its frequency
   response is within ``fr_max`` (relative RMS) of the full model over the band.

Examples
--------
>>> ident = identify_plant(load_plant_data("chirp.csv", 4), 4)   # doctest: +SKIP
>>> ident.mdk   # doctest: +SKIP

The command ``cpgdesign identify plant`` (:mod:`cpgdesign.cli.commands.identify`) writes
``identified.json`` and ``plant.toml`` from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.documents.base import cpgdesign_version, json_safe
from cpgdesign.design.identify.human import constrained_lstsq, local_poly_derivatives, read_csv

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
    "fit_arx_iv4",
    "IVOrderSelection",
    "select_iv4_order",
    "d2c_zoh",
    "d2c_tustin",
    "excited_band",
    "fit_mdk",
    "SlycotMissingError",
    "BALRED_METHOD",
    "balanced_reduction",
    "identify_plant",
    "plant_toml",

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
    estimator : str
        ``"iv4"`` (default): least-squares ARX refined by instrumental variables
        (:func:`fit_arx_iv4`), unbiased under output noise.  ``"arx"``: the
        least-squares ARX fit alone (thesis Appendix A).
    """

    r2_min: float = 0.9
    fr_max: float = 0.2
    n_freq: int = 200
    oversampling: float = 10.0
    hold: str = "smooth"
    estimator: str = "iv4"

    def __post_init__(self):
        if self.hold not in ("smooth", "zoh"):
            raise SpecError(f"plant options: hold must be 'smooth' or 'zoh' (got {self.hold!r})")
        if self.estimator not in ("iv4", "arx"):
            raise SpecError(f"plant options: estimator must be 'iv4' or 'arx' (got {self.estimator!r})")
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
        Bad file (see :func:`~cpgdesign.design.identify.human.read_csv`) or too short for the order.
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
        Order-2 balanced reduction of ``full`` (:func:`balanced_reduction`).
    balanced_note : str
        How it was reduced, or why there is none.
    estimator : str
        ``"iv4"``, or ``"arx"`` / ``"arx: <why IV4 was not used>"``.
    iv_orders : dict or None
        :attr:`IVOrderSelection.candidates` (None with ``estimator = "arx"``).
    order_requested : int
        ``--order``: the ARX order, or with IV4 the highest order tried (``arx.order`` is the one used).
    decimation : int
        Block-averaging factor ``q`` applied before the fit (1 with ``hold = "zoh"``).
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
    balanced_note: str
    estimator: str
    iv_orders: object
    order_requested: int
    decimation: int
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

        rec, arx = self.record, self.arx
        tfs = {"arx": {"num": arx.b.tolist(), "den": np.r_[1.0, arx.a].tolist(), "dt": rec.tau,
                       "variable": "z (discrete, descending powers)"},
               "full": {**_tf_dict(self.full), "order": arx.order, "d2c": self.d2c},
               "reduced": {**_tf_dict(self.reduced()), "order": 2,
                           "method": "frequency-response fit of the mechanical impedance (m s^2 + d s + k)"},
               # key kept from the first release; "method" says which balanced reduction (matchdc by default)
               "balanced_truncation": None if self.balanced is None else {
                   **_tf_dict(self.balanced), "order": self.balanced.nstates, "method": self.balanced_note}}
        doc = {"kind": "plant", "source": rec.source, "n_samples": rec.n_raw, "output": rec.output,
               "input": PLANT_INPUT, "sampling": {"tau": rec.tau, "resampled": rec.resampled, "n_grid": rec.t.size},
               "m": self.mdk["m"], "d": self.mdk["d"], "k": self.mdk["k"],
               "transfer_functions": tfs,
               "fit": {"estimator": self.estimator, "order_requested": self.order_requested, "order": arx.order,
                       "iv4_orders": None if self.iv_orders is None else {str(n): c for n, c in self.iv_orders.items()},
                       "decimation": self.decimation,
                       "arx_one_step_r2": arx.r2, "arx_rms": arx.rms, "arx_condition": arx.condition,
                       "band": list(self.band), "fr_error": self.fr_error, "sim_r2": self.sim_r2,
                       "balanced_truncation": self.balanced_note},
               "accepted": self.accepted, "failed": list(self.failed),
               "thresholds": {"r2_min": self.options.r2_min, "fr_max": self.options.fr_max},
               "tool": {"name": "cpgdesign", "version": cpgdesign_version()}}
        return json_safe(doc)


def _simulate_mdk(rec: PlantRecord, mdk: dict) -> np.ndarray:
    """Output of (1) with ``mdk`` along the record, from the least-squares initial state (module notes, step 5)."""
    import control

    m, d, k = mdk["m"], mdk["d"], mdk["k"]
    A = np.array([[0.0, 1.0], [-k / m, -d / m]])
    C = np.array([[0.0, 1.0]]) if rec.output == "zdot" else np.array([[1.0, 0.0]])
    sys = control.ss(A, [[0.0], [1.0 / m]], C, [[0.0]])
    t = rec.t - rec.t[0]
    forced = np.asarray(control.forced_response(sys, t, rec.u).outputs).reshape(-1)
    free = np.column_stack([np.asarray(control.initial_response(sys, t, x0).outputs).reshape(-1)
                            for x0 in ([1.0, 0.0], [0.0, 1.0])])
    x0, *_ = np.linalg.lstsq(free, rec.y - forced, rcond=None)    # minimum norm: z0 is unobservable when k = 0
    return forced + free @ x0


def identify_plant(rec: PlantRecord, order: int = 4, options: PlantOptions | None = None) -> PlantIdentification:
    """ARX of ``order``, continuous model, second-order (m, d, k) fit and its checks (module notes).

    Raises
    ------
    SpecError
        ``order`` < 1, or a constant input.
    NumericalError
        No usable (m, d, k) (zero inertia).
    SlycotMissingError
        slycot (needed by ``control.balred``) is not installed.
    """
    options = options or PlantOptions()
    band = excited_band(rec.u, rec.tau)
    q = 1 if options.hold == "zoh" else decimation_factor(rec.tau, band[1], options.oversampling, rec.t.size, order)
    u, y = decimate(rec.u, q), decimate(rec.y, q)
    arx = fit_arx(u, y, order, rec.tau * q)
    estimator, iv_orders = "arx", None
    if options.estimator == "iv4":
        sel = select_iv4_order(u, y, order, rec.tau * q, arx)
        arx, estimator, iv_orders = sel.model, sel.estimator, sel.candidates
    if options.hold == "zoh":
        full, how = d2c_zoh(arx.ss())
    else:
        full, how = d2c_tustin(arx.ss()), "tustin"
    mdk, fr_err = fit_mdk(full, band, rec.output, options.n_freq)
    ysim = _simulate_mdk(rec, mdk)
    tss = float(np.sum((rec.y - rec.y.mean()) ** 2))
    sim_r2 = 1 - float(np.sum((rec.y - ysim) ** 2)) / tss if tss > 0 else math.nan
    bal, bal_note = balanced_reduction(full, 2)
    failed = []
    if not sim_r2 >= options.r2_min:
        failed.append(f"simulated second-order model R^2 = {sim_r2:.4g} < {options.r2_min:g}")
    if not fr_err <= options.fr_max:
        failed.append(f"second-order model differs from the order-{arx.order} model by {fr_err:.3g} (relative RMS) "
                      f"> {options.fr_max:g} over {band[0]:.3g}..{band[1]:.3g} rad/s: the plant is not (1)-like there")
    return PlantIdentification(record=rec, arx=arx, full=full, d2c=how, mdk=mdk, band=band, fr_error=fr_err,
                               sim_r2=sim_r2, balanced=bal, balanced_note=bal_note, estimator=estimator,
                               iv_orders=iv_orders, order_requested=order, decimation=q, accepted=not failed,
                               failed=failed, options=options)


def plant_toml(ident: PlantIdentification) -> str:
    """``plant.toml``: a ``[plant]`` table (eq. 1) to paste into a spec."""
    mdk = ident.mdk
    return "\n".join([
        f"# Plant (1) identified from {ident.record.source} by cpgdesign identify plant:",
        f"# ARX order {ident.arx.order} ({ident.estimator.split(':')[0]}), continuous by {ident.d2c.split(':')[0]}, "
        f"second-order fit over "
        f"{ident.band[0]:.3g}..{ident.band[1]:.3g} rad/s; simulation R^2 = {ident.sim_r2:.4g}",
        "[plant]", f"m = {float(mdk['m'])!r}", f"d = {float(mdk['d'])!r}", f"k = {float(mdk['k'])!r}", ""])



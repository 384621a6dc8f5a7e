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
5. Output error (default, ``PlantOptions.output_error``): the physical model (1) with a
   constant force bias is fitted directly to the record, block-averaged to
   ``oe_oversampling`` times the band, by
   :func:`~cpgdesign.design.identify.output_error.fit_plant_oe` (CasADi RK4 per sample,
   multiple shooting, IPOPT), started from step 4; its (m, d, k) are the ones reported,
   with Gauss-Newton standard errors and 2-SE intervals.  It is accepted on the data:
   simulation R^2 on held-out blocks, residual whiteness (Ljung-Box), and each parameter
   resolved (``ci_max``); the frequency-response comparison with the ARX model is then
   reported only (it compared a model with another model).  A record from which no
   second-order model comes out is refused with the reason (exit 3).
6. Quality: the second-order model is simulated along the record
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

from cpgdesign.design.documents.base import cpgdesign_version, json_safe
from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.identify.arx import (ARXModel, IVOrderSelection, decimate, decimation_factor, fit_arx,
                                           fit_arx_iv4, select_iv4_order)
from cpgdesign.design.identify.continuous import (BALRED_METHOD, SlycotMissingError, balanced_reduction, d2c_tustin,
                                                  d2c_zoh, excited_band, fit_mdk)
from cpgdesign.design.identify.signals import local_poly_derivatives, read_csv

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
    output_error : bool
        True (default): (m, d, k) by the output-error fit of (1) to the record
        (:func:`~cpgdesign.design.identify.output_error.fit_plant_oe`), started from the
        frequency-response fit; accepted on the data (held-out blocks, residual whiteness,
        resolved parameters).  False: the frequency-response fit and its checks alone.
    oe_oversampling : float
        The output-error fit works on the record block-averaged to a Nyquist frequency of about
        this many times the top of the excited band (RK4 with a cubic mid-step input is accurate
        to ``~(w tau)^4`` there).
    ci_max : float
        Largest relative half-width (2 standard errors) of m and d accepted; k is
        resolved when its 2 SE are within ``ci_max`` of k, or of the smallest
        impedance magnitude ``|k - m w^2 + j d w|`` over the excited band (k negligible there).
    white_p_min : float
        Smallest Ljung-Box p-value (20 lags) of the output-error residual accepted.
    """

    r2_min: float = 0.9
    fr_max: float = 0.2
    n_freq: int = 200
    oversampling: float = 10.0
    hold: str = "smooth"
    estimator: str = "iv4"
    output_error: bool = True
    oe_oversampling: float = 10.0
    ci_max: float = 0.025
    white_p_min: float = 1e-5

    def __post_init__(self):
        if self.hold not in ("smooth", "zoh"):
            raise SpecError(f"plant options: hold must be 'smooth' or 'zoh' (got {self.hold!r})")
        if self.estimator not in ("iv4", "arx"):
            raise SpecError(f"plant options: estimator must be 'iv4' or 'arx' (got {self.estimator!r})")
        if not self.oversampling > 1 or not self.oe_oversampling > 1:
            raise SpecError(f"plant options: oversampling and oe_oversampling must be > 1 (got {self.oversampling}, "
                            f"{self.oe_oversampling})")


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


#: A non-uniform record is resampled on its median step onto at most this many times its rows.
RESAMPLE_MAX = 10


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
        span = (float(t[-1]) - float(t[0])) / tau
        if not math.isfinite(span) or span + 1 > RESAMPLE_MAX * t.size:
            k = int(np.argmax(dt))
            raise SpecError(f"{path}: t: sampling too irregular to resample on the median step {tau:.6g} s "
                            f"(a gap of {float(dt[k]):.6g} s after row {k + 2}; at most {RESAMPLE_MAX} x the rows)")
        n = int(math.floor(span + 1e-9)) + 1
        tg = t[0] + tau * np.arange(n)
        u, y = np.interp(tg, t, cols[PLANT_INPUT]), np.interp(tg, t, cols[output])
    half = min(10, (t.size - 1) // 2)
    if output == "zdot":
        zdot0 = float(cols["zdot"][0])
        z0 = float(cols["z"][0]) if "z" in cols else 0.0
    else:
        z0 = float(cols["z"][0])
        # z'(t_0) from the first window only (the first sample's fit uses exactly these samples)
        w = 2 * half + 1
        zdot0 = float(local_poly_derivatives(t[:w], cols["z"][:w], half)[0][0])
    return PlantRecord(t=tg, u=u, y=y, tau=tau, output=output, z0=z0, zdot0=zdot0, resampled=not uniform,
                       source=str(path), n_raw=t.size)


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
    start : dict
        The frequency-response (m, d, k) the output-error fit started from (``mdk`` without it).
    oe : PlantOEFit or None
        The output-error fit (None when switched off).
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
    start: dict = None
    oe: object = None

    def intervals(self) -> dict:
        """``m, d, k`` as ``[estimate - 2 SE, estimate + 2 SE]`` (k and d not below 0) of the output-error fit."""
        if self.oe is None or self.oe.mdk is None:
            return {}
        return {k: [max(v - 2 * self.oe.stderr[k], 0.0 if k != "m" else -math.inf), v + 2 * self.oe.stderr[k]]
                for k, v in self.oe.mdk.items()}

    def reduced(self):
        """The second-order mechanical model (position or velocity output) as a transfer function."""
        import control

        m, d, k = self.mdk["m"], self.mdk["d"], self.mdk["k"]
        if not math.isfinite(m):
            return None
        return control.tf([1.0, 0.0] if self.record.output == "zdot" else [1.0], [m, d, k])

    def to_dict(self) -> dict:
        """``identified.json``."""

        rec, arx = self.record, self.arx
        tfs = {"arx": {"num": arx.b.tolist(), "den": np.r_[1.0, arx.a].tolist(), "dt": rec.tau,
                       "variable": "z (discrete, descending powers)"},
               "full": None if self.full is None else {**_tf_dict(self.full), "order": arx.order, "d2c": self.d2c},
               "reduced": None if self.reduced() is None else {
                   **_tf_dict(self.reduced()), "order": 2,
                   "method": "the (m, d, k) of (1) reported: " + ("output error" if self.oe is not None and
                                                                 self.oe.mdk is not None else
                                                                 "frequency-response fit of the mechanical impedance "
                                                                 "(m s^2 + d s + k)")},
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
               "estimator": ("output error of (1) (multiple shooting, IPOPT), started from the "
                             f"{self.estimator.split(':')[0]} frequency-response fit" if self.oe is not None and
                             self.oe.mdk is not None else f"{self.estimator.split(':')[0]} frequency-response fit"),
               "start": self.start, "output_error": None if self.oe is None else _oe_plant_dict(self),
               "intervals": self.intervals() or None,
               "accepted": self.accepted, "failed": list(self.failed),
               "thresholds": {"r2_min": self.options.r2_min, "fr_max": self.options.fr_max,
                              "ci_max": self.options.ci_max, "white_p_min": self.options.white_p_min},
               "tool": {"name": "cpgdesign", "version": cpgdesign_version()}}
        return json_safe(doc)


def _oe_plant_dict(ident: "PlantIdentification") -> dict:
    """identified.json's ``output_error`` object of a plant (docs/commands.md)."""
    oe = ident.oe
    return {"values": oe.mdk, "stderr": oe.stderr or None, "f0": oe.f0, "initial_state": oe.x0,
            "identifiable": oe.identifiable, "fisher_condition": oe.condition,
            "collinear": [dict(c) for c in oe.collinear], "holdout": oe.holdout, "residual": oe.residual,
            "noise": oe.sigma, "autocorrelation_inflation": oe.inflation, "note": oe.note,
            "method": "plant (1) with a force bias f0 simulated along the (decimated) record, RK4 per sample, fitted "
                      "to the output by multiple shooting (CasADi, IPOPT); Gauss-Newton standard errors"}


def _resolution(ident_oe, band, options) -> list:
    """The ``failed`` lines of parameters the output-error fit does not resolve (PlantOptions.ci_max)."""
    out = []
    mdk, se = ident_oe.mdk, ident_oe.stderr
    w = np.logspace(math.log10(band[0]), math.log10(band[1]), 50)
    zmin = float(np.min(np.abs(mdk["k"] - mdk["m"] * w**2 + 1j * mdk["d"] * w)))
    for k in ("m", "d", "k"):
        half = 2 * se[k]
        if not math.isfinite(half):
            out.append(f"{k} not resolved: no standard error")
        elif half <= options.ci_max * abs(mdk[k]):
            continue
        elif k == "k" and half <= options.ci_max * zmin:
            continue
        else:
            ref = (f"{options.ci_max:g} x |k| or of the smallest impedance {zmin:.3g} over the band" if k == "k"
                   else f"{options.ci_max:g} x |{k}|")
            out.append(f"{k} not resolved by the record: {k} = {mdk[k]:.4g} +- {half:.3g} (2 standard errors) "
                       f"exceeds {ref}")
    return out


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

    A record from which no second-order model comes out (the frequency-response
    fit finds no inertia, or the ARX model has no continuous equivalent) is not
    an error but a refusal: ``accepted`` False with the reason, ``mdk`` all nan.

    Raises
    ------
    SpecError
        ``order`` < 1, or a constant input.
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
    full, how = None, "none"
    try:
        if options.hold == "zoh":
            full, how = d2c_zoh(arx.ss())
        else:
            full, how = d2c_tustin(arx.ss()), "tustin"
        mdk, fr_err = fit_mdk(full, band, rec.output, options.n_freq)
    except NumericalError as exc:
        nan = {"m": math.nan, "d": math.nan, "k": math.nan}
        return PlantIdentification(record=rec, arx=arx, full=full, d2c=how, mdk=nan, band=band, fr_error=math.nan,
                                   sim_r2=math.nan, balanced=None, balanced_note="not reduced (no model)",
                                   estimator=estimator, iv_orders=iv_orders, order_requested=order, decimation=q,
                                   accepted=False, options=options, start=None, oe=None,
                                   failed=[f"the record does not resolve a second-order model: {exc}"])
    start = dict(mdk)
    oe = _plant_oe(rec, band, mdk, options) if options.output_error else None
    if oe is not None and oe.mdk is not None:
        mdk = dict(oe.mdk)
    ysim = _simulate_mdk(rec, mdk)
    tss = float(np.sum((rec.y - rec.y.mean()) ** 2))
    sim_r2 = 1 - float(np.sum((rec.y - ysim) ** 2)) / tss if tss > 0 else math.nan
    bal, bal_note = balanced_reduction(full, 2)
    failed = _plant_failures(oe, sim_r2, fr_err, arx.order, band, options)
    return PlantIdentification(record=rec, arx=arx, full=full, d2c=how, mdk=mdk, band=band, fr_error=fr_err,
                               sim_r2=sim_r2, balanced=bal, balanced_note=bal_note, estimator=estimator,
                               iv_orders=iv_orders, order_requested=order, decimation=q, accepted=not failed,
                               failed=failed, options=options, start=start, oe=oe)


def _plant_oe(rec: PlantRecord, band: tuple, mdk: dict, options: PlantOptions):
    """The output-error fit of (1) started from ``mdk`` (:func:`~cpgdesign.design.identify.output_error.fit_plant_oe`),
    a CasADi or IPOPT failure as a refusal."""
    from cpgdesign.design.identify.output_error import fit_plant_oe

    # its own block averaging, to a Nyquist frequency of oe_oversampling x the band's top (also with
    # hold = "zoh": the block means of a held input are then treated as smooth)
    qo = decimation_factor(rec.tau, band[1], options.oe_oversampling, rec.t.size, 2)
    try:
        return fit_plant_oe(decimate(rec.t, qo), decimate(rec.u, qo), decimate(rec.y, qo), rec.output, mdk,
                            (rec.z0, rec.zdot0), zoh=options.hold == "zoh" and qo == 1)
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as exc:   # CasADi/IPOPT: a refusal
        from cpgdesign.design.identify.output_error import PlantOEFit

        return PlantOEFit(None, {}, [], True, math.nan, [], {}, {}, math.nan, 1.0,
                          f"{type(exc).__name__}: {str(exc).splitlines()[0]}")


def _plant_failures(oe, sim_r2: float, fr_err: float, arx_order: int, band: tuple, options: PlantOptions) -> list:
    """Why the identified plant is not accepted (empty: accepted), in the order of the checks."""
    failed = []
    if not sim_r2 >= options.r2_min:
        failed.append(f"simulated second-order model R^2 = {sim_r2:.4g} < {options.r2_min:g}")
    if oe is not None:
        if not oe.identifiable:
            cols = "; ".join(" and ".join(c) for c in oe.collinear)
            failed.append(f"the record cannot separate m, d, k (Fisher information condition number "
                          f"{oe.condition:.3g}): {cols} are not separable; excite a wider band")
        elif oe.mdk is None:
            failed.append(f"output-error fit of (1) failed: {oe.note}")
        else:
            if oe.holdout and not oe.holdout["r2"] >= options.r2_min:
                failed.append(f"held-out blocks: simulated output R^2 = {oe.holdout['r2']:.4g} < {options.r2_min:g}")
            if not oe.residual["at_noise_floor"] and not oe.residual["ljung_box_p"] >= options.white_p_min:
                failed.append(f"output-error residuals are not white (Ljung-Box p = {oe.residual['ljung_box_p']:.2g} "
                              f"< {options.white_p_min:g}, lag-1 autocorrelation "
                              f"{oe.residual['lag1_autocorrelation']:.3g}): the plant is not (1)-like")
            failed += _resolution(oe, band, options)
    elif not fr_err <= options.fr_max:
        failed.append(f"second-order model differs from the order-{arx_order} model by {fr_err:.3g} (relative RMS) "
                      f"> {options.fr_max:g} over {band[0]:.3g}..{band[1]:.3g} rad/s: the plant is not (1)-like there")
    return failed


def plant_toml(ident: PlantIdentification) -> str:
    """``plant.toml``: a ``[plant]`` table (eq. 1) to paste into a spec (commented out, with the reasons, when
    the fit is not accepted)."""
    mdk = ident.mdk
    table = ["[plant]", f"m = {float(mdk['m'])!r}", f"d = {float(mdk['d'])!r}", f"k = {float(mdk['k'])!r}"]
    if not ident.accepted:
        lines = [f"# Plant (1) from {ident.record.source}: NOT accepted by cpgdesign identify plant:",
                 *(f"# - {why}" for why in ident.failed)]
        if all(math.isfinite(v) for v in mdk.values()):
            lines += ["# The fit, not to be designed on:"] + [f"# {x}" for x in table]
        return "\n".join(lines + [""])
    how = (f"output error of (1), started from ARX order {ident.arx.order} ({ident.estimator.split(':')[0]})"
           if ident.oe is not None and ident.oe.mdk is not None else
           f"ARX order {ident.arx.order} ({ident.estimator.split(':')[0]}), continuous by {ident.d2c.split(':')[0]}, "
           f"second-order fit over {ident.band[0]:.3g}..{ident.band[1]:.3g} rad/s")
    lines = [f"# Plant (1) identified from {ident.record.source} by cpgdesign identify plant:",
             f"# {how}; simulation R^2 = {ident.sim_r2:.4g}"]
    box = ident.intervals()
    if box:
        lines.append("# estimate +- 2 standard errors: " + ", ".join(f"{k} in [{lo:.6g}, {hi:.6g}]"
                                                                     for k, (lo, hi) in box.items()))
    return "\n".join(lines + table + [""])

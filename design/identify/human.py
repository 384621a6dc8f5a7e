"""Identification of the human motor control, eqs. (18)-(21) of Zhao & Iwasaki (2020), from recorded CSV data.

The human is modelled (paper Sec. III-B, thesis ch. 5) by the mixed feedforward/feedback law

    v = m_hat z_d'' + d_hat z_d' + k_hat z_d + alpha (z' - z_d') + beta (z - z_d)      (18)

and by its two halves, the feedforward law (20) (``alpha = beta = 0``) and the
feedback law (21) (``m_hat = d_hat = k_hat = 0``).  Each is fitted by the least
squares problem (19), ``min ||b - A x||`` with rows
``a(t) = [z_d'', z_d', z_d, z' - z_d', z - z_d]``, solved as a QP with proxsuite so
that ``--fix k_hat=0`` (the paper's Table I setting) and optional bounds are
constraints of the same problem.  With ``--plant m=..,d=..,k=..`` each identified
law drives plant (1) (``u = 0``) along the recorded ``z_d`` from the recorded initial
state and is scored by the paper's correlation ``r = sum z z_model / sqrt(sum z^2
sum z_model^2)`` (``r_m``, ``r_ff``, ``r_fb``).

CSV input (header row, comma separated, any column order, extra columns ignored)
--------------------------------------------------------------------------------
``t``
    time [s], strictly increasing; the sampling period need not be constant
    (the paper: "the sampling period was not fixed").
``z``, ``z_d``, ``v``
    measured position, intended (reference) position, human force.
``zdot``, ``zdot_d``, ``zddot_d`` (optional)
    velocities and the reference acceleration.  When absent they are computed:
    ``z_d`` derivatives from a least-squares sinusoid fit ``c + a sin(w t) + b cos(w t)``
    when that fit is exact to :data:`SINE_RTOL` (a computed reference such as (22)),
    otherwise, like ``zdot``, by local polynomial differentiation
    (:func:`sliding_poly_derivatives`, a Savitzky-Golay filter generalised to
    non-uniform samples, written with numpy: the estimator of
    :func:`local_poly_derivatives` in O(n) memory from prefix sums of moments).

Scale: nothing of size n x window or n x n is formed.  The derivatives work on
blocks of samples; the least squares (19) is reduced in one pass over blocks of
rows to the 6 x 6 triangular factor of ``[A v]`` (:class:`NormalEquations`), from
which all three models are solved: their QPs (proxsuite, p x p), residuals,
condition numbers and standard errors.  A recording of 1e6 rows (a 9001-sample
derivative window) is identified in ~20 s with a peak RSS of ~0.55 GB, most of it
the CSV reader and the sinusoid fit (``benchmarks/identify_scale.py``).

Output error: with ``--plant`` the mixed model is then re-estimated without
differentiating the data (:func:`~cpgdesign.design.identify.output_error.fit_human_oe`:
plant (1) under (18) simulated along ``z_d`` and fitted to the recorded ``z`` and ``v``,
and ``z'`` when recorded, by multiple shooting with IPOPT), started from the least
squares; its Gauss-Newton standard errors give the ``[uncertainty]`` intervals of
``human.toml`` (:func:`human_toml`), and it is accepted on held-out blocks and on the
whiteness of its residuals.  ``HumanIdentification.estimator`` says which ran and why.

Identifiability: when the free regressors are (nearly) collinear (condition
number of the column-scaled matrix ``>= cond_max``; e.g. ``z_d'' = -omega^2 z_d``
for a sinusoidal ``z_d`` with ``k_hat`` free, or ``z = z_d``), the fit is the
minimum-norm solution, it is reported as not identifiable with the dependent
parameters named (:func:`collinearity_text`), and the command exits 3.

Hand-written numerics (numpy): the CSV reader, the local polynomial
differentiation, the sinusoid fit (golden-section search on the frequency), the
standard errors from the LS covariance and the correlation.  The constrained
least squares is proxsuite's dense QP on the normal equations; the validation
simulations are CasADi's CVODES integrator.

Examples
--------
>>> ident = identify_human(load_human_data("human.csv"), fix={"k_hat": 0.0},
...                        plant={"m": 2.0, "d": 10.0, "k": 0.0})   # doctest: +SKIP
>>> ident.accepted   # doctest: +SKIP

The command ``cpgdesign identify human`` (:mod:`cpgdesign.cli.commands.identify`) writes
``identified.json`` and ``human.toml`` from it.

The model itself (its parameters and regressors, its simulation on plant (1), the correlation and
the collinearity diagnosis) is in :mod:`cpgdesign.design.identify.human_model`, the derivatives in
:mod:`cpgdesign.design.identify.signals`; their public names are importable from here as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.identify.human_model import (HUMAN_PARAMS, MODEL_PARAMS, PAIR_MEANING, REGRESSORS,
                                                   ZERO_MEANING, collinearity_text, correlation,
                                                   not_identifiable_reason, simulate_plant)
from cpgdesign.design.identify.lsq import CHUNK_ROWS, LSQFit, NormalEquations, constrained_lstsq, constrained_lstsq_normal
from cpgdesign.design.identify.signals import (DERIV_BLOCK_ELEMENTS, PLANT_KEYS, SineFit, _check_plant,
                                               fit_sinusoid, local_poly_derivatives, read_csv,
                                               sliding_poly_derivatives)
from cpgdesign.design.documents.base import cpgdesign_version, json_safe

__all__ = [
    "HUMAN_PARAMS",
    "HUMAN_COLUMNS",
    "HUMAN_OPTIONAL_COLUMNS",
    "PLANT_KEYS",
    "SINE_RTOL",
    "IdentifyOptions",
    "LSQFit",
    "SineFit",
    "HumanData",
    "HumanIdentification",
    "read_csv",
    "local_poly_derivatives",
    "sliding_poly_derivatives",
    "fit_sinusoid",
    "constrained_lstsq",
    "load_human_data",
    "simulate_plant",
    "correlation",
    "identify_human",
    "collinearity_text",
    "not_identifiable_reason",
    "human_toml",
    "REGRESSORS",
    "MODEL_PARAMS",
    "ZERO_MEANING",
    "PAIR_MEANING",
    "DERIV_BLOCK_ELEMENTS",
]

#: Required columns of a human CSV.
HUMAN_COLUMNS = ("t", "z", "z_d", "v")
#: Optional columns (computed when absent).
HUMAN_OPTIONAL_COLUMNS = ("zdot", "zdot_d", "zddot_d")
#: A sinusoid fit of z_d is used for its derivatives when its RMS residual is below this fraction of z_d's RMS.
SINE_RTOL = 1e-3


@dataclass(frozen=True)
class IdentifyOptions:
    """Settings of the human identification.

    Attributes
    ----------
    r2_min : float
        Smallest R^2 of the mixed model (18) that is accepted (exit 0).
    r_min : float
        Smallest correlation r_m of the mixed model accepted when ``--plant`` is given.
    cond_max : float
        Largest condition number of the column-scaled regressor matrix of the free
        parameters; above it the fit is reported as not identifiable.
    window : float or None
        Local polynomial window [s] (full width) for derivatives; default 1/20 of the
        dominant period of z_d (sinusoid fit) or 21 samples, whichever is wider.
    degree : int
        Local polynomial degree (3: exact for cubics, first and second derivatives).
    rtol : float
        CVODES relative tolerance of the validation simulations.
    output_error : bool
        With a plant, estimate (18) by output error (:func:`~cpgdesign.design.identify.output_error.fit_human_oe`)
        started from the least squares (19); False keeps the least squares.
    r2_holdout_min : float
        Smallest R^2 of ``z - z_d`` on the held-out blocks (output-error fit) accepted.
    oe_max_rows : int
        Longest record given to the output-error fit (longer ones keep the least squares, with the reason).
    white_p_min : float
        Smallest Ljung-Box p-value (20 lags) of each output-error residual channel accepted: residuals
        that are not white mean the model does not explain the record (and its standard errors are not honest).
    """

    r2_min: float = 0.9
    r_min: float = 0.9
    cond_max: float = 1e8
    window: float | None = None
    degree: int = 3
    rtol: float = 1e-8
    output_error: bool = True
    r2_holdout_min: float = 0.9
    oe_max_rows: int = 50_000
    white_p_min: float = 1e-5

    def __post_init__(self):
        if not 0 < self.r2_min <= 1 or not -1 <= self.r_min <= 1:
            raise SpecError("identify options: r2_min must be in (0, 1] and r_min in [-1, 1]")
        if self.window is not None and not self.window > 0:
            raise SpecError(f"identify options: window must be > 0 (got {self.window})")
        if self.degree < 2:
            raise SpecError(f"identify options: degree must be >= 2 (got {self.degree})")
        if not -math.inf < self.r2_holdout_min <= 1:
            raise SpecError(f"identify options: r2_holdout_min must be <= 1 (got {self.r2_holdout_min})")


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class HumanData:
    """A human record with all regressor signals of (19).

    Attributes
    ----------
    t, z, zdot, z_d, zdot_d, zddot_d, v : ndarray
    source : str
        File name.
    columns : dict
        Column name -> "csv" or how it was computed.
    sine : SineFit or None
        Sinusoid fit of z_d (used for its derivatives when ``rel_residual`` < :data:`SINE_RTOL`).
    """

    t: np.ndarray
    z: np.ndarray
    zdot: np.ndarray
    z_d: np.ndarray
    zdot_d: np.ndarray
    zddot_d: np.ndarray
    v: np.ndarray
    source: str
    columns: dict
    sine: SineFit | None

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.t.size

    def regressors(self, rows: slice = slice(None)) -> np.ndarray:
        """Rows ``a(t) = [z_d'', z_d', z_d, z' - z_d', z - z_d]`` of (19) (all, or the slice ``rows``)."""
        zdot, zdot_d, z, z_d = self.zdot[rows], self.zdot_d[rows], self.z[rows], self.z_d[rows]
        return np.column_stack([self.zddot_d[rows], zdot_d, z_d, zdot - zdot_d, z - z_d])

    def normal_equations(self, chunk: int = CHUNK_ROWS) -> NormalEquations:
        """The least squares (19) of the mixed model reduced to :class:`NormalEquations`, ``chunk`` rows at a time.

        Only one block of regressor rows exists at a time (``chunk x 6`` floats).
        """
        return NormalEquations.from_blocks((self.regressors(slice(i, i + chunk)), self.v[i:i + chunk])
                                           for i in range(0, self.n, chunk))

    def sampling(self) -> dict:
        """Sampling summary (first and last time, smallest, median and largest step)."""
        dt = np.diff(self.t)
        return {"t0": float(self.t[0]), "t_end": float(self.t[-1]), "dt_min": float(dt.min()),
                "dt_median": float(np.median(dt)), "dt_max": float(dt.max()),
                "uniform": bool(dt.max() - dt.min() <= 1e-9 * np.median(dt))}


def _half_window(t: np.ndarray, window: float | None, period: float | None, degree: int) -> int:
    dt = float(np.median(np.diff(t)))
    if window is None:
        window = period / 20 if period else 0.0
    half = max(int(round(0.5 * window / dt)), 10, degree)
    return min(half, (t.size - 1) // 2)


def load_human_data(path: str | Path, options: IdentifyOptions | None = None) -> HumanData:
    """Read a human CSV (columns of the module notes) and compute missing derivatives.

    Raises
    ------
    SpecError
        Bad file (see :func:`read_csv`).
    """
    options = options or IdentifyOptions()
    cols = read_csv(path, HUMAN_COLUMNS, HUMAN_OPTIONAL_COLUMNS)
    t = cols["t"]
    how = {c: "csv" for c in cols}
    sine = fit_sinusoid(t, cols["z_d"])
    exact = sine is not None and sine.rel_residual < SINE_RTOL
    half = _half_window(t, options.window, 2 * np.pi / sine.omega if sine else None, options.degree)
    poly = f"local degree-{options.degree} polynomial over {2 * half + 1} samples"
    need_d = [c for c in ("zdot_d", "zddot_d") if c not in cols]
    if need_d:
        if exact:
            d1, d2 = sine(t, 1), sine(t, 2)
            src = (f"sinusoid fit of z_d (omega = {sine.omega:.6g} rad/s, amplitude = {sine.amplitude:.6g}, "
                   f"relative residual {sine.rel_residual:.2g})")
        else:
            d1, d2 = sliding_poly_derivatives(t, cols["z_d"], half, options.degree)
            src = poly
        if "zdot_d" not in cols:
            cols["zdot_d"], how["zdot_d"] = d1, src
        if "zddot_d" not in cols:
            cols["zddot_d"], how["zddot_d"] = d2, src
    if "zdot" not in cols:
        cols["zdot"], _ = sliding_poly_derivatives(t, cols["z"], half, options.degree)
        how["zdot"] = poly
    return HumanData(t=t, z=cols["z"], zdot=cols["zdot"], z_d=cols["z_d"], zdot_d=cols["zdot_d"],
                     zddot_d=cols["zddot_d"], v=cols["v"], source=str(path), columns=how, sine=sine)


# --------------------------------------------------------------------------- identification


@dataclass
class HumanIdentification:
    """Result of :func:`identify_human`: the three models, their fits and the validation.

    Attributes
    ----------
    data : HumanData
    fits : dict
        ``"mixed"``, ``"feedforward"``, ``"feedback"`` -> :class:`LSQFit`.
    plant : dict or None
        ``--plant`` values (m, d, k).
    r : dict
        ``"r_m"``, ``"r_ff"``, ``"r_fb"`` -> correlation (None without a plant or when a simulation failed).
    eq16 : dict
        ``d_alpha = d - alpha``, ``k_beta = k - beta``, ``holds``, ``plant_source``.
    omega_n : float or None
        ``sqrt((k - beta) / m)`` of the closed loop the mixed model sets (None if ``k - beta <= 0``).
    accepted : bool
    failed : list of str
        Reasons when not accepted.
    options : IdentifyOptions
    estimator : dict
        ``name`` (``"output error"`` or ``"least squares (19)"``) and ``why``.
    oe : HumanOEFit or None
        The output-error fit of the mixed model, when it was tried.
    """

    data: HumanData
    fits: dict
    plant: dict | None
    r: dict
    eq16: dict
    omega_n: float | None
    accepted: bool
    failed: list
    options: IdentifyOptions
    estimator: dict = field(default_factory=lambda: {"name": "least squares (19)", "why": ""})
    oe: object = None

    @property
    def output_error(self) -> bool:
        """Whether the mixed model's reported values are the output-error estimate."""
        return self.oe is not None and self.oe.result is not None

    def model(self, name: str) -> dict:
        """The identified.json object for a model (docs/commands.md): keys ``m_hat, d_hat, k_hat, alpha, beta`` (None if not in the model)."""
        if name == "mixed" and self.output_error:
            return {k: float(v) for k, v in zip(HUMAN_PARAMS, self.oe.result.theta)}
        vals = self.fits[name].values()
        return {k: vals.get(k) for k in HUMAN_PARAMS}

    def stderr(self) -> dict:
        """Standard errors of the reported mixed model (None for fixed parameters or when there are none)."""
        se = self.oe.result.stderr if self.output_error else self.fits["mixed"].stderr
        return {k: (float(v) if math.isfinite(v) else None) for k, v in zip(HUMAN_PARAMS, se)}

    def intervals(self) -> dict:
        """``alpha`` and ``beta`` as ``[estimate - 2 SE, estimate + 2 SE]`` of the output-error fit (empty without it)."""
        if not self.output_error:
            return {}
        vals, se = self.model("mixed"), self.stderr()
        return {k: [vals[k] - 2 * se[k], vals[k] + 2 * se[k]] for k in ("alpha", "beta")
                if se[k] is not None and se[k] > 0}

    def to_dict(self) -> dict:
        """``identified.json``."""

        d = self.data
        doc = {"kind": "human", "source": d.source, "n_samples": d.n,
               "columns": {"used": list(HUMAN_COLUMNS) + [c for c in HUMAN_OPTIONAL_COLUMNS if d.columns[c] == "csv"],
                           "derived": {c: how for c, how in d.columns.items() if how != "csv"}},
               "sampling": d.sampling()}
        for name in MODEL_PARAMS:
            doc[name] = self.model(name)
        doc["fit"] = {name: f.to_dict() for name, f in self.fits.items()}
        doc["estimator"] = dict(self.estimator)
        doc["output_error"] = None if self.oe is None else _oe_dict(self.oe)
        doc["uncertainty"] = {**self.intervals(), "level": "estimate +- 2 standard errors (output-error fit)"} \
            if self.intervals() else None
        doc["plant"] = self.plant
        doc["validation"] = {**self.r, "initial_state": [float(d.z[0]), float(d.zdot[0])],
                             "method": "each model drives plant (1) along the recorded z_d (CVODES); "
                                       "r = sum z z_model / sqrt(sum z^2 sum z_model^2)"}
        doc["eq16"] = self.eq16
        doc["omega_n"] = self.omega_n
        doc["omega_d"] = d.sine.omega if d.sine and d.sine.rel_residual < SINE_RTOL else None
        doc["accepted"] = self.accepted
        doc["failed"] = list(self.failed)
        doc["thresholds"] = {"r2_min": self.options.r2_min, "r_min": self.options.r_min,
                             "cond_max": self.options.cond_max, "r2_holdout_min": self.options.r2_holdout_min,
                             "white_p_min": self.options.white_p_min}
        doc["tool"] = {"name": "cpgdesign", "version": cpgdesign_version()}
        return json_safe(doc)


def _oe_dict(oe) -> dict:
    """identified.json's ``output_error`` object (docs/commands.md)."""
    out = {"identifiable": oe.identifiable, "fisher_condition": oe.condition,
           "collinear": [dict(c) for c in oe.collinear], "note": oe.note}
    res = oe.result
    if res is not None:
        out.update({"values": {k: float(v) for k, v in zip(HUMAN_PARAMS, res.theta)},
                    "stderr": {k: (float(v) if math.isfinite(v) else None) for k, v in zip(HUMAN_PARAMS, res.stderr)},
                    "initial_state": res.x0.tolist(), "solver": res.status, "iterations": res.iterations,
                    "noise": dict(res.sigma), "autocorrelation_inflation": res.inflation,
                    "residual": oe.residual, "holdout": oe.holdout, "plant": oe.plant,
                    "method": "multiple shooting (CasADi, RK4 per sample) with IPOPT; residuals z, v (and z' when "
                              "recorded) over their noise; standard errors from the Gauss-Newton covariance, "
                              "inflated by the AR(1) factor of the residuals' lag-1 autocorrelation"})
    return out


def _eq16(mixed: dict, plant: dict | None, source: str | None = None) -> tuple[dict, float | None]:
    if plant is not None:
        m, d, k, src = plant["m"], plant["d"], plant["k"], source or "--plant"
    else:
        m, d, k, src = mixed["m_hat"], mixed["d_hat"], mixed["k_hat"], "human internal model (m_hat, d_hat, k_hat)"
    d_alpha, k_beta = d - mixed["alpha"], k - mixed["beta"]
    wn = math.sqrt(k_beta / m) if k_beta > 0 and m > 0 else None
    return ({"d_alpha": d_alpha, "k_beta": k_beta, "holds": bool(d_alpha > 0 and k_beta > 0),
             "plant_source": src, "m": m, "d": d, "k": k}, wn)



def identify_human(data: HumanData, fix: Mapping[str, float] | None = None, plant: Mapping[str, float] | None = None,
                   options: IdentifyOptions | None = None, lower: Mapping[str, float] | None = None,
                   upper: Mapping[str, float] | None = None) -> HumanIdentification:
    """Fit the mixed (18), feedforward (20) and feedback (21) models by (19); validate with a plant.

    Parameters
    ----------
    data : HumanData
    fix : mapping, optional
        Parameters held at given values (e.g. ``{"k_hat": 0.0}``, Table I); each
        applies to the models that have the parameter.
    plant : mapping, optional
        ``m, d, k`` of plant (1) for the correlations r_m, r_ff, r_fb and condition (16).
        Without it (16) is evaluated on the human's internal model (m_hat, d_hat, k_hat).
    options : IdentifyOptions, optional
    lower, upper : mapping, optional
        Bounds (e.g. ``lower={"m_hat": 0.0}``), constraints of the QP.

    Returns
    -------
    HumanIdentification
    """
    options = options or IdentifyOptions()
    fix = dict(fix or {})
    for k in fix:
        if k not in HUMAN_PARAMS:
            raise SpecError(f"--fix: unknown name {k!r} (allowed: {', '.join(HUMAN_PARAMS)})")
    plant = _check_plant(plant)
    eq = data.normal_equations()
    fits = {}
    for name, params in MODEL_PARAMS.items():
        cols = [HUMAN_PARAMS.index(p) for p in params]
        sub = lambda d: {k: v for k, v in (d or {}).items() if k in params}  # noqa: E731
        fits[name] = constrained_lstsq_normal(eq.columns(cols), params, fix=sub(fix), lower=sub(lower),
                                              upper=sub(upper), cond_max=options.cond_max)
    estimator, oe = _run_output_error(data, fits["mixed"], plant, fix, lower, upper, options)
    if oe is not None and oe.result is not None:
        mixed = {k: float(v) for k, v in zip(HUMAN_PARAMS, oe.result.theta)}
    else:
        mixed = {k: float(v) for k, v in fits["mixed"].values().items()}
    eq16, wn = _eq16(mixed, plant if plant is not None or oe is None or oe.plant is None else oe.plant,
                     None if plant is not None or oe is None or oe.plant is None else
                     "plant (1) estimated with the law by output error")
    r = {"r_m": None, "r_ff": None, "r_fb": None}
    if plant is not None:
        for key, name in (("r_m", "mixed"), ("r_ff", "feedforward"), ("r_fb", "feedback")):
            vals = mixed if name == "mixed" else fits[name].values()
            theta = [vals.get(k, 0.0) for k in HUMAN_PARAMS]
            r[key] = correlation(data.z, simulate_plant(data, plant, theta, options.rtol))
    failed = []
    fm = fits["mixed"]
    if not fm.identifiable:
        failed.append(not_identifiable_reason("mixed", fm, options.cond_max))
    if not fm.r2 >= options.r2_min:
        failed.append(f"mixed model R^2 = {fm.r2:.4g} < {options.r2_min:g}")
    if oe is not None and fm.identifiable:
        if not oe.identifiable:
            failed.append(f"mixed model not identifiable by output error (Fisher information condition number "
                          f"{oe.condition:.3g} >= {options.cond_max:g}): "
                          f"{collinearity_text(_as_fit(oe))}")
        elif oe.result is None:
            failed.append(f"output-error fit failed ({oe.note}): the least-squares (19) estimate reported is "
                          "biased by the differentiated z")
        elif oe.holdout and not oe.holdout["r2_e"] >= options.r2_holdout_min:
            failed.append(f"held-out fit of z - z_d: R^2 = {oe.holdout['r2_e']:.4g} < {options.r2_holdout_min:g} "
                          "(the model does not predict the tracking error it was not fitted on)")
        if oe.result is not None:
            for ch, st in oe.residual.items():
                if not st["at_noise_floor"] and not st["ljung_box_p"] >= options.white_p_min:
                    failed.append(f"output-error residuals of {ch} are not white (Ljung-Box p = {st['ljung_box_p']:.2g} "
                                  f"< {options.white_p_min:g}, lag-1 autocorrelation "
                                  f"{st['lag1_autocorrelation']:.3g}): (18) does not explain the record")
    if not eq16["holds"]:
        failed.append(f"eq16 fails with {eq16['plant_source']}: d - alpha = {eq16['d_alpha']:.4g}, "
                      f"k - beta = {eq16['k_beta']:.4g} (both must be > 0)")
    if plant is not None and not (r["r_m"] is not None and r["r_m"] >= options.r_min):
        rm = "undefined (simulation failed)" if r["r_m"] is None else f"{r['r_m']:.4g}"
        failed.append(f"r_m = {rm} < {options.r_min:g}")
    return HumanIdentification(data=data, fits=fits, plant=plant, r=r, eq16=eq16, omega_n=wn,
                               accepted=not failed, failed=failed, options=options, estimator=estimator, oe=oe)


def _as_fit(oe) -> LSQFit:
    """An :class:`LSQFit` shell carrying an output-error fit's collinearity, for :func:`collinearity_text`."""
    return LSQFit(names=HUMAN_PARAMS, x=np.zeros(5), stderr=np.full(5, np.nan), rms=math.nan, r2=math.nan,
                  condition=oe.condition, identifiable=False, dof=0, status="", eq_residual=0.0,
                  collinear=[{k: v for k, v in c.items() if k in HUMAN_PARAMS} or c for c in oe.collinear])


def _run_output_error(data: HumanData, ls: LSQFit, plant, fix, lower, upper, options) -> tuple[dict, object]:
    """Which estimator runs for the mixed model, and the output-error fit when it does (module notes)."""
    from cpgdesign.design.identify.output_error import fit_human_oe

    ls_name = "least squares (19)"
    if not options.output_error:
        return {"name": ls_name, "why": "output error switched off (IdentifyOptions.output_error)"}, None
    if lower or upper:
        return {"name": ls_name, "why": "bounds are constraints of the least squares only"}, None
    if not ls.identifiable:
        return {"name": ls_name, "why": "the regressors of (19) are collinear: nothing to start an output-error "
                                        "fit from (see failed)"}, None
    if data.n > options.oe_max_rows:
        return {"name": ls_name, "why": f"{data.n} rows > {options.oe_max_rows} (IdentifyOptions.oe_max_rows): "
                                        "the output-error fit was not run (on long records the derivative "
                                        "window is long and the least squares' bias small)"}, None
    from cpgdesign.design.identify.output_error import HumanOEFit

    theta0 = np.array([ls.values()[k] for k in HUMAN_PARAMS])
    try:
        oe = fit_human_oe(data, plant, theta0, {k: float(v) for k, v in fix.items()}, cond_max=options.cond_max)
        if oe.result is None and plant is None:
            oe.note += " (the plant (1) was estimated with the law: --plant m=..,d=..,k=.. removes 3 unknowns)"
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as exc:   # CasADi/IPOPT failures: a refusal
        oe = HumanOEFit(None, True, math.nan, [], {}, {}, f"failed ({type(exc).__name__}: {str(exc).splitlines()[0]})")
    if oe.result is None:
        return {"name": ls_name, "why": f"output error {oe.note}"}, oe
    zdot = "z, v and the recorded z'" if data.columns.get("zdot") == "csv" else "z and v"
    on = ("--plant given: (18) simulated on plant (1)" if plant is not None else
          "no --plant: (18) simulated on plant (1) whose m, d, k are estimated with it")
    return {"name": "output error",
            "why": f"{on} and fitted to the recorded {zdot} (no differentiated data), started from the least "
                   "squares (19)"}, oe


def human_toml(ident: HumanIdentification) -> str:
    """``human.toml``: a ``[human]`` table (alpha, beta of the mixed model) to paste into a spec for ``rio design``.

    With the output-error estimate it also has an ``[uncertainty]`` table with
    ``alpha`` and ``beta`` as ``[estimate - 2 SE, estimate + 2 SE]`` (docs/spec.md),
    the set ``rio design`` / ``rio robust`` certify a design over.
    """
    mixed = ident.model("mixed")
    d = ident.data
    how = ("output error (simulated plant (1) fitted to the record), started from least squares (19)"
           if ident.output_error else "least squares (19)")
    lines = [f"# Human motor control (6) identified from {d.source} by cpgdesign identify human:",
             f"# mixed model (18) fitted by {how}; v = v_d + alpha (z' - z_d') + beta (z - z_d).",
             f"# m_hat = {mixed['m_hat']:.6g}, d_hat = {mixed['d_hat']:.6g}, k_hat = {mixed['k_hat']:.6g}; "
             f"R^2 = {ident.fits['mixed'].r2:.4g}; eq16 {'holds' if ident.eq16['holds'] else 'FAILS'} "
             f"({ident.eq16['plant_source']})",
             "[human]", f"alpha = {mixed['alpha']!r}", f"beta = {mixed['beta']!r}"]
    box = ident.intervals()
    if box:
        se = ident.stderr()
        lines += ["", "# The identified person as a set: estimate +- 2 standard errors of the output-error fit",
                  "# (" + ", ".join(f"{k} standard error {se[k]:.4g}" for k in box) + ").",
                  "[uncertainty]"] + [f"{k} = [{lo!r}, {hi!r}]" for k, (lo, hi) in box.items()]
    else:
        lines += ["", "# No [uncertainty] intervals: they come from the output-error fit, which did not run "
                      "(identified.json: estimator)."]
    if ident.output_error and ident.oe.plant is not None:
        pl = ident.oe.plant
        lines.insert(3, f"# plant (1) estimated with the law: m = {pl['m']:.6g}, d = {pl['d']:.6g}, "
                        f"k = {pl['k']:.6g} (standard errors {pl['stderr']['m']:.2g}, {pl['stderr']['d']:.2g}, "
                        f"{pl['stderr']['k']:.2g})")
    if d.sine is not None and d.sine.rel_residual < SINE_RTOL:
        amp, ph = float(d.sine.amplitude), float(d.sine.phase)
        lines += ["", "# The recorded z_d as a [target] (eq. 2) if you need one:",
                  "# [target]", f"# amplitude = {amp!r}", f"# omega = {float(d.sine.omega)!r}"]
        if abs(ph) > 1e-6:
            lines.append(f"# phase = {ph!r}")
    return "\n".join(lines) + "\n"



"""Fast batched design points of the RIO: ``h`` sweeps of the design procedure.

A *design point* is: the periodic solution ``x_d`` of (10) (Newton shooting),
``kappa``, ``zeta = 1 - mu kappa``, ``g`` from (11a) with that ``kappa``, the
forced multipliers of ``x_d`` and the closed-loop multipliers of (14)-(15).
:func:`rio_sweep` evaluates the points with the atlas's compiled batches
(:mod:`cpgdesign.design.rio.atlas`: the same unrolled Newton, the closed-loop
monodromies, the one evaluator of ``rio sweep``, ``rio grid``, ``rio robust`` and
``rio atlas``), takes the eigenvalues of all monodromies with one batched
:func:`numpy.linalg.eigvals`, and retries the points whose Newton did not converge with the continuation of
:func:`~cpgdesign.design.analysis.orbit.rio_orbit`, warm-started from a converged
neighbour.  Large grids can be split over processes (``processes``).

Examples
--------
>>> import numpy as np
>>> s = rio_sweep(np.linspace(0.02, 0.5, 25), mu=1.01, varpi=3.0, a=1.0, omega=2.0,
...               m=1.0, d=10.0, k=1.0, alpha=0.0, beta=0.0, delta=10.0)   # doctest: +SKIP
>>> s.floquet_max.max() < 1                                                 # doctest: +SKIP
True
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.averaging import fastest_rate
from cpgdesign.design.errors import NumericalError
from cpgdesign.design.analysis.floquet import closed_loop_floquet
from cpgdesign.design.analysis.orbit import DEFAULT_STEPS, rio_gain, rio_linear_guess, rio_orbit

__all__ = [
    "SWEEP_PARAMS",
    "SWEEP_COLUMNS",
    "RIOSweep",
    "rio_sweep",
    "sweep_from_spec",
    "RATE_STEP_MAX",
    "KAPPA_MIN",
    "rate_limit",
    "check_rate",
]

#: The closed loop's fastest rate (:func:`~cpgdesign.design.analysis.averaging.fastest_rate`)
#: times the RK4 step ``T / steps`` may be at most this.  RK4 is stable up to 2.78 on the negative
#: real axis; probed on the bundled 1-DOF examples with one field scaled at a time: 2.76 designs
#: and verifies, 3.4 to 3.9 no longer verify (the step-doubling tolerance grows), 4.3 and more
#: overflow to NaN.
RATE_STEP_MAX = 2.0

#: Smallest mean slope ``kappa`` of ``psi`` on an orbit that is used.  Deeper saturation leaves
#: fewer than a handful of the orbit's RK4 samples where ``psi' = 1 - tanh^2`` is not 0, so
#: ``kappa`` (and ``g`` of (11a), which divides by it) is no longer resolved (probed: 0.055 accurate,
#: 0.008 with a step-doubling change of 5 %, 0 with a division by zero).
KAPPA_MIN = 0.02

#: Inputs ``q`` of a design point, in this order.
SWEEP_PARAMS = ("h", "mu", "varpi", "a", "omega", "m", "d", "k", "alpha", "beta", "delta")

#: Columns of ``sweep.csv`` (docs/commands.md), all attributes of :class:`RIOSweep`.
SWEEP_COLUMNS = ("h", "kappa", "zeta", "g", "floquet_max", "forced_floquet_max")




@dataclass
class RIOSweep:
    """An ``h`` sweep of RIO design points (arrays of length ``len(h)``).

    Attributes
    ----------
    h, kappa, zeta, g, floquet_max, forced_floquet_max : ndarray
        The columns of ``sweep.csv``: ``g`` from (11a) with the computed
        ``kappa``; ``floquet_max`` the closed-loop ``tau(h)`` of (14);
        ``forced_floquet_max`` the largest multiplier of ``x_d`` in (10).
        NaN where no orbit was found (see ``failures``).
    x0 : ndarray, shape (n, 2)
        ``(p(0), pdot(0))`` of each orbit.
    multipliers, forced_multipliers : ndarray, shapes (n, 6), (n, 2)
        All multipliers, largest modulus first.
    averaged_hurwitz : ndarray of bool
        ``Abar`` (15 with ``psi'`` replaced by ``kappa``) Hurwitz.
    disagreement : ndarray of bool
        Averaging and Floquet disagree.
    residual : ndarray
        Periodicity defect of each orbit.
    params : dict
        The parameters of the sweep as given (scalars, or arrays with one value per point).
    failures : dict
        ``{index: message}`` of points where no orbit was found.
    steps : int
    """

    h: np.ndarray
    kappa: np.ndarray
    zeta: np.ndarray
    g: np.ndarray
    floquet_max: np.ndarray
    forced_floquet_max: np.ndarray
    x0: np.ndarray
    multipliers: np.ndarray
    forced_multipliers: np.ndarray
    averaged_hurwitz: np.ndarray
    disagreement: np.ndarray
    residual: np.ndarray
    params: dict
    failures: dict = field(default_factory=dict)
    steps: int = DEFAULT_STEPS

    def columns(self) -> dict:
        """The ``sweep.csv`` columns (:data:`SWEEP_COLUMNS`) as a dict of arrays."""
        return {c: getattr(self, c) for c in SWEEP_COLUMNS}


def rate_limit(omega: float, steps: int = DEFAULT_STEPS) -> float:
    """Fastest closed-loop rate that ``steps`` RK4 steps per period ``2 pi / omega`` resolve (:data:`RATE_STEP_MAX`)."""
    return RATE_STEP_MAX * steps * omega / (2 * np.pi)


def check_rate(spec, mu: float | None = None, steps: int = DEFAULT_STEPS, what: str = "rio design") -> float:
    """Refuse a 1-DOF spec whose closed loop (13) is too fast for ``steps`` RK4 steps per period of ``z_d``.

    Parameters
    ----------
    spec : cpgdesign.design.spec.parse.Spec
        ``[plant]`` (1 DOF), ``[target]``, ``[human]``, ``[rio]``.
    mu : float, optional
        The inhibition strength (default the spec's; 1.01, the largest :func:`pick_mu`
        picks, when the spec has none).
    steps : int
        RK4 steps per period.
    what : str
        The command, for the message.

    Returns
    -------
    float
        The fastest rate over ``omega_d`` (at most ``rate_limit(1, steps)``).

    Raises
    ------
    SpecError
        One line naming the field whose tenfold change towards a slower loop lowers the
        rate the most (``[target].omega`` when none halves it), with the rate and the limit.
    """
    from cpgdesign.design.errors import SpecError

    mu = spec.rio.mu if mu is None else mu
    mu = 1.01 if mu is None else mu
    p = dict(m=spec.plant.m, d=spec.plant.d, k=spec.plant.k, alpha=spec.human.alpha, beta=spec.human.beta,
             delta=spec.rio.delta, varpi=spec.rio.varpi, mu=mu, omega=spec.target.omega)
    limit = rate_limit(1.0, steps)
    rate = float(fastest_rate(**p)) / p["omega"]
    if rate <= limit:
        return rate
    trials = {"[plant].m": {"m": p["m"] * 10}, "[plant].d": {"d": p["d"] / 10}, "[plant].k": {"k": p["k"] / 10},
              "[human].alpha": {"alpha": p["alpha"] / 10}, "[human].beta": {"beta": p["beta"] / 10},
              "[rio].delta": {"delta": p["delta"] / 10}, "[rio].varpi": {"varpi": p["varpi"] / 10}}
    if spec.rio.mu is not None and mu > 1.1:
        trials["[rio].mu"] = {"mu": 1 + (mu - 1) / 10}
    after = {key: float(fastest_rate(**dict(p, **change))) for key, change in trials.items()}
    field = min(after, key=lambda key: (after[key], list(trials).index(key)))
    if not after[field] < 0.5 * rate * p["omega"]:
        field = "[target].omega"  # no one field makes the loop fast: the target is slow against all of them
    raise SpecError(f"{spec.source}: {field}: the closed loop (13) is too fast for {what}: its fastest rate is "
                    f"{rate:.3g} omega_d, and {steps} RK4 steps per period of z_d resolve at most {limit:.3g} "
                    "omega_d (docs/spec.md, Numeric ranges)")


def _sorted_eigs(M):
    ev = np.linalg.eigvals(M)
    idx = np.argsort(-np.abs(ev), axis=-1, kind="stable")
    return np.take_along_axis(ev, idx, axis=-1)


@lru_cache(maxsize=None)
def _averaged_matrix_function(n: int) -> ca.Function:
    """``A_slope`` of (15) mapped over ``n`` points (the averaged matrix: both slopes ``kappa``)."""
    from cpgdesign.design.analysis.averaging import slope_linearization_function

    return slope_linearization_function().map(n, "serial")


def _run_batch(h, fixed, guesses, steps, compile):
    """The design points of a chunk on the atlas's evaluator (:mod:`cpgdesign.design.rio.atlas`).

    The orbit by the compiled Newton batch, the closed-loop monodromies by the compiled
    monodromy batch (one evaluator behind ``rio sweep``, ``rio grid``, ``rio robust`` and
    ``rio atlas``), the averaged matrix (15) with both slopes at ``kappa``.  ``compile`` is
    kept for callers: the evaluator's batches are always compiled (or, without a C compiler,
    run in the CasADi virtual machine).
    """
    from cpgdesign.design.analysis.rio_batch import monodromies_batch, orbit_newton_batch

    n = h.size
    q = np.empty((len(SWEEP_PARAMS), n))
    q[0] = h
    for i, name in enumerate(SWEEP_PARAMS[1:], start=1):
        q[i] = fixed[name]
    rp = q[:5]
    xs0, res, kappa, Pf = orbit_newton_batch(np.asarray(guesses, dtype=float).T, rp, steps)
    h_, mu, varpi, a, omega = rp
    with np.errstate(divide="ignore", invalid="ignore"):
        g = rio_gain(q[10], h_, varpi, omega, kappa)
    qcl = np.vstack([q[:10], g[None, :]])
    P = monodromies_batch(xs0, 2 * np.pi / omega, dict(zip(SWEEP_PARAMS[:10], q[:10]), g=g), steps)
    Ab = np.asarray(_averaged_matrix_function(n)(np.vstack([kappa, kappa]), *qcl[5:10], g, h_, mu, varpi),
                    dtype=float).reshape(6, n, 6).transpose(1, 0, 2)
    return xs0.T, res, kappa, g, Pf, P, Ab


def rio_sweep(h, *, mu: float, varpi: float, a: float, omega: float, m: float, d: float, k: float,
              alpha: float, beta: float, delta: float, steps: int = DEFAULT_STEPS, compile: bool = False,
              processes: int = 1, progress: bool | None = None, chunk: int = 64) -> RIOSweep:
    """Design points of the RIO for each ``h`` (the thesis's Fig 2.4, middle and bottom).

    Parameters
    ----------
    h : array_like
        Values of ``h`` (nonzero).
    mu, varpi : float or array_like
        RIO parameters.
    a, omega : float or array_like
        Target ``z_d = a sin(omega t)``.
    m, d, k, alpha, beta : float or array_like
        Plant (1) and human (6).
    delta : float or array_like
        Damping compensation; ``g`` follows from (11a) at each ``h``.

        Every parameter may also be an array broadcast against ``h``: then
        point ``i`` is the design ``(h[i], mu[i], ...)`` (used by the
        ``(varpi, r, h)`` grid of :mod:`cpgdesign.design.rio.grid`).
    steps : int
        RK4 steps per period.
    compile : bool
        Kept for callers: the atlas's batches the points run on are always compiled
        (:func:`_run_batch`).
    processes : int
        Split the points over this many worker processes (``0``: all cores).
    progress : bool, optional
        Show a progress bar (default: only when stderr is a terminal).
    chunk : int
        Points per batched call.

    Returns
    -------
    RIOSweep
    """
    h = np.atleast_1d(np.asarray(h, dtype=float))
    if np.any(h == 0):
        raise ValueError("rio_sweep: h must be nonzero")
    fixed = dict(mu=mu, varpi=varpi, a=a, omega=omega, m=m, d=d, k=k, alpha=alpha, beta=beta, delta=delta)
    per_point = {key: np.broadcast_to(np.asarray(val, dtype=float), h.shape) for key, val in fixed.items()}
    if progress is None:
        progress = sys.stderr.isatty()
    chunks = [np.arange(i, min(i + chunk, h.size)) for i in range(0, h.size, chunk)]
    jobs = [(h[c], {key: val[c] for key, val in per_point.items()}, steps, compile) for c in chunks]
    if processes == 0:
        processes = os.cpu_count() or 1
    if processes > 1 and len(chunks) > 1:
        import multiprocessing as mp

        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
        with ctx.Pool(min(processes, len(chunks))) as pool:
            parts = _progress(pool.imap(_sweep_chunk_star, jobs), len(chunks), progress)
            parts = list(parts)
    else:
        parts = [_sweep_chunk_star(job) for job in _progress(jobs, len(chunks), progress)]
    return _merge(parts, h, fixed, per_point, steps)


def _progress(it, total, show):
    if not show:
        return it
    from tqdm import tqdm

    return tqdm(it, total=total, desc="rio sweep", unit="batch", file=sys.stderr)


def _sweep_chunk_star(args):
    return _sweep_chunk(*args)


def _sweep_chunk(h, fixed, steps, compile):
    # ``fixed`` holds one value per point (arrays of the chunk's length; scalars are broadcast).
    P = {key: np.broadcast_to(np.asarray(val, dtype=float), h.shape) for key, val in fixed.items()}
    orbit_args = [(P["mu"][i], P["varpi"][i], P["a"][i], P["omega"][i]) for i in range(h.size)]
    guesses = np.array([rio_linear_guess(h[i], *orbit_args[i]) for i in range(h.size)])
    xs0, res, kappa, g, Pf, P_cl, Ab = _run_batch(h, P, guesses, steps, compile)
    scale = np.maximum(1.0, np.max(np.abs(xs0), axis=1))
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(res) & (res < 1e-8 * scale) & np.all(np.isfinite(xs0), axis=1)
    failures = {}
    # Retry the failed points with continuation, warm-started from the nearest converged neighbour
    # that differs from it in h only (another (mu, varpi, a, omega) may have a different orbit).
    for i in np.flatnonzero(~ok):
        good = [j for j in np.flatnonzero(ok) if orbit_args[j] == orbit_args[i]]
        x0 = xs0[min(good, key=lambda j: abs(h[j] - h[i]))] if good else None
        try:
            orb = rio_orbit(h[i], *orbit_args[i], steps=steps, x0=x0)
        except NumericalError:
            try:
                orb = rio_orbit(h[i], *orbit_args[i], steps=steps)
            except NumericalError as exc:
                failures[i] = str(exc)
                continue
        if not orb.kappa >= KAPPA_MIN:
            failures[i] = (f"kappa = {orb.kappa:.3g} < {KAPPA_MIN:g}: psi saturates too deeply on the orbit for "
                           f"{steps} RK4 steps per period")
            continue
        fl = closed_loop_floquet(orb, P["m"][i], P["d"][i], P["k"][i], P["alpha"][i], P["beta"][i],
                                 delta=P["delta"][i])
        xs0[i], res[i], kappa[i] = orb.x0, orb.residual, orb.kappa
        g[i] = orb.gain(P["delta"][i])
        Pf[i], P_cl[i], Ab[i] = orb.monodromy, fl.monodromy, fl.averaged_matrix
        ok[i] = True
    for i in np.flatnonzero(ok & ~(kappa >= KAPPA_MIN)):
        ok[i] = False
        failures[i] = (f"kappa = {kappa[i]:.3g} < {KAPPA_MIN:g}: psi saturates too deeply on the orbit for "
                       f"{steps} RK4 steps per period")
    finite = np.all(np.isfinite(P_cl), axis=(1, 2)) & np.all(np.isfinite(Pf), axis=(1, 2)) & np.all(
        np.isfinite(Ab), axis=(1, 2)) & np.isfinite(g)
    for i in np.flatnonzero(ok & ~finite):
        ok[i] = False
        failures[i] = "the closed-loop monodromy is not finite (the RK4 integration diverged)"
    return dict(xs0=xs0, res=res, kappa=kappa, g=g, Pf=Pf, P=P_cl, Ab=Ab, ok=ok, failures=failures)


def _merge(parts, h, fixed, per_point, steps):
    cat = {key: np.concatenate([p[key] for p in parts]) for key in ("xs0", "res", "kappa", "g", "Pf", "P", "Ab", "ok")}
    failures, offset = {}, 0
    for p in parts:
        failures.update({offset + i: msg for i, msg in p["failures"].items()})
        offset += p["ok"].size
    ok = cat["ok"]
    for key in ("P", "Pf", "Ab"):  # the points without an orbit: no eigenvalues of NaN matrices
        cat[key][~ok] = 0.0
    mult = _sorted_eigs(cat["P"])
    fmult = _sorted_eigs(cat["Pf"])
    fmax = np.abs(mult[:, 0])
    ffmax = np.abs(fmult[:, 0])
    hurwitz = np.all(np.linalg.eigvals(cat["Ab"]).real < 0, axis=1)
    kappa, g = cat["kappa"].copy(), cat["g"].copy()
    for arr in (kappa, g, fmax, ffmax):
        arr[~ok] = np.nan
    mult[~ok] = np.nan
    fmult[~ok] = np.nan
    return RIOSweep(h=h, kappa=kappa, zeta=1 - per_point["mu"] * kappa, g=g, floquet_max=fmax, forced_floquet_max=ffmax,
                    x0=cat["xs0"], multipliers=mult, forced_multipliers=fmult, averaged_hurwitz=hurwitz,
                    disagreement=ok & (hurwitz != (fmax < 1)), residual=cat["res"], params=dict(fixed),
                    failures=failures, steps=steps)


def sweep_from_spec(spec, h, **kwargs) -> RIOSweep:
    """:func:`rio_sweep` with the plant, target, human and RIO of a spec.

    Parameters
    ----------
    spec : cpgdesign.design.spec.parse.Spec
        Needs ``[plant]`` (1-DOF), ``[target]``, ``[human]`` and ``[rio]`` with ``mu``.
    h : array_like
    **kwargs
        Passed to :func:`rio_sweep` (``steps``, ``compile``, ``processes``, ``progress``).

    Raises
    ------
    SpecError
        A table is missing, the plant is not 1-DOF, ``mu`` is missing, or the closed loop is
        too fast for the RK4 steps (:func:`check_rate`).

    Notes
    -----
    A target phase only shifts time: the multipliers do not depend on it.
    """
    from cpgdesign.design.errors import SpecError

    spec.require("plant", "target", "human", "rio", hint="rio sweep")
    spec.require_single_dof("rio sweep")
    if spec.rio.mu is None:
        raise SpecError(f"{spec.source}: [rio]: mu is needed for a sweep in h")
    check_rate(spec, spec.rio.mu, kwargs.get("steps", DEFAULT_STEPS), "an h sweep")
    return rio_sweep(h, mu=spec.rio.mu, varpi=spec.rio.varpi, a=spec.target.a, omega=spec.target.omega,
                     m=spec.plant.m, d=spec.plant.d, k=spec.plant.k, alpha=spec.human.alpha,
                     beta=spec.human.beta, delta=spec.rio.delta, **kwargs)

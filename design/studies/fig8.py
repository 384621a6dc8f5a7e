"""The paper's Fig. 8 study (virtual loads with and without the RIO), in the fixed-human model.

Paper Sec. III-C2 ("Virtual load experiments"): a person moves a virtual load ``(m, d, k)``,
``m`` in {2, 5}, ``d`` in {5, 10, 15, 18}, ``k = 0``, along
``z_d = (pi/3) sin(2 pi t / 9)`` (22), with and without the RIO designed for
``delta = 10, varpi = 10, mu = 1.001, h = 0.1``.  Fig. 8 compares the person's average effort
and average tracking error with and without the RIO.  This module repeats the study with the
person replaced by the human model (6) in the form (2.4), two per load:

``tableI``
    the mixed model (18) with the ``alpha, beta`` the paper identified for that load without
    the RIO (Table I, :data:`TABLE_I`);
``alpha0``
    the paper's best case ``alpha = 0`` ("the human achieves the desired oscillation using
    small effort (alpha = 0) with stability (17)", Sec. III-C2) with Table I's ``beta``.

Per row (:class:`Fig8Row`): conditions (16) and (17), ``floquet_max`` of the closed loop (14)
(batched with :func:`cpgdesign.design.rio.robust.floquet_batch`), ``alpha_star`` (the largest
``alpha`` at which the loop is Floquet-stable, by bisection to :data:`ALPHA_STAR_TOL`), and the
paper's average effort and average error with and without the RIO from simulated 60-s episodes
(:func:`simulate_episode`).

The RIO's gain ``g`` is (11a) with the orbit's computed ``kappa``
(:meth:`~cpgdesign.design.analysis.orbit.RIOOrbit.gain`): 248.81, as every design of the toolkit
takes it.  The paper quotes "q = 225" for the same parameters: not (11a) with any attainable
``kappa`` (it would need ``kappa = 1.106``, and ``kappa <= 1`` for ``psi = tanh``).
The orbit ``x_d`` of (10) depends on ``h, mu, varpi`` and ``z_d`` only, so one orbit and one
``g`` serve all 16 rows.

The episodes (the paper's definitions, Sec. III-C2)
    The loop is the plant ``m z'' + d z' + k z = v + u`` with the human (6) in the form (2.4),
    ``v = gamma + alpha z' + beta z``, its feedforward ``gamma = v_o - u_d - alpha z_d' - beta z_d``
    from :func:`cpgdesign.design.models.feedforward.rio_feedforward` (``v_o`` the force of (3),
    ``u_d`` the RIO's output on the design orbit), so that ``z = z_d`` is a solution.  With the
    RIO on, ``u`` is the RIO (7); off, ``u = 0`` and the feedforward has no ``u_d``
    (``rio_feedforward`` with ``g = 0``).  An episode starts at rest, ``z(0) = z'(0) = 0``
    (``z(0) = z_d(0)``, the start of Table II) with the RIO's state at 0 (switched on with the
    motion), and runs :data:`EPISODE` s, integrated by the toolkit's RK4 step
    (:func:`cpgdesign.design.analysis.integrate.rk4_step`, :data:`SUBSTEPS` steps per
    :data:`SAMPLE` s sample, CasADi ``mapaccum``).  It is sampled every :data:`SAMPLE` s and the
    first and last :data:`TRIM` s are dropped (the paper's interpolation; 581 samples, "slightly
    less than 600").  On the samples ``t_k``:

    * average error ``sum |z(t_k) - z_d(t_k)|^2 / sum |z_d(t_k)|^2``;
    * average effort with the RIO ``sum |v(t_k)|^2 / n``;
    * average effort without the RIO, as the paper defines it, "the amount of force squared for
      virtual damping compensation" ``(1/T) int |d z_d'|^2 dt``, here on the same samples,
      ``sum |d z_d'(t_k)|^2 / n`` (``effort_off``); the model human's own force without the RIO,
      ``sum |v(t_k)|^2 / n`` with ``u = 0`` (it includes the inertial force ``m z_d''``), is
      :attr:`Fig8Row.effort_off_model`.

    The values with the RIO are given where the loop with the RIO is stable
    (``floquet_max < 1``), those without it where the loop without it is (condition (16): it is
    ``m e'' + (d - alpha) e' + (k - beta) e = 0`` in the error ``e = z - z_d``); elsewhere None
    (empty in ``fig8.csv``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.conditions import condition_16, condition_17
from cpgdesign.design.analysis.integrate import rk4_step
from cpgdesign.design.analysis.orbit import DEFAULT_STEPS, RIOOrbit, rio_orbit
from cpgdesign.design.analysis.response import TimeResponse
from cpgdesign.design.models.feedforward import rio_feedforward
from cpgdesign.design.models.rio import closed_loop_function

__all__ = ["COLUMNS", "MASSES", "DAMPINGS", "TABLE_I", "HUMANS", "RIO_PARAMETERS", "AMPLITUDE", "OMEGA",
           "STIFFNESS", "EPISODE", "SAMPLE", "TRIM", "SUBSTEPS", "ALPHA_STAR_TOL", "Episode", "Fig8Row", "Fig8Study",
           "simulate_episode", "episode_metrics", "alpha_star_batch", "paper_fig8"]

#: ``fig8.csv`` columns, in this order (docs/commands.md#study).
COLUMNS = ("m", "d", "human", "alpha", "beta", "eq16", "eq17", "floquet_max", "alpha_star", "effort_on",
           "effort_off", "error_on", "error_off")

#: The virtual loads (paper Sec. III-B2 and III-C2: "we fixed k = 0 and varied m and d"; Table I's columns).
MASSES = (2.0, 5.0)
DAMPINGS = (5.0, 10.0, 15.0, 18.0)
STIFFNESS = 0.0

#: Table I of the paper ("Human Control Model Parameter"), rows "Mixed Model" alpha and beta,
#: identified by (19) with k_hat = 0 for each (m, d), without the RIO: {(m, d): (alpha, beta)}.
TABLE_I = {
    (2.0, 5.0): (4.72, -4.02),    # Table I, m = 2, d = 5
    (2.0, 10.0): (8.52, -1.02),   # Table I, m = 2, d = 10
    (2.0, 15.0): (14.72, -4.84),  # Table I, m = 2, d = 15
    (2.0, 18.0): (17.89, -3.87),  # Table I, m = 2, d = 18
    (5.0, 5.0): (3.95, -7.81),    # Table I, m = 5, d = 5
    (5.0, 10.0): (7.20, -7.58),   # Table I, m = 5, d = 10
    (5.0, 15.0): (14.19, -7.21),  # Table I, m = 5, d = 15
    (5.0, 18.0): (16.69, -6.54),  # Table I, m = 5, d = 18
}

#: The two humans per load: Table I's mixed model, and the paper's best case alpha = 0 (same beta).
HUMANS = ("tableI", "alpha0")

#: The RIO of the virtual-load experiments (paper Sec. III-C2: "delta = 10 ... h = 0.1, mu = 1.001,
#: varpi = 10"); g is (11a) with the orbit's kappa, not the paper's quoted 225.
RIO_PARAMETERS = {"delta": 10.0, "varpi": 10.0, "mu": 1.001, "h": 0.1}

#: z_d = AMPLITUDE sin(OMEGA t), the paper's (22): (pi/3) sin(2 pi t / 9).
AMPLITUDE = math.pi / 3
OMEGA = 2 * math.pi / 9

#: Episode length, sample time and the trimmed ends, in seconds (paper Sec. III-C2).
EPISODE = 60.0
SAMPLE = 0.1
TRIM = 1.0

#: RK4 steps per sample (0.01 s; the loop's fastest mode, the RIO's at about varpi = 10 rad/s, is
#: resolved by RK4 far below the metrics' digits: halving the step changes them by < 1e-8 relative, measured).
SUBSTEPS = 10

#: Width of the final bisection bracket of alpha_star (absolute, in the units of alpha).
ALPHA_STAR_TOL = 1e-6


# ----------------------------------------------------------------------------- episodes
@dataclass
class Episode(TimeResponse):
    """One simulated episode, sampled every :data:`SAMPLE` s (all of it, ends included).

    Attributes
    ----------
    t : ndarray (N,)
    z, zdot, z_d : ndarray (N,)
        Position, velocity and target.
    v, u : ndarray (N,)
        The human's force (2.4) and the RIO's (0 with the RIO off).
    """

    z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    zdot: np.ndarray = field(default_factory=lambda: np.zeros(0))
    z_d: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def signal_names(self) -> tuple[str, ...]:
        return ("z", "zdot", "z_d", "v", "u")


def _params(orbit: RIOOrbit, g: float) -> dict:
    return {"g": float(g), "h": orbit.h, "mu": orbit.mu, "varpi": orbit.varpi}


def _episode_function(ff, orbit: RIOOrbit, g: float, m: float, d: float, k: float, alpha: float, beta: float,
                      samples: int, sample: float, substeps: int) -> ca.Function:
    """``(x0, t0) -> (X, t)``: the loop (13) with the feedforward ``ff`` (2.4), RK4 over each of ``samples``."""
    cl = closed_loop_function()
    t0 = ca.SX.sym("t0")
    x = ca.SX.sym("x", 6)

    def f(t, xx):
        return cl(xx, ff(t)[2], m, d, k, alpha, beta, g, orbit.h, orbit.mu, orbit.varpi)

    dt = sample / substeps
    xx = x
    for i in range(substeps):
        xx = rk4_step(f, t0 + i * dt, xx, dt)
    one = ca.Function("fig8_sample", [x, t0], [xx, t0 + sample])
    return one.mapaccum("fig8_episode", samples, [0, 1], [0, 1])


def simulate_episode(orbit: RIOOrbit, g: float, m: float, d: float, k: float, alpha: float, beta: float, *,
                     rio_on: bool = True, duration: float = EPISODE, sample: float = SAMPLE,
                     substeps: int = SUBSTEPS) -> Episode:
    """One episode of the loop plant (1) + human (2.4) (+ RIO (7)) from rest (module notes).

    Parameters
    ----------
    orbit : RIOOrbit
        The design orbit ``x_d`` of (10) (its ``a, omega`` are ``z_d``'s).
    g : float
        RIO gain (ignored with ``rio_on=False``: then ``u = 0`` and the feedforward has no ``u_d``).
    m, d, k : float
        Plant (1).
    alpha, beta : float
        Human feedback gains (6).
    rio_on : bool
    duration, sample : float
        Episode length and sample time (s).
    substeps : int
        RK4 steps per sample.

    Returns
    -------
    Episode
        Samples at ``0, sample, ..., duration``.
    """
    gg = float(g) if rio_on else 0.0
    samples = int(round(duration / sample))
    ff = rio_feedforward(_params(orbit, gg), m, d, k, alpha, beta, orbit.a, orbit.omega, steps=orbit.steps)
    F = _episode_function(ff, orbit, gg, float(m), float(d), float(k), float(alpha), float(beta), samples,
                          float(sample), int(substeps))
    X, _ = F(np.zeros(6), 0.0)
    X = np.hstack([np.zeros((6, 1)), np.asarray(X, dtype=float)])
    t = np.arange(samples + 1) * sample
    zd, _zdd, gamma, _vo, _ud = ff(t)
    v = gamma + alpha * X[1] + beta * X[0]
    u = gg * (np.tanh(X[4]) - np.tanh(X[5])) if rio_on else np.zeros_like(t)
    return Episode(t=t, z=X[0], zdot=X[1], z_d=np.asarray(zd, dtype=float), v=np.asarray(v, dtype=float), u=u)


def episode_metrics(ep: Episode, d: float, omega: float, amplitude: float, trim: float = TRIM) -> dict:
    """The paper's average effort and error on an episode's samples without the first and last ``trim`` s.

    Returns
    -------
    dict
        ``effort`` (``sum v^2 / n``), ``error`` (``sum (z - z_d)^2 / sum z_d^2``), ``damping_effort``
        (``sum (d z_d')^2 / n``, the paper's effort without the RIO), ``n`` (samples),
        ``finite`` (the episode stayed finite).
    """
    sel = ep.window(trim, float(ep.t[-1]) - trim)
    z, zd, v = ep.z[sel], ep.z_d[sel], ep.v[sel]
    zd_dot = amplitude * omega * np.cos(omega * ep.t[sel])
    finite = bool(np.all(np.isfinite(z)) and np.all(np.isfinite(v)))
    return {"effort": float(np.mean(v**2)), "error": float(np.sum((z - zd) ** 2) / np.sum(zd**2)),
            "damping_effort": float(np.mean((d * zd_dot) ** 2)), "n": int(np.count_nonzero(sel)), "finite": finite}


# ----------------------------------------------------------------------------- Floquet
def _batch_design(orbit: RIOOrbit, g: float, m: float, d: float, k: float, alpha: float, beta: float):
    """The attributes of a 1-DOF RIO design that :func:`~cpgdesign.design.rio.robust.floquet_batch` reads."""
    return SimpleNamespace(params=SimpleNamespace(g=g, h=orbit.h, mu=orbit.mu, varpi=orbit.varpi,
                                                  delta=RIO_PARAMETERS["delta"]),
                           target=SimpleNamespace(amplitude=orbit.a, omega=orbit.omega),
                           orbit=SimpleNamespace(steps=orbit.steps),
                           human=SimpleNamespace(alpha=alpha, beta=beta), plant=SimpleNamespace(m=m, d=d, k=k))


def _floquet(orbit, g, cols: dict) -> np.ndarray:
    from cpgdesign.design.rio.robust import floquet_batch

    base = _batch_design(orbit, g, MASSES[0], DAMPINGS[0], STIFFNESS, 0.0, 0.0)
    return floquet_batch(base, cols, {float(orbit.omega): orbit})


def alpha_star_batch(orbit: RIOOrbit, g: float, m, d, k, beta, tol: float = ALPHA_STAR_TOL) -> np.ndarray:
    """The largest ``alpha`` with ``floquet_max < 1`` per ``(m, d, k, beta)``, by bisection (batched).

    The stable ``alpha`` lie below a boundary near (17)'s ``alpha = d - delta ratio``
    (``ratio = (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2)``, ``omega_n^2 = (k - beta)/m``) and
    (16)'s ``alpha = d``.  The bracket: the unstable end starts at ``d`` (condition (16) fails
    there: ``d - alpha = 0``) and must be unstable; the stable end starts at ``d - 2 delta`` and
    moves down by doubling steps (at most 12) until it is stable.  Then bisection until the
    bracket is narrower than ``tol``; the stable end is returned.

    Parameters
    ----------
    orbit : RIOOrbit
    g : float
    m, d, k, beta : array_like
        One entry per row.
    tol : float

    Returns
    -------
    ndarray
        ``alpha_star`` per row (nan where no stable ``alpha`` was found or ``alpha = d`` is stable).
    """
    m, d, k, beta = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (m, d, k, beta))
    n = max(v.size for v in (m, d, k, beta))
    m, d, k, beta = (np.broadcast_to(v, (n,)).copy() for v in (m, d, k, beta))
    delta = RIO_PARAMETERS["delta"]

    def stable(alpha):
        return _floquet(orbit, g, {"m": m, "d": d, "k": k, "beta": beta, "alpha": alpha}) < 1

    hi = d.copy()
    ok_hi = ~stable(hi)
    lo = d - 2 * delta
    step = 2 * delta
    ok_lo = stable(lo)
    for _ in range(12):
        if ok_lo.all():
            break
        step = 2 * step
        lo = np.where(ok_lo, lo, lo - step)
        ok_lo = stable(lo)
    valid = ok_lo & ok_hi
    while np.any(valid & (hi - lo > tol)):
        mid = 0.5 * (lo + hi)
        s = stable(mid)
        lo = np.where(valid & s, mid, lo)
        hi = np.where(valid & ~s, mid, hi)
    return np.where(valid, lo, np.nan)


# ----------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class Fig8Row:
    """One load and one human of the study (module notes; ``fig8.csv`` is :data:`COLUMNS`).

    Attributes
    ----------
    m, d, k : float
    human : str
        ``tableI`` or ``alpha0``.
    alpha, beta : float
    eq16, eq17 : bool
        Conditions (16) and (17) (``r = (d - alpha)/delta``, ``omega_n^2 = (k - beta)/m``).
    floquet_max : float
        Largest multiplier modulus of (14).
    alpha_star : float or None
        Largest ``alpha`` with ``floquet_max < 1`` for this load and ``beta``.
    effort_on, effort_off, error_on, error_off : float or None
        The paper's metrics with and without the RIO (None where that loop is unstable).
    effort_off_model : float or None
        The model human's own ``sum v^2 / n`` without the RIO (inertial force included).
    stable_on, stable_off : bool
        ``floquet_max < 1``; (16) (the loop without the RIO).
    alpha_17 : float
        (17)'s boundary in ``alpha``: ``d - delta ratio``.
    """

    m: float
    d: float
    k: float
    human: str
    alpha: float
    beta: float
    eq16: bool
    eq17: bool
    floquet_max: float
    alpha_star: float | None
    effort_on: float | None
    effort_off: float | None
    error_on: float | None
    error_off: float | None
    effort_off_model: float | None
    stable_on: bool
    stable_off: bool
    alpha_17: float

    def csv_values(self) -> list:
        """The :data:`COLUMNS` values (``eq16``/``eq17`` as 0/1, None as empty)."""
        vals = []
        for c in COLUMNS:
            v = getattr(self, c)
            if isinstance(v, bool):
                vals.append(int(v))
            elif v is None or (isinstance(v, float) and not math.isfinite(v)):
                vals.append("")
            elif isinstance(v, float):
                vals.append(repr(v))
            else:
                vals.append(v)
        return vals


@dataclass(frozen=True)
class Fig8Study:
    """The paper's Fig. 8 study (module notes).

    Attributes
    ----------
    rows : tuple of Fig8Row
        16 rows: m in :data:`MASSES`, d in :data:`DAMPINGS`, human in :data:`HUMANS`.
    g, kappa, zeta : float
        The RIO gain (11a) and the orbit's ``kappa``, ``zeta = 1 - mu kappa``.
    rio : dict
        ``delta, varpi, mu, h``.
    steps : int
        RK4 steps per period of the orbit and the monodromies.
    samples : int
        Samples per episode after the trim (``n``).
    timings : dict
    """

    rows: tuple
    g: float
    kappa: float
    zeta: float
    rio: dict
    steps: int
    samples: int
    timings: dict = field(default_factory=dict)


def _ratio_17(omega_d, omega_n_sq, varpi):
    den = omega_n_sq - varpi**2
    return (omega_d**2 - varpi**2) / den if den != 0 else math.nan


def paper_fig8(steps: int = DEFAULT_STEPS, simulate: bool = True) -> Fig8Study:
    """The 16 rows of the Fig. 8 study (module notes).

    Parameters
    ----------
    steps : int
        RK4 steps per period of the orbit and the monodromies.
    simulate : bool
        Run the episodes (False: effort and error are None, for a quick look at the verdicts).

    Returns
    -------
    Fig8Study
    """
    timings = {}
    tic = time.perf_counter()
    p = RIO_PARAMETERS
    orbit = rio_orbit(p["h"], p["mu"], p["varpi"], AMPLITUDE, OMEGA, steps=steps)
    g = orbit.gain(p["delta"])
    timings["orbit"] = time.perf_counter() - tic
    tic = time.perf_counter()
    spec = [(m, d, h, (TABLE_I[(m, d)][0] if h == "tableI" else 0.0), TABLE_I[(m, d)][1])
            for m in MASSES for d in DAMPINGS for h in HUMANS]
    cols = {"m": np.array([s[0] for s in spec]), "d": np.array([s[1] for s in spec]),
            "k": np.full(len(spec), STIFFNESS), "alpha": np.array([s[3] for s in spec]),
            "beta": np.array([s[4] for s in spec])}
    fm = _floquet(orbit, g, cols)
    astar = alpha_star_batch(orbit, g, cols["m"], cols["d"], cols["k"], cols["beta"])
    timings["floquet"] = time.perf_counter() - tic
    tic = time.perf_counter()
    rows, n_samples = [], 0
    for i, (m, d, human, alpha, beta) in enumerate(spec):
        k = STIFFNESS
        d_alpha, k_beta = (d - alpha) / m, (k - beta) / m
        eq16 = condition_16(d_alpha, k_beta)
        eq17 = condition_17(OMEGA, k_beta, p["varpi"], (d - alpha) / p["delta"])
        stable_on = bool(np.isfinite(fm[i]) and fm[i] < 1)
        stable_off = bool(eq16)
        on = off = None
        if simulate and stable_on:
            on = episode_metrics(simulate_episode(orbit, g, m, d, k, alpha, beta, rio_on=True), d, OMEGA, AMPLITUDE)
            n_samples = on["n"]
        if simulate and stable_off:
            off = episode_metrics(simulate_episode(orbit, g, m, d, k, alpha, beta, rio_on=False), d, OMEGA,
                                  AMPLITUDE)
            n_samples = off["n"]
        rows.append(Fig8Row(
            m=m, d=d, k=k, human=human, alpha=alpha, beta=beta, eq16=bool(eq16), eq17=bool(eq17),
            floquet_max=float(fm[i]), alpha_star=None if not np.isfinite(astar[i]) else float(astar[i]),
            effort_on=on["effort"] if on else None, effort_off=off["damping_effort"] if off else None,
            error_on=on["error"] if on else None, error_off=off["error"] if off else None,
            effort_off_model=off["effort"] if off else None, stable_on=stable_on, stable_off=stable_off,
            alpha_17=float(d - p["delta"] * _ratio_17(OMEGA, k_beta, p["varpi"]))))
    timings["episodes"] = time.perf_counter() - tic
    return Fig8Study(rows=tuple(rows), g=float(g), kappa=float(orbit.kappa), zeta=float(orbit.zeta), rio=dict(p),
                     steps=int(steps), samples=int(n_samples), timings=timings)

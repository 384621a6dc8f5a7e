"""The rules of the Theorem 2 procedure for the values a 1-DOF spec leaves open: ``mu`` and ``h``.

:func:`~cpgdesign.design.rio.design.design_rio` applies them (:func:`_mu_choice`, :func:`_h_choice`);
the settings are :class:`DesignOptions`.  All public names here are importable from
:mod:`cpgdesign.design.rio.design` as well.

Rules for the parameters the spec leaves open
---------------------------------------------
``mu`` (:func:`pick_mu`)
    ``mu - 1 = min(epsilon / 6, 0.01)``, rounded down to one significant digit.
    Since ``kappa <= 1`` (``psi = tanh``), ``zeta = 1 - mu kappa >= 1 - mu``: the
    rule keeps at least 5/6 of the interval as margin below any reachable zeta.
    The cap 0.01 is the thesis's own choice (``epsilon = 0.06 -> mu = 1.01``);
    Theorem 1 needs ``mu - 1`` small (its phase error at small ``h`` is about
    ``2 varpi (mu - 1) omega / |varpi^2 - omega^2|``).
``h`` (:func:`pick_h`)
    Candidates: a log grid on which the linear (Lemma 2) amplitude of ``x_d``,
    ``h a |b_mu(j omega)|``, runs from 1e-3 (deep in the linear range of
    ``tanh``) to 3 (deep saturation).  Admissible: closed-loop ``tau(h) < 1 - tol``
    and ``zeta(h)`` inside the Hurwitz interval of (27).  Chosen: the admissible
    ``h`` with the smallest Theorem 1 error ``|U_1 / (delta a omega) - 1|`` (first
    harmonic of ``u_d`` against ``delta z_d'``), rounded to two significant digits.
    This is what the thesis aims at when it picks ``h`` where ``zeta`` is nearly 0
    "to ensure proper damping compensation through (2.11b)", measured directly:
    ``zeta = 0`` removes the phase error of (12) but not the amplitude error of
    the saturating ``psi``.  Note that the averaged forced RIO has damping ratio
    ``zeta`` (``s^2 + 2 varpi zeta s + varpi^2``), so ``zeta(h) = 0`` is also where
    ``x_d`` of (10) alone changes stability (the thesis's threshold ``h ~ 0.05``):
    the chosen ``h`` tends to lie near it, which matters for (10) alone, not for the
    closed loop.  Fallbacks: no admissible point -> the stable point (``tau < 1 - tol``)
    with the smallest Theorem 1 error -> the point with the smallest ``tau``
    (then the design is not verified).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from cpgdesign.design.analysis.orbit import DEFAULT_STEPS, RIOOrbit, rio_orbit
from cpgdesign.design.analysis.zeta import ZetaScan
from cpgdesign.design.errors import NumericalError
from cpgdesign.design.rio.sweep import RIOSweep, sweep_from_spec
from cpgdesign.design.spec.parse import Spec

__all__ = [
    "DesignOptions",
    "HChoice",
    "FORCED_H_COST",
    "pick_mu",
    "h_candidates",
    "theorem1_error",
    "pick_h",
]

#: A forced-stable ``h`` (``x_d`` of (10) alone stable) is preferred by :func:`pick_h` when its Theorem 1 error is
#: at most this above the smallest admissible one.
FORCED_H_COST = 0.02


@dataclass(frozen=True)
class DesignOptions:
    """Settings of the design procedure (the defaults are the documented rules).

    Attributes
    ----------
    mu_fraction, mu_cap : float
        ``mu - 1 = min(mu_fraction * epsilon, mu_cap)`` (then rounded down to one digit).
    amplitude_range : tuple of float
        Range of the linear ``x_d`` amplitude ``h a |b_mu(j omega)|`` the ``h`` candidates span.
    n_h : int
        Number of ``h`` candidates (log-spaced).
    h_digits : int
        Significant digits of a picked ``h``.
    steps : int
        RK4 steps per period of the orbit and the monodromy.
    floquet_floor : float
        Smallest tolerance of the Floquet condition (rounding level of the eigenvalues).
    """

    mu_fraction: float = 1.0 / 6.0
    mu_cap: float = 0.01
    amplitude_range: tuple = (1e-3, 3.0)
    n_h: int = 41
    h_digits: int = 2
    steps: int = DEFAULT_STEPS
    floquet_floor: float = 1e-9

    def __post_init__(self):
        if not (0 < self.mu_fraction < 1 and self.mu_cap > 0):
            raise ValueError("DesignOptions: need 0 < mu_fraction < 1 and mu_cap > 0")
        lo, hi = self.amplitude_range
        if not (0 < lo < hi) or self.n_h < 2 or self.steps < 8 or self.h_digits < 1:
            raise ValueError("DesignOptions: need 0 < amplitude_range[0] < amplitude_range[1], n_h >= 2, "
                             "steps >= 8, h_digits >= 1")


def _round_sig(x: float, digits: int) -> float:
    if x == 0 or not math.isfinite(x):
        return x
    return float(f"{x:.{digits - 1}e}")


def pick_mu(epsilon: float, options: DesignOptions = DesignOptions()) -> tuple[float, str]:
    """``mu`` inside ``(1, 1 + epsilon)`` by the module's rule.

    Parameters
    ----------
    epsilon : float
        Half-width of the Hurwitz interval of (27) on the ``zeta < 0`` side (0: none).
    options : DesignOptions

    Returns
    -------
    mu : float
    why : str
        The rule as applied (for design.json and report.md).
    """
    if not epsilon > 0:
        mu = 1.0 + options.mu_cap
        return mu, (f"(27) is not Hurwitz at zeta = 0, so no mu in (1, 1 + epsilon) exists; mu = 1 + {options.mu_cap:g} "
                    "(the cap of the rule) only to compute what can be computed")
    raw = min(options.mu_fraction * epsilon, options.mu_cap)
    exp = math.floor(math.log10(raw))
    step = 10.0**exp
    excess = math.floor(raw / step * (1 + 1e-12)) * step
    mu = float(f"{1.0 + excess:.12g}")
    return mu, (f"mu - 1 = min(epsilon/6, {options.mu_cap:g}) = {raw:.4g} rounded down to one digit = {excess:g}, "
                f"so mu = {mu:g} (epsilon = {epsilon:.4g}; zeta >= 1 - mu keeps >= 5/6 of the interval as margin)")


def _linear_gain(mu: float, varpi: float, omega: float) -> float:
    s = 1j * omega
    b = 2 * varpi * s / (s + varpi) ** 2
    return float(abs(b / (1 - mu * b)))


def h_candidates(mu: float, varpi: float, a: float, omega: float,
                 options: DesignOptions = DesignOptions(), sign: float = 1.0) -> np.ndarray:
    """Log grid of ``h`` on which Lemma 2's linear amplitude ``h a |b_mu(j omega)|`` spans ``amplitude_range``."""
    scale = a * _linear_gain(mu, varpi, omega)
    lo, hi = options.amplitude_range
    return math.copysign(1.0, sign) * np.geomspace(lo / scale, hi / scale, options.n_h)


def theorem1_error(orbit: RIOOrbit, delta: float) -> tuple[float, float, float]:
    """Theorem 1's approximation ``u_d ~ delta z_d'`` on an orbit, with ``g`` from (11a).

    Returns
    -------
    amplitude_ratio, phase, error : float
        ``|U_1| / (delta a omega)``, the phase of ``U_1`` against ``delta z_d'`` (rad),
        and ``|U_1 / (delta a omega) - 1|`` (both in one number).
    """
    ratio, phase = orbit.damping_compensation(delta)
    return ratio, phase, float(abs(ratio * np.exp(1j * phase) - 1))


@dataclass
class HChoice:
    """The ``h`` sweep of the design procedure and the choice made on it.

    Attributes
    ----------
    sweep : RIOSweep
        ``tau(h)``, ``zeta(h)``, ``g(h)``, forced multipliers at the candidates.
    theorem1 : ndarray
        Theorem 1 error at each candidate (NaN where no orbit was found).
    admissible : ndarray of bool
        ``tau < 1 - tol`` and ``zeta`` inside the Hurwitz interval.
    h : float
        The chosen (or the spec's) ``h``.
    source : str
        ``"spec"`` or ``"picked"``.
    why : str
    """

    sweep: RIOSweep
    theorem1: np.ndarray
    admissible: np.ndarray
    h: float
    source: str
    why: str


def _inside(interval, zeta) -> np.ndarray:
    zeta = np.asarray(zeta, dtype=float)
    if interval is None:
        return np.zeros(zeta.shape, dtype=bool)
    return (interval[0] < zeta) & (zeta < interval[1])


def pick_h(sweep: RIOSweep, theorem1: np.ndarray, interval, tol: float, digits: int = 2,
           limit: float = 1.0) -> tuple[float, np.ndarray, str]:
    """Choose ``h`` on a sweep by the module's rule.

    Parameters
    ----------
    sweep : RIOSweep
    theorem1 : ndarray
        Theorem 1 error at each point.
    interval : tuple or None
        Hurwitz interval of (27).
    tol : float
        Tolerance of the Floquet condition.
    digits : int
        Significant digits of the result.
    limit : float
        ``tau(h) + tol`` must stay below it (``1 - floquet_margin``).

    Returns
    -------
    h : float
    admissible : ndarray of bool
    why : str
    """
    found = np.isfinite(sweep.floquet_max) & np.isfinite(theorem1)
    if not found.any():
        raise NumericalError("rio design: no periodic solution x_d of (10) was found at any h of the sweep; "
                             "give [rio].h in the spec or try another mu")
    stable = found & (sweep.floquet_max < limit - tol)
    admissible = stable & _inside(interval, sweep.zeta)
    err = np.where(found, theorem1, np.inf)
    forced = admissible & np.isfinite(sweep.forced_floquet_max) & (sweep.forced_floquet_max < 1)
    if forced.any() and admissible.any():  # preferred only where it costs little Theorem 1 accuracy
        forced &= err <= np.min(np.where(admissible, err, np.inf)) + FORCED_H_COST
    if forced.any():
        i = int(np.argmin(np.where(forced, err, np.inf)))
        rule = (f"smallest Theorem 1 error |U1/(delta a omega) - 1| among the h with tau(h) < {limit:g} - tol, "
                "zeta(h) inside the Hurwitz interval of (27) and x_d of (10) alone stable (forced multiplier < 1: "
                "the controller driven by z before switch-on or on a bench converges to the orbit)")
    elif admissible.any():
        i = int(np.argmin(np.where(admissible, err, np.inf)))
        rule = (f"smallest Theorem 1 error |U1/(delta a omega) - 1| among the h with tau(h) < {limit:g} - tol and "
                "zeta(h) inside the Hurwitz interval of (27) (none of them has x_d of (10) alone stable)")
    elif stable.any():
        i = int(np.argmin(np.where(stable, err, np.inf)))
        rule = ("no h had zeta(h) inside the Hurwitz interval and tau(h) < 1 - tol; smallest Theorem 1 error "
                "among the h with tau(h) < 1 - tol")
    else:
        i = int(np.argmin(np.where(found, sweep.floquet_max, np.inf)))
        rule = "no h of the sweep had tau(h) < 1 - tol; the h with the smallest tau(h) (the design cannot verify)"
    h = _round_sig(float(sweep.h[i]), digits)
    n = sweep.h.size
    why = (f"{rule}: sweep point h = {sweep.h[i]:.4g} (error {theorem1[i]:.3g}, tau {sweep.floquet_max[i]:.4g}, "
           f"zeta {sweep.zeta[i]:.3g}) of {n} log-spaced candidates {sweep.h[0]:.3g}..{sweep.h[-1]:.3g}, "
           f"rounded to {digits} significant digits: h = {h:g}")
    return h, admissible, why


def _h_sweep(spec: Spec, mu: float, options: DesignOptions, h_given: float | None) -> RIOSweep:
    sign = 1.0 if h_given is None else h_given
    h = h_candidates(mu, spec.rio.varpi, spec.target.a, spec.target.omega, options, sign)
    if h[0] < 0:
        h = h[::-1]
    spec_mu = dataclasses.replace(spec, rio=dataclasses.replace(spec.rio, mu=mu))
    return sweep_from_spec(spec_mu, h, steps=options.steps, progress=False)


def _theorem1_on_sweep(sweep: RIOSweep, spec: Spec, mu: float, steps: int) -> np.ndarray:
    out = np.full(sweep.h.size, np.nan)
    for i, h in enumerate(sweep.h):
        if not np.isfinite(sweep.floquet_max[i]):
            continue
        try:
            orb = rio_orbit(float(h), mu, spec.rio.varpi, spec.target.a, spec.target.omega, steps=steps,
                            x0=sweep.x0[i])
        except NumericalError:
            continue
        out[i] = theorem1_error(orb, spec.rio.delta)[2]
    return out


def _mu_choice(spec: Spec, scan: ZetaScan, options: DesignOptions) -> tuple[float, dict]:
    """``mu`` (the spec's, else :func:`pick_mu`) and its design.json ``choices.mu`` record."""
    if spec.rio.mu is not None:
        mu = spec.rio.mu
        if scan.interval is None:
            where = "no (1, 1 + epsilon) exists: (27) is not Hurwitz at zeta = 0"
        else:
            inside = 1 < mu < 1 + scan.epsilon
            where = f"{'inside' if inside else 'OUTSIDE'} (1, 1 + epsilon) = (1, {1 + scan.epsilon:.4g})"
        return mu, {"value": mu, "source": "spec", "why": f"given in the spec ({where})"}
    mu, why = pick_mu(scan.epsilon, options)
    return mu, {"value": mu, "source": "picked", "why": why}


def _h_choice(spec: Spec, scan: ZetaScan, mu: float, margin: float, options: DesignOptions) -> HChoice:
    """The ``h`` sweep at ``mu``, Theorem 1's error on it, and ``h``: the spec's, else :func:`pick_h`."""
    sweep = _h_sweep(spec, mu, options, spec.rio.h)
    t1 = _theorem1_on_sweep(sweep, spec, mu, options.steps)
    # The sweep's Floquet tolerance: the accuracy floor (the chosen point gets its own estimate below).
    h_tol = options.floquet_floor
    if spec.rio.h is not None:
        h = spec.rio.h
        stable = np.isfinite(sweep.floquet_max) & (sweep.floquet_max < 1 - margin - h_tol)
        admissible = stable & _inside(scan.interval, sweep.zeta)
        return HChoice(sweep, t1, admissible, h, "spec", "given in the spec")
    h, admissible, why = pick_h(sweep, t1, scan.interval, h_tol, options.h_digits, limit=1 - margin)
    return HChoice(sweep, t1, admissible, h, "picked", why)

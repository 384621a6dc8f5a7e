"""The periodic solution of the full n-DOF RIO closed loop and its simulation (thesis 2.28, Theorem 3).

Along ``z_d`` the controller's state is the stack of the modes' forced RIOs (2.28), each
driven by its modal target with its phase: :func:`multi_orbit` finds it by Newton shooting
(:func:`~cpgdesign.design.analysis.orbit.periodic_orbit`) and lifts it to the full
closed-loop state ``(z_d, z_d', xc_d)`` with the output ``u_d = M E u_m``.
:func:`simulate_multi` integrates the nonlinear full loop (CVODES) with the open-loop human
``v(t) = v_o(t) - u_d(t)`` from a perturbed point of that solution.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.response import TimeResponse
from cpgdesign.design.analysis.orbit import PeriodicOrbit, RIOOrbit, ode_system, periodic_orbit, psi_function
from cpgdesign.design.models.rio import L_VECTOR, rio_scalar_function
from cpgdesign.design.models.rio_modal import closed_loop_multi_function
from cpgdesign.design.rio.modal.modes import ModalTarget, mode_arrays

if TYPE_CHECKING:
    from cpgdesign.design.rio.modal.procedure import RIOMultiDesign

__all__ = [
    "MultiOrbit",
    "multi_orbit",
    "forced_stack",
    "target_expressions",
    "Simulation",
    "simulate_multi",
]


# --------------------------------------------------------------------------- periodic solution


@dataclass
class MultiOrbit:
    """The periodic solution ``(z_d, x_d)`` of the full closed loop.

    Attributes
    ----------
    orbit : PeriodicOrbit
        Stacked forced RIOs ``(p_i, pdot_i)`` of (2.28), each driven by its
        modal target with its phase (found by Newton shooting).
    t : ndarray
        Grid over one period.
    x : ndarray, shape (steps + 1, 6n)
        Full closed-loop state ``(z_d, z_d', xc_d)`` on the grid.
    u_modal : ndarray, shape (steps + 1, n)
        ``u_m,i = 2 g_i psi(x_d,i)``.
    u : ndarray, shape (steps + 1, n)
        Physical ``u_d = M E u_m``.
    """

    orbit: PeriodicOrbit
    t: np.ndarray
    x: np.ndarray
    u_modal: np.ndarray
    u: np.ndarray


def forced_stack(modes, target: ModalTarget) -> ca.Function:
    """The modes' forced scalar RIOs (10) stacked, each driven by its modal target (2.28).

    Parameters
    ----------
    modes : list of ModeDesign
    target : ModalTarget

    Returns
    -------
    casadi.Function
        ``rio_multi_forced(t, xs[2n], p[0]) -> xsdot`` with ``xs = (p_1, pdot_1, .., p_n, pdot_n)``
        (an unexcited mode is driven by 0).
    """
    n = len(modes)
    t = ca.SX.sym("t")
    xs = ca.SX.sym("xs", 2 * n)
    p = ca.SX.sym("p", 0)
    f = rio_scalar_function()
    out = []
    for i, m in enumerate(modes):
        a = target.amplitude[i] if m.excited else 0.0
        zi = a * ca.sin(target.omega * t + target.phase[i])
        out.append(f(xs[2 * i:2 * i + 2], zi, m.h, m.mu, m.varpi))
    return ca.Function("rio_multi_forced", [t, xs, p], [ca.vertcat(*out)], ["t", "xs", "p"], ["xsdot"])


def target_expressions(t, amplitude, phase, omega):
    """``z_d, z_d', z_d''`` of ``z_d,j = a_j sin(omega t + b_j)`` as CasADi expressions of ``t``.

    Parameters
    ----------
    t : casadi.SX
    amplitude, phase : array_like, shape (n,)
    omega : float

    Returns
    -------
    tuple of casadi.SX
    """
    a = ca.DM(np.asarray(amplitude, float))
    b = ca.DM(np.asarray(phase, float))
    arg = omega * t + b
    return a * ca.sin(arg), a * omega * ca.cos(arg), -a * omega**2 * ca.sin(arg)


def _shifted_state(orbit: RIOOrbit, shift: float) -> np.ndarray:
    """State of the phase-0 orbit at time ``shift`` (trigonometric interpolation of the grid)."""
    X = orbit.x[:-1]
    C = np.fft.rfft(X, axis=0)
    k = np.arange(C.shape[0])
    w = 2 * np.pi / orbit.period
    phase = np.exp(1j * k * w * shift)
    N = X.shape[0]
    coef = np.ones(C.shape[0]) * 2.0
    coef[0] = 1.0
    if N % 2 == 0:
        coef[-1] = 1.0
    return np.real((coef[:, None] * C * phase[:, None]).sum(axis=0)) / N


def multi_orbit(design: "RIOMultiDesign") -> MultiOrbit:
    """Periodic solution of the full closed loop along ``z_d`` (Newton shooting on the stacked RIOs).

    The initial guess of mode i is its phase-0 orbit shifted by ``phase_i / omega_d``.

    Parameters
    ----------
    design : RIOMultiDesign

    Returns
    -------
    MultiOrbit
    """
    modes, tgt = design.modes, design.target
    n = len(modes)
    f = forced_stack(modes, tgt)
    guess = np.concatenate([_shifted_state(m.orbit, (m.phase if m.excited else 0.0) / tgt.omega) for m in modes])
    T = 2 * np.pi / tgt.omega
    orb = periodic_orbit(ode_system(f), guess, T, steps=design.steps)
    t = orb.t
    amp, ph = design.target_amplitude, design.target_phase
    zd = amp * np.sin(tgt.omega * t[:, None] + ph)
    zd_dot = amp * tgt.omega * np.cos(tgt.omega * t[:, None] + ph)
    x = np.zeros((t.size, 6 * n))
    x[:, :n], x[:, n:2 * n] = zd, zd_dot
    for i in range(n):
        p, pd = orb.x[:, 2 * i], orb.x[:, 2 * i + 1]
        x[:, 2 * n + 4 * i:2 * n + 4 * i + 4] = np.column_stack([L_VECTOR[0] * p, L_VECTOR[1] * p,
                                                                  L_VECTOR[0] * pd, L_VECTOR[1] * pd])
    par = mode_arrays(modes)
    psi_map = psi_function().map(t.size)
    um = np.column_stack([2 * par["g"][i] * np.asarray(psi_map(orb.x[:, 2 * i + 1])).ravel() for i in range(n)])
    u = um @ design.modal.t_out.T
    return MultiOrbit(orbit=orb, t=t, x=x, u_modal=um, u=u)


# --------------------------------------------------------------------------- simulation


@dataclass
class Simulation(TimeResponse):
    """A simulated trajectory of the full closed loop.

    Attributes
    ----------
    t : ndarray
    x : ndarray, shape (len(t), 6n)
    z_d : ndarray, shape (len(t), n)
    error : ndarray
        ``max_j |z_j - z_d,j|`` at each time.
    period_error : ndarray
        Largest ``|z - z_d|`` over each period.
    contraction : float
        Per-period decay factor of ``period_error`` (least-squares fit of its log over the last
        3/4 of the periods); compare with the largest Floquet multiplier's modulus.
    """

    t: np.ndarray
    x: np.ndarray
    z_d: np.ndarray
    error: np.ndarray
    period_error: np.ndarray
    contraction: float

    def signal_names(self) -> tuple[str, ...]:
        """``x`` (the 6n closed-loop states), ``z_d`` and ``error``."""
        return ("x", "z_d", "error")


def _fourier_expr(t, samples: np.ndarray, omega: float, harmonics: int):
    """Trigonometric interpolant of periodic samples (uniform grid on [0, T)) as an SX expression of t."""
    N = samples.shape[0]
    C = np.fft.rfft(samples, axis=0) / N
    K = min(harmonics, C.shape[0] - 1)
    out = ca.DM(np.real(C[0])) * 1
    for k in range(1, K + 1):
        out = out + ca.DM(2 * np.real(C[k])) * ca.cos(k * omega * t) - ca.DM(2 * np.imag(C[k])) * ca.sin(k * omega * t)
    return out


def _contraction(period_error: np.ndarray) -> float:
    """Least-squares per-period factor of ``log(period_error)`` over the last 3/4 of the periods.

    The fit averages out the beating of complex multipliers of similar modulus.
    """
    tail = period_error[period_error.size // 4:]
    ok = tail > 0
    return float(np.exp(np.polyfit(np.flatnonzero(ok), np.log(tail[ok]), 1)[0])) if ok.sum() >= 2 else 0.0


def simulate_multi(design: "RIOMultiDesign", periods: int = 40, perturbation=None, samples_per_period: int = 64,
                   orbit: MultiOrbit | None = None, harmonics: int = 48, seed: int = 0) -> Simulation:
    """Simulate the full closed loop with the open-loop human ``v(t) = v_o(t) - u_d(t)`` (CVODES).

    ``u_d(t)`` is the controller's output on the periodic solution (trigonometric
    interpolation of the orbit grid), so ``z = z_d`` with the controller on
    ``x_d`` is a solution; the simulation starts from it plus ``perturbation``.

    Parameters
    ----------
    design : RIOMultiDesign
    periods : int
    perturbation : array_like, shape (6n,), optional
        Added to the on-orbit initial state (default: 5% of the target amplitude
        on z and random 0.05 on the RIO states, seeded).
    samples_per_period : int
    orbit : MultiOrbit, optional
    harmonics : int
        Harmonics of ``u_d`` kept.
    seed : int

    Returns
    -------
    Simulation
    """
    orbit = orbit or multi_orbit(design)
    mp, n = design.modal, design.n
    par = mode_arrays(design.modes)
    w = design.target.omega
    T = 2 * np.pi / w
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 6 * n)
    zd, zd_dot, zd_ddot = target_expressions(t, design.target_amplitude, design.target_phase, w)
    v_o = ca.mtimes(ca.DM(mp.M), zd_ddot) + ca.mtimes(ca.DM(mp.D), zd_dot) + ca.mtimes(ca.DM(mp.K), zd)
    u_d = _fourier_expr(t, orbit.u[:-1], w, harmonics)
    rhs = closed_loop_multi_function(n)(x, v_o - u_d, mp.M, mp.D, mp.K, par["g"], par["h"], par["mu"],
                                        par["varpi"], mp.E)
    tgrid = np.linspace(0.0, periods * T, periods * samples_per_period + 1)
    F = ca.integrator("closed_loop_multi_sim", "cvodes", {"t": t, "x": x, "ode": rhs}, 0.0, tgrid[1:],
                      {"abstol": 1e-10, "reltol": 1e-10, "max_num_steps": 100000})
    if perturbation is None:
        rng = np.random.default_rng(seed)
        pert = np.concatenate([0.05 * np.max(design.target_amplitude) * rng.standard_normal(n), np.zeros(n),
                               0.05 * rng.standard_normal(4 * n)])
    else:
        pert = np.asarray(perturbation, float).ravel()
    x0 = orbit.x[0] + pert
    X = np.vstack([x0, np.asarray(F(x0=x0)["xf"]).T])
    Zd = design.target_amplitude * np.sin(w * tgrid[:, None] + design.target_phase)
    err = np.max(np.abs(X[:, :n] - Zd), axis=1)
    per = err[1:].reshape(periods, samples_per_period).max(axis=1)
    return Simulation(t=tgrid, x=X, z_d=Zd, error=err, period_error=per, contraction=_contraction(per))

"""The batched evaluator of the 1-DOF RIO loop: ``x_d`` of (10) and the closed-loop monodromies of (14) at many
points in one compiled call.

The RK4 variational functions of :mod:`cpgdesign.design.analysis.floquet` (without their trajectory, a
CasADi ``fold``) mapped over :data:`BATCH` points per call and compiled to C with ``gcc -O3`` once per
machine (:func:`~cpgdesign.design.analysis.batch.compiled`), and the unrolled Newton of
:func:`~cpgdesign.design.analysis.shooting.unrolled_newton` on (10) (CasADi's ``rootfinder`` cannot be
code-generated).  Behind the atlas (:mod:`cpgdesign.design.rio.atlas`), ``rio sweep``, ``rio grid``,
``rio robust``, the choice and the paper's Fig. 8 study.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from cpgdesign.design.analysis.batch import compiled

__all__ = ["BATCH", "BATCH_SIZES", "NEWTON_ITERATIONS", "loop_parameters", "orbit_newton_batch", "orbits_batch",
           "monodromies_batch", "floquet_max_batch"]

#: Newton iterations of the batched orbit of (10) (from Lemma 2's linear guess; a point left unconverged is the
#: caller's to retry).
NEWTON_ITERATIONS = 6

#: Points per call of the compiled monodromy batch (a remainder goes to the smallest of :data:`BATCH_SIZES`
#: that holds it, so little is computed on padding: a bisection's single points, 0.2 ms each, were 16 for 1.9 ms).
BATCH = 256
BATCH_SIZES = (1, 4, 16, 64, BATCH)


def loop_parameters(n: int, params) -> np.ndarray:
    """The closed loop's parameters of ``n`` points as the compiled batch takes them, from their names.

    Parameters
    ----------
    n : int
        Points.
    params : mapping
        Every name of :data:`~cpgdesign.design.analysis.floquet.CLOSED_LOOP_FLOQUET_PARAMS` (``h, mu, varpi,
        a, omega, m, d, k, alpha, beta, g``) to a number (every point) or an array of ``n`` values.

    Returns
    -------
    ndarray (11, n)
        In the order of ``CLOSED_LOOP_FLOQUET_PARAMS``.

    Raises
    ------
    ValueError
        A name missing or unknown, or an array of another length.
    """
    from cpgdesign.design.analysis.floquet import CLOSED_LOOP_FLOQUET_PARAMS as names

    missing, unknown = [k for k in names if k not in params], sorted(set(params) - set(names))
    if missing or unknown:
        raise ValueError(f"loop parameters: missing {missing}, unknown {unknown} (names: {', '.join(names)})")
    out = np.empty((len(names), n))
    for i, k in enumerate(names):
        v = np.asarray(params[k], dtype=float)
        if v.ndim and v.shape != (n,):
            raise ValueError(f"loop parameters: {k} has shape {v.shape}, not ({n},)")
        out[i] = v
    return out


def _pieces(N: int) -> list:
    """``(start, stop, batch size)`` covering ``range(N)``."""
    out, c0 = [], 0
    while c0 < N:
        rest = N - c0
        size = next((b for b in BATCH_SIZES if b >= rest), BATCH)
        c1 = min(N, c0 + size)
        out.append((c0, c1, size))
        c0 = c1
    return out



@lru_cache(maxsize=None)
def _monodromy_function(steps: int, n: int):
    """The compiled (or, without a C compiler, virtual-machine) batch of closed-loop monodromies.

    One point is :func:`~cpgdesign.design.analysis.floquet.closed_loop_variational_function`
    without its trajectory (``Function.fold``: the 38 states of every step are not kept; that
    trajectory, 78 kB a point at 256 steps, made a batch memory-bound), ``(xs0, T, q) -> (xsT, Phi)``.
    """
    from cpgdesign.design.analysis.floquet import closed_loop_variational_function

    point = closed_loop_variational_function(steps, expand=False, trajectory=False)
    return compiled(point.map(n, "serial"), f"cpgdesign_monodromy_{steps}_{n}")


@lru_cache(maxsize=None)
def _orbit_function(steps: int, n: int):
    """Newton shooting of ``x_d`` of (10) for ``n`` points in one compiled call.

    ``(guess, rp) -> (xs0, residual, kappa, Phi_forced)``: the unrolled Newton of
    :func:`~cpgdesign.design.analysis.shooting.unrolled_newton` (CasADi's ``rootfinder``
    cannot be code-generated) on
    :func:`~cpgdesign.design.analysis.floquet.forced_variational_function`, ``Phi_forced`` the
    2 x 2 monodromy of ``x_d`` in (10) alone; points it leaves unconverged are the caller's to retry (:func:`orbits_batch` with
    :func:`~cpgdesign.design.analysis.orbit.rio_orbit`, the sweep with continuation).
    """
    import casadi as ca

    from cpgdesign.design.analysis.orbit import psi_prime_function
    from cpgdesign.design.analysis.shooting import unrolled_newton
    from cpgdesign.design.analysis.floquet import forced_variational_function

    pm = forced_variational_function(steps, False)
    guess = ca.MX.sym("guess", 2)
    rp = ca.MX.sym("rp", 5)
    T = 2 * ca.pi / rp[4]
    xs0 = unrolled_newton(lambda x: pm(x, T, rp), guess, NEWTON_ITERATIONS)
    xT, Phi_f, X = pm(xs0, T, rp)
    kappa = ca.sum2(psi_prime_function().map(steps)(X[1, :])) / steps
    F = ca.Function("atlas_orbit", [guess, rp], [xs0, ca.norm_inf(xT - xs0), kappa, Phi_f])
    return compiled(F.map(n, "serial"), f"cpgdesign_orbit_{steps}_{n}")


def orbit_newton_batch(guess: np.ndarray, rp: np.ndarray, steps: int) -> tuple:
    """The compiled Newton of :func:`_orbit_function` on many points.

    Parameters
    ----------
    guess : ndarray (2, N)
        Newton starts (e.g. Lemma 2's linear solution).
    rp : ndarray (5, N)
        ``h, mu, varpi, a, omega`` per point.
    steps : int

    Returns
    -------
    xs0 : ndarray (2, N)
    residual, kappa : ndarray (N,)
    Phi_forced : ndarray (N, 2, 2)
    """
    N = rp.shape[1]
    xs0, res, kap, Pf = np.zeros((2, N)), np.zeros(N), np.zeros(N), np.zeros((N, 2, 2))
    for c0, c1, size in _pieces(N):
        pad = size - (c1 - c0)
        out = _orbit_function(int(steps), size)(np.pad(guess[:, c0:c1], ((0, 0), (0, pad)), mode="edge"),
                                                np.pad(rp[:, c0:c1], ((0, 0), (0, pad)), mode="edge"))
        x, r, k, P = (np.asarray(v, dtype=float) for v in out)
        m = c1 - c0
        xs0[:, c0:c1], res[c0:c1], kap[c0:c1] = x[:, :m], r.ravel()[:m], k.ravel()[:m]
        Pf[c0:c1] = P.reshape(2, size, 2).transpose(1, 0, 2)[:m]
    return xs0, res, kap, Pf


def orbits_batch(h, mu, varpi, a, omega, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """``x_d`` of (10) for many ``(h, mu, varpi)`` (and ``a, omega``, numbers or per point).

    Returns
    -------
    x0 : ndarray (2, N)
        Initial states (NaN where no orbit was found).
    kappa : ndarray (N,)
    """
    from cpgdesign.design.analysis.orbit import rio_linear_guess, rio_orbit

    h = np.atleast_1d(np.asarray(h, dtype=float))
    rp = np.array([np.broadcast_to(np.asarray(v, dtype=float), h.shape) for v in (h, mu, varpi, a, omega)])
    N = h.size
    guess = np.array([rio_linear_guess(*rp[:, j]) for j in range(N)]).T.reshape(2, N)
    xs, res, kap, _ = orbit_newton_batch(guess, rp, steps)
    scale = np.maximum(1.0, np.max(np.abs(xs), axis=0))
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(res) & (res < 1e-8 * scale) & np.all(np.isfinite(xs), axis=0)
    x0 = np.where(ok[None, :], xs, np.nan)
    kappa = np.where(ok, kap, np.nan)
    for j in np.flatnonzero(~ok):
        try:
            orb = rio_orbit(*(float(v) for v in rp[:, j]), steps=steps)
        except NumericalError:
            continue
        x0[:, j] = orb.x0
        kappa[j] = orb.kappa
    return x0, kappa


def monodromies_batch(x0: np.ndarray, period: np.ndarray, params, steps: int) -> np.ndarray:
    """The closed-loop monodromies of (14) at many points, :data:`BATCH` per compiled call.

    Parameters
    ----------
    x0 : ndarray (2, N)
        The orbit's initial ``(p, pdot)`` per point.
    period : ndarray (N,)
    params : mapping
        The loop's parameters by name, numbers or ``(N,)`` arrays (:func:`loop_parameters`).
    steps : int

    Returns
    -------
    ndarray (N, 6, 6)
    """
    N = np.shape(period)[0]
    q = loop_parameters(N, params)
    out = np.zeros((N, 6, 6))
    for c0, c1, size in _pieces(N):
        F = _monodromy_function(int(steps), size)
        pad = size - (c1 - c0)
        xs = np.pad(x0[:, c0:c1], ((0, 0), (0, pad)), mode="edge")
        T = np.pad(np.asarray(period[c0:c1], dtype=float)[None, :], ((0, 0), (0, pad)), mode="edge")
        qq = np.pad(q[:, c0:c1], ((0, 0), (0, pad)), mode="edge")
        _, Phi = F(xs, T, qq)
        out[c0:c1] = np.asarray(Phi, dtype=float).reshape(6, size, 6).transpose(1, 0, 2)[: c1 - c0]
    return out


def floquet_max_batch(x0: np.ndarray, period: np.ndarray, params, steps: int) -> np.ndarray:
    """``floquet_max`` of (14) at many points (:func:`monodromies_batch`, the eigenvalues in one call).

    Returns
    -------
    ndarray (N,)
        ``inf`` where the monodromy is not finite.
    """
    M = monodromies_batch(x0, period, params, steps)
    out = np.full(M.shape[0], np.inf)
    ok = np.all(np.isfinite(M), axis=(1, 2))
    if ok.any():
        out[ok] = np.abs(np.linalg.eigvals(M[ok])).max(axis=1)
    return out

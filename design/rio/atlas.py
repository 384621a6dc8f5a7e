"""The ``(varpi, r, h, mu)`` stability atlas of the 1-DOF RIO loop: the batched evaluator.

At each point ``(varpi, r, h, mu)`` the spec's plant, human and target are closed with the RIO
``(varpi, delta = |d - alpha| / r, h, mu)`` and ``g`` of (11a) with the computed ``kappa`` (as
``rio grid`` does; ``|d - alpha|`` is replaced by 1 when it is 0).  Four results per point
(:data:`ATLAS_VARIABLES`):

``floquet_max``
    the largest |multiplier| of the closed-loop linearization (14) (NaN: not computed, see
    ``status``);
``zeta``
    ``1 - mu kappa`` of the orbit ``x_d`` of (10);
``averaged_stable``
    the averaged polynomial (27) Hurwitz at that ``zeta``;
``region_stable``
    Theorem 2's region, (16) and (17): (27) Hurwitz at ``zeta = 0`` (depends on ``varpi, r``).

``status`` says what was computed (:data:`STATUS`).

How it is fast
    The orbit ``x_d`` depends on ``(varpi, h, mu)`` and the target, not on ``r``: it is computed
    once per triple (:func:`~cpgdesign.design.analysis.orbit.rio_orbit`, Newton shooting with
    continuation) and shared along ``r``.  The closed-loop monodromies of all points of a block are
    evaluated by :func:`~cpgdesign.design.analysis.rio_batch.floquet_max_batch`: the fixed-step RK4 variational function of (14)
    (:func:`~cpgdesign.design.analysis.floquet.closed_loop_variational_function` without its
    trajectory, a CasADi ``fold``) mapped over :data:`~cpgdesign.design.analysis.rio_batch.BATCH` points per call and compiled to C
    with ``gcc -O3`` once per machine (:func:`~cpgdesign.design.analysis.batch.compiled`), the
    eigenvalues of all monodromies in one :func:`numpy.linalg.eigvals`.  The same
    evaluator is behind ``rio robust`` (:func:`cpgdesign.design.rio.robust.floquet_batch`).
Accuracy
    RK4 with ``steps`` (default :data:`~cpgdesign.design.analysis.orbit.DEFAULT_STEPS`) steps per
    period; a point whose closed loop is faster than the steps resolve
    (:func:`~cpgdesign.design.rio.sweep.rate_limit`) is not computed (``status`` 3), one whose
    orbit saturates ``psi`` below :data:`~cpgdesign.design.rio.sweep.KAPPA_MIN` or has none is
    ``status`` 2.  ``benchmarks/atlas_speed.py`` and the tests compare ``floquet_max`` with a
    tight-tolerance CVODES computation at sample points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cpgdesign.design.analysis.orbit import DEFAULT_STEPS
from cpgdesign.design.analysis.rio_batch import floquet_max_batch, orbits_batch
from cpgdesign.design.errors import NumericalError

__all__ = ["ATLAS_VARIABLES", "ATLAS_DIMS", "STATUS", "AtlasProblem", "evaluate_block", "AtlasChunk", "chunk_plan",
           "compute_chunk", "CHUNK_POINTS"]

#: The Dataset's variables (CONTRACT) and its dimensions, in this order.
ATLAS_VARIABLES = ("floquet_max", "zeta", "averaged_stable", "region_stable")
ATLAS_DIMS = ("varpi", "r", "h", "mu")

#: ``status`` codes: 0 is the store's fill value (a chunk not computed yet).
STATUS = {0: "not computed", 1: "computed", 2: "no orbit x_d (or psi saturated below KAPPA_MIN)",
          3: "closed loop faster than the RK4 steps resolve"}

@dataclass(frozen=True)
class AtlasProblem:
    """The spec's plant (1), human (6) and target (2) the atlas closes with each RIO.

    Attributes
    ----------
    m, d, k, alpha, beta : float
    a, omega : float
        ``z_d = a sin(omega t)``.
    steps : int
        RK4 steps per period.
    """

    m: float
    d: float
    k: float
    alpha: float
    beta: float
    a: float
    omega: float
    steps: int = DEFAULT_STEPS

    @classmethod
    def from_spec(cls, spec, steps: int = DEFAULT_STEPS) -> "AtlasProblem":
        """From a 1-DOF spec with [plant], [target] and [human]."""
        spec.require("plant", "target", "human", hint="rio atlas")
        spec.require_single_dof("rio atlas")
        return cls(m=float(spec.plant.m), d=float(spec.plant.d), k=float(spec.plant.k),
                   alpha=float(spec.human.alpha), beta=float(spec.human.beta), a=float(spec.target.a),
                   omega=float(spec.target.omega), steps=int(steps))

    @property
    def scale(self) -> float:
        """``|d - alpha|`` (1 when 0): ``delta = scale / r``."""
        da = abs(self.d - self.alpha)
        return da if da != 0 else 1.0

    def values(self, delta, varpi) -> dict:
        """Arguments of the averaged polynomial (27) (without zeta)."""
        return dict(delta=delta, varpi=varpi, omega_d=self.omega, m=self.m, d=self.d, k=self.k, alpha=self.alpha,
                    beta=self.beta)


def evaluate_block(problem: AtlasProblem, varpi, r, h, mu) -> dict:
    """The atlas on the product grid ``varpi x r x h x mu`` (module notes).

    Parameters
    ----------
    problem : AtlasProblem
    varpi, r, h, mu : array_like
        Axis values (``varpi, r > 0``; ``h != 0``).

    Returns
    -------
    dict
        :data:`ATLAS_VARIABLES` and ``status``, each an array of shape
        ``(len(varpi), len(r), len(h), len(mu))``.
    """
    from cpgdesign.design.analysis.averaging import fastest_rate
    from cpgdesign.design.analysis.orbit import rio_gain
    from cpgdesign.design.analysis.zeta import hurwitz_at
    from cpgdesign.design.rio.sweep import KAPPA_MIN, rate_limit

    varpi, r, h, mu = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (varpi, r, h, mu))
    shape = (varpi.size, r.size, h.size, mu.size)
    p = problem
    fm = np.full(shape, np.nan)
    zeta = np.full(shape, np.nan)
    avg = np.zeros(shape, dtype=bool)
    status = np.full(shape, 2, dtype=np.int8)
    W, R = np.meshgrid(varpi, r, indexing="ij")
    region = hurwitz_at(p.values(p.scale / R.ravel(), W.ravel()), 0.0).reshape(W.shape)
    region = np.broadcast_to(region[:, :, None, None], shape).copy()
    # The closed loop's fastest rate depends on (varpi, r, mu), not on h: one batched call.
    Wf, Rf, Mf = np.meshgrid(varpi, r, mu, indexing="ij")
    rate = np.asarray(fastest_rate(p.m, p.d, p.k, p.alpha, p.beta, p.scale / Rf.ravel(), Wf.ravel(), Mf.ravel(),
                                   p.omega)).reshape(Wf.shape)
    too_fast = ~(rate <= rate_limit(p.omega, p.steps))
    # The orbits of every (varpi, h, mu) triple, batched; shared along r.
    Wt, Ht, Mt = np.meshgrid(varpi, h, mu, indexing="ij")
    x0, kappa = orbits_batch(Ht.ravel(), Mt.ravel(), Wt.ravel(), p.a, p.omega, p.steps)
    x0 = x0.reshape((2,) + Wt.shape)
    kappa = kappa.reshape(Wt.shape)
    # Every point at once: the orbit's kappa along r, the rate guard along h.
    V, Rr, H, M = np.meshgrid(varpi, r, h, mu, indexing="ij")
    fast = np.broadcast_to(too_fast[:, :, None, :], shape)
    kap = np.broadcast_to(kappa[:, None, :, :], shape)
    orbit = kap >= KAPPA_MIN  # False where no orbit was found (NaN)
    status[fast] = 3
    zeta[orbit] = 1.0 - M[orbit] * kap[orbit]
    if orbit.any():
        avg[orbit] = hurwitz_at(p.values(p.scale / Rr[orbit], V[orbit]), zeta[orbit])
    run = orbit & ~fast
    if run.any():
        n = int(run.sum())
        g = rio_gain(p.scale / Rr[run], H[run], V[run], p.omega, kap[run])
        X0 = np.broadcast_to(x0[:, :, None, :, :], (2,) + shape)[:, run]
        loop = dict(h=H[run], mu=M[run], varpi=V[run], a=p.a, omega=p.omega, m=p.m, d=p.d, k=p.k, alpha=p.alpha,
                    beta=p.beta, g=g)
        f = floquet_max_batch(X0, np.full(n, 2 * np.pi / p.omega), loop, p.steps)
        fm[run] = np.where(np.isfinite(f), f, np.nan)
        status[run] = np.where(np.isfinite(f), 1, 2)
    return {"floquet_max": fm, "zeta": zeta, "averaged_stable": avg, "region_stable": region, "status": status}


#: Target points per chunk (the unit of work, of the Zarr store's chunks and of resuming).
CHUNK_POINTS = 4096


@dataclass(frozen=True)
class AtlasChunk:
    """One chunk of the atlas: slices of the ``varpi`` and ``r`` axes at one ``(h, mu)`` (the full ``r`` axis,
    so the orbits are shared along it)."""

    index: int
    varpi: slice
    r: slice
    h: int
    mu: int

    def region(self) -> dict:
        """The chunk as an xarray/Zarr region (slices per dimension of :data:`ATLAS_DIMS`)."""
        return {"varpi": self.varpi, "r": self.r, "h": slice(self.h, self.h + 1), "mu": slice(self.mu, self.mu + 1)}


def chunk_plan(shape: tuple, target: int = CHUNK_POINTS) -> tuple[tuple, list]:
    """Chunks of an atlas of ``shape = (n_varpi, n_r, n_h, n_mu)``.

    Returns
    -------
    chunks : tuple of int
        The chunk shape (``varpi`` block, the whole ``r`` axis, 1, 1).
    plan : list of AtlasChunk
    """
    nv, nr, nh, nm = shape
    cv = max(1, min(nv, target // max(nr, 1)))
    plan = []
    for k_h in range(nh):
        for k_m in range(nm):
            for v0 in range(0, nv, cv):
                plan.append(AtlasChunk(len(plan), slice(v0, min(nv, v0 + cv)), slice(0, nr), k_h, k_m))
    return (cv, nr, 1, 1), plan


def compute_chunk(problem: AtlasProblem, axes: dict, chunk: AtlasChunk) -> tuple[int, dict]:
    """One chunk (a Dask task): ``(chunk.index, evaluate_block(...))`` on the chunk's axis values."""
    block = evaluate_block(problem, axes["varpi"][chunk.varpi], axes["r"][chunk.r],
                           axes["h"][chunk.h:chunk.h + 1], axes["mu"][chunk.mu:chunk.mu + 1])
    return chunk.index, block

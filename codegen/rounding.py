"""The float rounding bound: how far the generated float step's force can be from the double one's.

The model
---------
The C evaluates the step Function one CasADi instruction at a time
(:mod:`cpgdesign.codegen.emit`), in ``real`` arithmetic with unit roundoff
``u = 2^-24`` (float) or ``2^-53`` (double).  Each instruction ``i`` of a sample ``k``
returns ``v_i (1 + delta_i)`` instead of its exact value ``v_i``, with

* ``|delta_i| <= u`` for ``+ - * /``, ``x*x``, ``1/x`` and ``sqrt`` (IEEE 754, round to
  nearest; the Makefile's ``-std=c99`` sets ``-ffp-contract=off``, so no fused
  multiply-add changes the rounding, and x86-64 and the Cortex-M4F evaluate float in float);
* ``|delta_i| <= 2 LIBM_ULPS u`` for the ``math.h`` calls (``tanhf``, ``expf``, ...):
  an ulp of ``y`` is at most ``2^-23 |y|`` in float, and :data:`LIBM_ULPS` = 3: glibc
  documents 2 for ``tanh`` in float and double on x86-64
  (``sysdeps/x86_64/fpu/libm-test-ulps``), but its ``tanhf`` errs by up to 2.05 ulp on
  [-1, 1] (measured against double ``tanh``, ``tests/codegen/codegen_float_soak_test.py``);
  another libm (newlib on the Cortex-M4F) is assumed to do as well;
* ``|delta_i| = |fl(c) - c| / |c|`` (computed, at most ``u``) for a constant ``c``
  that float does not represent (0 in double: the literals are exact);
* ``|delta_i| <= u`` for the input ``z`` of a float build (the caller rounds its double
  measurement to float);
* 0 for the exact ones (negation, ``x + x``, ``fabs``, comparisons and selections).

To first order the sample's outputs move by ``D_k delta_k``, ``D_k`` the derivative of
``(x_next, u)`` with respect to the ``delta_i`` on the orbit (``D = d out / d v_i v_i``:
the running error analysis of the straight-line program, derived by CasADi from the same
instruction list the C is emitted from, :func:`rounding_model`).  The per-sample
injection into the controller state is bounded componentwise, ``|r_k| <= |D^x_k| c u``,
and into the force ``|D^u_k| c u`` (``c`` the weights above).

The propagation
---------------
In the sampled loop of :mod:`cpgdesign.codegen.sampled` (the continuous plant and human
with the step, zero-order hold) the difference ``e_k`` of the whole state
``xs = (x_p, x_c)`` obeys, to first order along the periodic orbit,
``e_(k+1) = J_k e_k + g_k``, ``J_k`` the sample map's Jacobian (the plant included: a
rounded force moves the plant, and the plant's position comes back into the controller),
``|g_k| <= rho_k = (|Bd D^u_k| c u, |D^x_k| c u)``, and the force difference is
``C_k e_k + D^u_k delta_k`` (``C_k = du/dxs``).  So in steady operation

    ``|u_float,k - u_double,k| <= |D^u_k| c u + sum_(m >= 1) |C_k Phi(k, k-m+1)| rho_(k-m)``

(``Phi(k, s) = J_(k-1) ... J_s``), the induced ``l_inf`` gain of the periodic
linearization applied to the injection bounds.  :func:`propagate` evaluates it at every
sample of the period (the bound is the largest): the sources in the output's own block of
:data:`BLOCK` samples exactly, the earlier ones block by block, a block's sources entering
through ``|row Phi(end, s+1)| rho_s <= |row| |Phi(end, s+1)| rho_s`` (the only loss: 3.7 %
on ``physical_load`` against blocks of one sample), period after period back until what
lies beyond is at most :data:`BEYOND` (5 %) of the bound.  Beyond: ``eta1``, the
componentwise bound of the state difference at a block start from one period of sources,
and the monodromy ``Mon`` there give ``sum_j |row Mon^j| eta1``, summed until ``|Mon^K|``
(entrywise) has row sums below :data:`COARSE`, the rest by ``Y <= (I - |Mon^K|)^-1
sum_(j<K) |Mon^j| eta1``.  The cost is about ``periods N / BLOCK`` small matrix products
(0.3 s for ``physical_load``, 2.4 s for ``two_dof_rayleigh``'s two bracketing sample times).

Left out: second-order terms (the differences are below 1e-3 of the orbit's signals, so these
are about 1e-3 of the first-order ones), underflow (absolute errors of 2^-150), the double build's own rounding (bounded
the same way with ``2^-53`` and weights no larger: ``2^-29`` of the float bound, added),
and the plant's double arithmetic in a simulation (not part of the shipped code).  The
AHO's loop is autonomous: its phase is neutral (a Floquet multiplier at 1), roundings
accumulate along it without bound, and no steady bound exists (``problem``).

Measured against the generated C in a one-hour closed loop (3.6e6 samples of 1 ms,
``physical_load``, ``tests/codegen/codegen_float_soak_test.py``): the largest difference is 1/58
of the bound (the bound aligns every rounding of the ~1500 samples the loop remembers
against the force; the measured ones are not aligned), and :func:`rounding_rms`, the same
sites and linearization with independent uniform roundings, predicts its RMS to 4 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["RoundingModel", "RoundingBound", "rounding_model", "rounding_bound", "rounding_rms", "propagate",
           "UNIT_ROUNDOFF", "LIBM_ULPS", "BLOCK"]

#: Unit roundoff of each C real type (round to nearest).
UNIT_ROUNDOFF = {"float": 2.0**-24, "double": 2.0**-53}

#: Largest error of a ``math.h`` call assumed, in ulps (module notes: glibc documents 2 for ``tanh``, measured 2.05).
LIBM_ULPS = 3.0

#: Samples per block of :func:`propagate` (exact within a block).
BLOCK = 16

#: :func:`propagate` walks the periods block by block until the part beyond them is at most this of the bound.
BEYOND = 0.05

#: ... and then period by period through the monodromy until ``|Mon^K|``'s spectral radius is below this.
COARSE = 0.05

#: Periods walked back at most (:func:`propagate`).
PERIODS_MAX = 400

_EXACT = {ca.OP_ASSIGN, ca.OP_NEG, ca.OP_TWICE, ca.OP_FABS, ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_SIGN,
          ca.OP_NOT, ca.OP_AND, ca.OP_OR, ca.OP_IF_ELSE_ZERO, ca.OP_FLOOR, ca.OP_CEIL, ca.OP_FMIN, ca.OP_FMAX,
          ca.OP_COPYSIGN, ca.OP_FMOD}
_ROUNDED = {ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV, ca.OP_SQ, ca.OP_INV, ca.OP_SQRT}


@dataclass(frozen=True)
class RoundingModel:
    """The rounding sites of a step Function (module notes).

    Attributes
    ----------
    real : str
    weights : ndarray (nd,)
        ``|delta_i| <= weights[i] u`` for each site with a non-zero weight.
    kinds : tuple of str
        What each site is (``"operation"``, ``"libm"``, ``"constant"``, ``"input"``).
    D : casadi.Function
        ``(x, z) -> d(x_next, u) / d delta`` at ``delta = 0``, ``(nx + nz, nd)``.
    n_operations : int
        Arithmetic and ``math.h`` instructions of the step (the emitter's count).
    """

    real: str
    weights: np.ndarray
    kinds: tuple
    D: ca.Function
    n_operations: int


def rounding_model(step: ca.Function, real: str) -> RoundingModel:
    """The step rebuilt instruction by instruction with a relative error ``delta_i`` on each rounding site.

    Parameters
    ----------
    step : casadi.Function
        The SX step ``(x, z) -> (x_next, u)`` the C is emitted from.
    real : {"float", "double"}

    Returns
    -------
    RoundingModel
    """
    u = UNIT_ROUNDOFF[real]
    ins = [ca.SX.sym("x", step.size1_in(0)), ca.SX.sym("z", step.size1_in(1))]
    outs = [[ca.SX(0)] * step.nnz_out(o) for o in range(step.n_out())]
    work, deltas, weights, kinds = {}, [], [], []
    n_ops = 0
    for k in range(step.n_instructions()):
        op, a, o = step.instruction_id(k), step.instruction_input(k), step.instruction_output(k)
        if op == ca.OP_OUTPUT:
            outs[o[0]][o[1]] = work[a[0]]
            continue
        if op == ca.OP_INPUT:
            v = ins[a[0]][a[1]]
            wgt, kind = (1.0 if real == "float" and a[0] == 1 else 0.0), "input"
        elif op == ca.OP_CONST:
            c = float(step.instruction_constant(k))
            v = ca.SX(c)
            wgt = abs(float(np.float32(c)) - c) / (abs(c) * u) if real == "float" and c != 0 else 0.0
            kind = "constant"
        else:
            n_ops += 1
            v = ca.SX.binary(op, work[a[0]], work[a[1]]) if len(a) > 1 else ca.SX.unary(op, work[a[0]])
            if op in _EXACT:
                wgt, kind = 0.0, "exact"
            elif op in _ROUNDED:
                wgt, kind = 1.0, "operation"
            else:
                wgt, kind = 2.0 * LIBM_ULPS, "libm"
        if wgt > 0:
            d = ca.SX.sym(f"d{len(deltas)}")
            v = v * (1 + d)
            deltas.append(d)
            weights.append(wgt)
            kinds.append(kind)
        work[o[0]] = v
    out = ca.vertcat(*outs[0], *outs[1])
    d = ca.vertcat(*deltas)
    jac = ca.substitute(ca.jacobian(out, d), d, ca.DM.zeros(d.numel()))
    D = ca.Function("rounding_sensitivity", ins, [ca.densify(jac)], ["x", "z"], ["D"])
    return RoundingModel(real=real, weights=np.asarray(weights, dtype=float), kinds=tuple(kinds), D=D,
                         n_operations=n_ops)


def propagate(J: np.ndarray, C: np.ndarray, rho: np.ndarray, direct: np.ndarray,
              block: int = BLOCK) -> tuple[np.ndarray, np.ndarray, int]:
    """The steady bound ``|D^u_k| c u + sum_m |C_k Phi(k, k-m+1)| rho_(k-m)`` at every sample (module notes).

    Parameters
    ----------
    J : ndarray (N, nxs, nxs)
        ``J_k``, one period.
    C : ndarray (N, q, nxs)
        ``du_k / dxs_k``.
    rho : ndarray (N, nxs)
        Bound of the injection into ``xs_(k+1)`` at sample ``k`` (``>= 0``).
    direct : ndarray (N, q)
        Bound of the rounding of ``u_k`` itself.
    block : int
        Samples per block (1: no loss in the periods walked; the cost is about
        ``periods N / block`` steps).

    Returns
    -------
    bound : ndarray (N, q)
    beyond : ndarray (N, q)
        The part of ``bound`` from the samples beyond the periods walked (through the monodromy).
    periods : int
        Periods walked block by block (inf bound: the linearization does not contract).
    """
    N, n = J.shape[0], J.shape[1]
    q = C.shape[1]
    L = max(1, min(int(block), N))
    B = -(-N // L)
    J, C, rho, direct = _pad_blocks(J, C, rho, direct, B, L)
    P, Pi, nu, inner = _block_sources(J, C, rho)
    eye = np.broadcast_to(np.eye(n), (B, n, n))
    # the first period: the outputs' rows and the basis (eta1, the monodromy at each block start)
    rows = np.concatenate([(C @ P).reshape(B, L * q, n), np.array(eye)], axis=1)
    acc = np.zeros((B, L * q + n, 1))
    idx = np.arange(B)
    for t in range(1, B + 1):
        src = (idx - t) % B
        acc += np.abs(rows) @ nu[src]
        rows = rows @ Pi[src]
    out, eta1, mon = acc[:, : L * q], acc[:, L * q:], rows[:, L * q:]
    rows = rows[:, : L * q]
    base = direct.reshape(B, L * q, 1) + inner.reshape(B, L * q, 1)
    periods = 1
    while True:
        beyond = _beyond(rows, mon, eta1)
        if beyond is None:
            inf = np.full((N, q), math.inf)
            return inf, inf, periods
        total = base + out + beyond
        if beyond.max() <= BEYOND * total.max() or periods >= PERIODS_MAX:
            break
        for t in range(periods * B + 1, (periods + 1) * B + 1):
            src = (idx - t) % B
            out += np.abs(rows) @ nu[src]
            rows = rows @ Pi[src]
        periods += 1
    return total.reshape(B * L, q)[:N], beyond.reshape(B * L, q)[:N], periods


def _pad_blocks(J, C, rho, direct, B: int, L: int):
    """``J``, ``C``, ``rho`` as ``B`` blocks of ``L`` samples, padded with identity steps; ``direct`` padded."""
    N, n, q = J.shape[0], J.shape[1], C.shape[1]
    pad = B * L - N  # identity steps without sources or outputs: the same products
    if pad:
        J = np.concatenate([J, np.broadcast_to(np.eye(n), (pad, n, n))])
        C = np.concatenate([C, np.zeros((pad, q, n))])
        rho = np.concatenate([rho, np.zeros((pad, n))])
        direct = np.concatenate([direct, np.zeros((pad, q))])
    return J.reshape(B, L, n, n), C.reshape(B, L, q, n), rho.reshape(B, L, n), direct


def _block_sources(J, C, rho):
    """Per block: ``Phi(k, block start)``, ``Phi(block end, block start)``, its sources at its end and the exact
    sum of the sources in an output's own block."""
    B, L, n = J.shape[0], J.shape[1], J.shape[2]
    q = C.shape[2]
    eye = np.broadcast_to(np.eye(n), (B, n, n))
    P = np.empty((B, L, n, n))  # Phi(k, block start)
    P[:, 0] = eye
    for i in range(1, L):
        P[:, i] = J[:, i - 1] @ P[:, i - 1]
    Pi = J[:, L - 1] @ P[:, L - 1]  # Phi(block end, block start)
    M = np.empty((B, L, n, n))  # Phi(block end, s + 1)
    M[:, L - 1] = eye
    for i in range(L - 2, -1, -1):
        M[:, i] = M[:, i + 1] @ J[:, i + 1]
    nu = np.einsum("blij,blj->bi", np.abs(M), rho)[..., None]  # the block's sources, at its end
    inner = np.zeros((B, L, q))  # sources in the output's own block, exact
    R = C.copy()
    for d in range(1, L):
        inner[:, d:] += np.einsum("blqi,bli->blq", np.abs(R[:, d:]), rho[:, : L - d])
        if d + 1 < L:
            R[:, d + 1:] = R[:, d + 1:] @ J[:, 1: L - d]
    return P, Pi, nu, inner


def _beyond(rows: np.ndarray, mon: np.ndarray, eta1: np.ndarray) -> np.ndarray | None:
    """The samples before the periods walked: ``sum_j |rows Mon^j| eta1``, the rest by ``(I - |Mon^K|)^-1``.

    ``eta1`` bounds the state difference at a block start from one period of sources
    (componentwise); period ``j + 1`` back contributes at most ``|rows Mon^j| eta1``.  Summed
    until ``|Mon^K|``'s largest row sum (>= its spectral radius) is below :data:`COARSE`; then ``Y = sum_j |Mon^j| eta1``
    satisfies ``Y <= sum_(j<K) |Mon^j| eta1 + |Mon^K| Y``.  None: ``|Mon^K|`` does not get there.
    """
    n = mon.shape[-1]
    power = np.broadcast_to(np.eye(n), mon.shape).copy()
    y = np.zeros_like(eta1)
    beyond = np.zeros((rows.shape[0], rows.shape[1], 1))
    for _ in range(2 * PERIODS_MAX):
        beyond += np.abs(rows) @ eta1
        rows = rows @ mon
        y += np.abs(power) @ eta1
        power = power @ mon
        A = np.abs(power)
        if float(A.sum(axis=2).max()) < COARSE:  # its max row sum bounds the spectral radius
            y = np.linalg.solve(np.eye(n)[None] - A, y)
            return beyond + np.abs(rows) @ y
    return None


@dataclass(frozen=True)
class RoundingBound:
    """The steady bound on ``|u_float - u_double|`` of a generated float step (module notes).

    Attributes
    ----------
    real : str
    u_abs : float or None
        The bound (force units); None: no bound (``problem``).
    peak_force : float or None
        ``max |u|`` on the sampled orbit.
    output_rounding : float or None
        The part of ``u_abs`` from rounding ``u``'s own evaluation (at the worst sample).
    tail : float or None
        The part of ``u_abs`` beyond ``periods`` periods (at the worst sample).
    periods : int
    sites : int
        Rounding sites with a non-zero weight (operations, ``math.h`` calls, constants, input).
    n_operations : int
        The emitted step's operation count.
    problem : str or None
    """

    real: str
    u_abs: float | None
    peak_force: float | None
    output_rounding: float | None
    tail: float | None
    periods: int
    sites: int
    n_operations: int
    problem: str | None = None

    @property
    def u_rel_peak(self) -> float | None:
        """``u_abs / peak_force``."""
        return None if self.u_abs is None or not self.peak_force else self.u_abs / self.peak_force

    def record(self) -> dict:
        """The manifest's ``float_rounding_bound`` entry (JSON types)."""
        return {
            "u_abs": self.u_abs, "u_rel_peak": self.u_rel_peak, "peak_force": self.peak_force,
            "output_rounding": self.output_rounding, "tail": self.tail,
            "unit_roundoff": UNIT_ROUNDOFF[self.real], "libm_ulps": LIBM_ULPS, "sites": self.sites,
            "n_operations": self.n_operations, "periods": self.periods,
            "model": ("first-order: every rounding site of the emitted step (operations 1 u, math.h calls "
                      f"{2 * LIBM_ULPS:g} u, float constants their own error, the float input z 1 u) injected "
                      "each sample into the sampled loop's periodic linearization (plant and human included); "
                      "max over the period of the induced l_inf gain times the injection bounds, plus the "
                      "double build's rounding (2^-29 of it)"),
            "problem": self.problem,
        }


def _injections(orbit, Bd: np.ndarray, model: RoundingModel) -> tuple[np.ndarray, np.ndarray]:
    """``rho_k`` (N, nxs) and the output's own rounding ``|D^u_k| c u`` (N, n) along an orbit."""
    n = Bd.shape[1]
    X, N = orbit.X, orbit.X.shape[1] - 1
    x = ca.SX.sym("x", model.D.size1_in(0))
    z = ca.SX.sym("z", model.D.size1_in(1))
    D = model.D(x, z)
    cu = ca.DM(model.weights * UNIT_ROUNDOFF[model.real])
    Dx, Du = D[: D.size1() - n, :], D[D.size1() - n:, :]
    f = ca.Function("injections", [x, z], [ca.vertcat(ca.mtimes(ca.fabs(ca.mtimes(ca.DM(Bd), Du)), cu),
                                                      ca.mtimes(ca.fabs(Dx), cu), ca.mtimes(ca.fabs(Du), cu))])
    out = np.asarray(f.map(N)(X[2 * n:, :-1], X[:n, :-1]), dtype=float).T  # (N, nxs + n)
    return out[:, :-n], out[:, -n:]


def rounding_bound(cert, dc, block: int = BLOCK) -> RoundingBound:
    """The bound of the generated step of ``dc`` in its sampled loop (module notes).

    Parameters
    ----------
    cert : SampledCertificate
        The sampled-data certificate of ``dc`` (:func:`cpgdesign.codegen.generate.sampled_for`).
    dc : DiscreteController
        With ``real`` the build's type (``"float"``: against the double build).
    block : int
        :func:`propagate`'s block.

    Returns
    -------
    RoundingBound
        With ``problem`` and no value when the loop is autonomous, has no orbit or does not
        contract.
    """
    from .sampled import plant_sample_map, sampled_orbit

    model = rounding_model(dc.step_function, dc.real)
    base = dict(real=dc.real, periods=0, sites=int(model.weights.size), n_operations=model.n_operations)
    none = dict(u_abs=None, peak_force=None, output_rounding=None, tail=None)
    if cert.world.autonomous:
        return RoundingBound(**base, **none, problem=("the loop is autonomous: its phase is neutral (a Floquet "
                                                      "multiplier at 1) and roundings accumulate along it"))
    worst, peak = None, 0.0
    for point in cert.points:
        orbit = sampled_orbit(cert.world, dc, point)
        if orbit is None:
            return RoundingBound(**base, **none, problem=f"no sampled orbit at dt = {point.dt:.6g} s")
        m = model if orbit.step is dc.step_function else rounding_model(orbit.step, dc.real)
        _, Bd, _ = plant_sample_map(cert.world, orbit)
        rho, direct = _injections(orbit, Bd, m)
        S, tail, p = propagate(orbit.J, orbit.C, rho, direct, block)
        if not np.all(np.isfinite(S)):
            return RoundingBound(**base, **none, problem=(f"the periodic linearization does not contract at "
                                                          f"dt = {point.dt:.6g} s"))
        k, j = np.unravel_index(int(np.argmax(S)), S.shape)
        if worst is None or S[k, j] > worst[0]:
            worst = (float(S[k, j]), float(direct[k, j]), float(tail[k, j]), p)
        peak = max(peak, float(np.abs(orbit.U).max()))
    scale = 1.0 + (UNIT_ROUNDOFF["double"] / UNIT_ROUNDOFF["float"] if dc.real == "float" else 0.0)
    value, out_r, tail_v, p = worst
    return RoundingBound(real=dc.real, u_abs=value * scale, peak_force=peak, output_rounding=out_r, tail=tail_v,
                         periods=p, sites=base["sites"], n_operations=model.n_operations)


def rounding_rms(cert, dc, periods: int | None = None) -> float | None:
    """The RMS of ``u_float - u_double`` when every ``delta_i`` is independent and uniform on its bound.

    Not a bound: the statistical counterpart of :func:`rounding_bound` (the same sites and
    weights, the same linearization), to compare with a measured run.  The state
    difference's covariance obeys ``P_(k+1) = J_k P_k J_k' + G_k S G_k'`` (``S`` the
    variances ``(c_i u)^2 / 3``), iterated to its periodic steady state, and the force's is
    ``C_k P_k C_k' + D^u_k S D^u_k'``.

    Parameters
    ----------
    cert : SampledCertificate
    dc : DiscreteController
    periods : int, optional
        Periods iterated (default: until the monodromy's contraction leaves 1e-6).

    Returns
    -------
    float or None
        ``sqrt(mean_k var(u_k))`` over the first certified point's period (mean over DOFs);
        None without a periodic orbit.
    """
    from .sampled import plant_sample_map, sampled_orbit

    if cert.world.autonomous:
        return None
    orbit = sampled_orbit(cert.world, dc, cert.points[0])
    if orbit is None:
        return None
    model = rounding_model(orbit.step, dc.real)
    _, Bd, _ = plant_sample_map(cert.world, orbit)
    n, X, N = Bd.shape[1], orbit.X, orbit.X.shape[1] - 1
    x = ca.SX.sym("x", model.D.size1_in(0))
    z = ca.SX.sym("z", model.D.size1_in(1))
    D = model.D(x, z)
    Dx, Du = D[: D.size1() - n, :], D[D.size1() - n:, :]
    G = ca.vertcat(ca.mtimes(ca.DM(Bd), Du), Dx)
    S = ca.diag(ca.DM((model.weights * UNIT_ROUNDOFF[model.real]) ** 2 / 3))
    f = ca.Function("covariances", [x, z], [ca.vec(ca.mtimes([G, S, G.T])), ca.vec(ca.mtimes([Du, S, Du.T]))])
    Qv, Rv = f.map(N)(X[2 * n:, :-1], X[:n, :-1])
    nxs = G.size1()
    Q = np.asarray(Qv, dtype=float).T.reshape(N, nxs, nxs)
    Ru = np.asarray(Rv, dtype=float).T.reshape(N, n, n)
    fm = cert.floquet_max or 0.5
    if periods is None:
        periods = int(min(PERIODS_MAX, max(2, math.ceil(math.log(1e-6) / (2 * math.log(fm))) + 1)))
    P = np.zeros((nxs, nxs))
    var = np.zeros(N)
    for p in range(periods):
        last = p == periods - 1
        for k in range(N):
            if last:
                var[k] = np.trace(orbit.C[k] @ P @ orbit.C[k].T + Ru[k]) / n
            P = orbit.J[k] @ P @ orbit.J[k].T + Q[k]
    return float(math.sqrt(var.mean()))

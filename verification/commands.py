"""``cpgdesign verify GENDIR [--target host|qemu-cortex-m4] [--scenario NAME] [--out DIR]``.

:func:`run_verify` builds the generated C of ``GENDIR``, closes the loop of a scenario
(:mod:`cpgdesign.verification.scenarios`) with it, compares and writes ``verify.json``
and ``verify.png`` into ``out_dir`` (the caller stages the directory).

What is compared
----------------
* ``max_rel_error``: the generated C against the toolkit's own discrete-time controller
  (:func:`cpgdesign.codegen.discrete_controller`, the CasADi step the C was emitted
  from), same inputs *and the same state*: at every sample ``k`` the C's own state
  ``x_k`` (read from the caller-owned struct through ctypes, or dumped per sample by the
  sanitizer and QEMU harnesses) and its input ``z_k`` go into the toolkit's step; its
  ``(x_{k+1}, u_k)`` is compared with the C's (:func:`one_step_error`: per component,
  ``max_k |c_k - py_k| / max_k |py_k|``; the larger of the state and the output error;
  ``x_0`` after ``<name>_init`` is compared with the design's initial state).  This
  measures one step's rounding, whatever the controller does on its own: an RIO with
  ``mu > 1`` is unstable alone near ``z = 0`` (paper Fig. 2) and an AHO's phase is
  neutral, so an open-loop replay amplifies a float ulp without bound over a long run.
* ``replay_rel_error`` (extra key, reported, *not* a pass condition): the old measure,
  the toolkit's step run open loop from ``x_0`` on the recorded ``z`` sequence,
  ``max_k |u_C - u_py|_inf / max_k |u_py|_inf``.  It mixes the C's fidelity with the
  controller's own open-loop sensitivity (a property of the design, e.g.
  ``forced_floquet_max > 1``), which the one-step error separates out: the one-step
  comparison covers every step the C took, from the state it had, plus ``x_0``, so a
  C whose replay differs must differ in some step.  Double on the host is bit-identical
  (replay 0); on another libm (newlib on QEMU) an ulp of ``tanh`` would be amplified
  the same way as float rounding, so no pass rule for double either.
* ``discretization_error``: the closed loop with the C against the continuous-time closed
  loop of the design (the design layer's closed loop (13) for a 1-DOF RIO, its n-DOF
  loop (2.21)+(2.26) :func:`cpgdesign.design.rio.modal.closed_loop_multi_function` for
  an n-DOF RIO, the plant with the AHO's vector field and output map otherwise; CVODES
  at 1e-11): ``max_k |z_C(t_k) - z_cont(t_k)|_inf / max_k |z_cont(t_k)|_inf``.
* ``tracking_error``: ``sum_k ||z_k - z_d,k||^2 / sum_k ||z_d,k||^2`` (summed over the
  coordinates of an n-DOF plant) over the headline window (the last 10 periods; paper
  Sec. III-C2's average error).  ``z_d = 0`` (free response): ``sum |z|^2 / (N z(0)^2)``
  (and the window must be settled, see the free-response scenario).  AHO: the first
  modal coordinate against the natural oscillation of amplitude ``alpha`` at the plant's
  ``omega_n``, phase fitted by least squares.
* ``effort_ratio``: ``mean ||v||^2`` with the controller over ``mean ||v_o||^2`` without
  it, ``v_o`` of (3) / (2.23) (paper Sec. III-C2's average effort; for ``n`` DOF the
  squared Euclidean norm of the force vector); null when there is no human.
* ``power_ratio`` (extra key): ``mean z_d'^T v / mean z_d'^T v_o``, the human's mean
  power along the target with and without the controller: what Theorem 3 (thesis
  sec. 2.5) guarantees to reduce (``v_o - v = u_d`` supplies ``z_d'^T u_d >= 0`` on
  average).  With Theorem 3's open-loop human ``v = v_o - u_d`` the force is a function
  of time only, so ``effort_ratio`` and ``power_ratio`` are the design's (the C enters
  through tracking and discretization).
* ``switch_on`` (scenarios with a switch-on, ``physical_load``): see
  :func:`switch_on_metrics`; ``switch_on_peak_force`` and ``switch_on_peak_ratio`` are
  also top-level keys.  ``switch_on_running``: the same for the other switch-on policy
  (controller kept running, not initialised at switch-on), reported only.

Pass conditions (all must hold; ``failed`` lists the ones that do not)
---------------------------------------------------------------------
* ``build``: the C compiles with the strict flags without a warning;
* ``status``: every step returned 0 (no non-finite value, no saturation), and the
  toolkit's step gives the same status from the C's state;
* ``max_rel_error <= one_step_threshold(real, n)`` (:func:`one_step_threshold`, ``n``
  the step Function's instruction count, an upper bound on the rounded operations of
  one step): float ``n 2^-24`` (each operation rounds by at most ``2^-24`` relative to
  its result, and the results are bounded by the run's largest values, the bound of
  ``tests/codegen_c_test.py``; about ``8e-6`` for the 140 instructions of a 1-DOF RIO,
  measured ``1e-7 .. 2e-7``); double ``max(1e-12, n 2^-53)`` (the C performs the
  CasADi SX operations in CasADi's order, so only ``libm`` may differ, by an ulp: ``n
  2^-53`` is below ``4e-14`` for the bundled designs; ``1e-12`` leaves room for a
  ``libm`` ulp seen through a few operations; measured 0 on the host);
* ``discretization_error <= DISCRETIZATION_MAX`` (``0.05``): sampling, hold and the
  one-sample delay move the closed loop by less than 5 % (about 1 % at 1 ms on the
  bundled designs, halving with ``dt``);
* the scenario's own limits (:attr:`~.cosim.Scenario.checks`): ``tracking_error <=
  1e-3`` in every window (the loop stabilizes ``z_d``: rms error below 3 % of rms
  ``z_d``) and ``effort_ratio < 1`` in every window with a human (or those named by
  ``effort_windows``; not before a switch-on, where the human works alone); free
  response: settled and bounded (:mod:`~.scenarios` ``paper_fig2``); AHO:
  ``tracking_error <= 1e-2``; switch-on: ``switch_on_peak_ratio <= switch_on_max``;
* host target: the sanitizer harness runs clean, its outputs and states equal the
  ctypes ones (same code, same inputs), its one-step error is within the limit, and the
  guards answer ``BAD_ARGUMENT`` to a null pointer and ``NONFINITE_INPUT`` to a NaN;
* QEMU target: the emulator runs a whole input sequence at once (the harness has it
  compiled in), so the closed loop is first run with the host build of the same ``real``,
  its ``z`` samples are fed to the emulated Cortex-M4F, and the plant is driven by the
  target's forces (:func:`~.cosim.simulate_forced`); every metric is taken on that run,
  the one-step error on the target's own states and the ``z`` it was fed.
  ``loop_consistency``, the relative distance of that run's ``z`` from the ``z`` fed, must
  be ``<= CONSISTENCY_MAX[real]`` (double ``1e-9``, float ``1e-4``): then the target's
  forces reproduce the closed loop they were computed in (0 when the target is
  bit-identical to the host; the newlib and glibc ``tanhf`` may differ by an ulp).
* AHO (an autonomous oscillation, whose phase is neutral: sampling shifts it once and
  the shift is kept forever): ``discretization_error`` is taken per natural period after
  the best time shift of the continuous run (:func:`aligned_error`); the shift is
  reported as ``discretization_phase_drift`` (rad).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.documents import VerifyDocument

from .build import BuildError, Manifest, read_manifest, toolchain
from .cosim import (LoopResult, Scenario, Window, controller_loop_function, rio_multi_reference_loop,
                    rio_reference_loop, simulate_continuous, simulate_forced, simulate_sampled)
from .drivers import HostController, QemuController, SanitizedHarness, _as_real
from .scenarios import build_scenario

__all__ = ["run_verify", "verify", "find_design", "VerifyResult", "CONSISTENCY_MAX", "DISCRETIZATION_MAX",
           "DOUBLE_ONE_STEP_MAX", "one_step_threshold", "one_step_error", "aligned_error",
           "TARGETS", "window_metrics", "tracking_error", "EXIT_PASS", "EXIT_FAIL"]

TARGETS = ("host", "qemu-cortex-m4")
#: Tolerance of a whole closed-loop run reproduced by another build of the same C (QEMU's loop
#: consistency, the sanitizer harness against ctypes).
CONSISTENCY_MAX = {"double": 1e-9, "float": 1e-4}
#: Floor of the double one-step limit (:func:`one_step_threshold`).
DOUBLE_ONE_STEP_MAX = 1e-12
DISCRETIZATION_MAX = 0.05
EXIT_PASS, EXIT_FAIL = 0, 3


@dataclass
class VerifyResult:
    """Everything a verification run found; :attr:`report` is the ``verify.json`` document."""

    report: dict
    loop: LoopResult | None = None
    reference: np.ndarray | None = None
    u_python: np.ndarray | None = None
    u_reference: np.ndarray | None = None
    without: np.ndarray | None = None
    scenario: Scenario | None = None
    states: np.ndarray | None = None
    one_step: np.ndarray | None = None


def find_design(m: Manifest, design=None):
    """The design a GENDIR was generated from, as its document object, and its path.

    Looked for, unless given, as ``GENDIR/<file>`` (the copy ``codegen`` writes) and, for
    directories written before the copy existed, ``GENDIR/../<file>``, with ``<file>`` the
    manifest's ``design.file``; it must have the manifest's ``design.sha256``.

    Raises
    ------
    SpecError
    """
    from cpgdesign.design.documents import load_design

    if design is not None:
        cands = [Path(design)]
    else:
        fname = m.design_file or "design.json"
        cands = [m.gendir / fname, m.gendir.parent / fname]
    for p in cands:
        if p.is_file():
            import hashlib

            data = p.read_bytes()
            if m.design_sha256 and hashlib.sha256(data).hexdigest() != m.design_sha256 and design is None:
                continue
            return load_design(p), p
    where = " or ".join(str(p) for p in cands)
    raise SpecError(f"{m.gendir}: the design it was generated from was not found ({where} with sha256 "
                    f"{(m.design_sha256 or '?')[:12]}...)")


# ----------------------------------------------------------------------------- metrics
def tracking_error(t, z, window: Window, sc: Scenario, z0: float = 1.0) -> float:
    """``tracking_error`` over a window (see the module notes)."""
    sel = (t >= window.t0 - 1e-12) & (t <= window.t1 + 1e-12)
    if window.target == "z_d":
        zd, _, _ = sc.reference(t[sel])
        return float(np.sum((z[sel] - zd) ** 2) / np.sum(zd**2))
    if window.target == "settled":
        return float(np.sum(z[sel] ** 2) / (sel.sum() * z0**2))
    q = z[sel] @ sc.z_modal
    ts = t[sel]
    basis = np.column_stack([np.sin(window.omega * ts), np.cos(window.omega * ts)])
    c, *_ = np.linalg.lstsq(basis, q, rcond=None)
    phi = math.atan2(c[1], c[0])
    target = window.amplitude * np.sin(window.omega * ts + phi)
    return float(np.sum((q - target) ** 2) / np.sum(target**2))


def window_metrics(res: LoopResult, sc: Scenario, window: Window) -> dict:
    """``tracking_error``, ``effort_ratio`` and rms forces over one window."""
    t = res.t
    sel = (t >= window.t0 - 1e-12) & (t <= window.t1 + 1e-12)
    z0 = float(np.abs(sc.xp0[:sc.n]).max() or 1.0)
    out = {"window": [window.t0, window.t1], "target": window.target,
           "tracking_error": tracking_error(t, res.z, window, sc, z0=z0),
           "u_rms": float(np.sqrt(np.mean(res.u[sel] ** 2)))}
    if window.target == "settled":  # peak |z| of the two halves of the window, relative to z(0)
        zs = np.abs(res.z[sel]).max(axis=1)
        half = zs.size // 2
        out["settle_change"] = float(abs(zs[:half].max() - zs[half:].max()) / z0)
        out["peak"] = float(zs.max() / z0)
    if sc.has_human:
        v_o = np.asarray(sc.v_without.map(int(sel.sum()))(t[sel][None, :]), dtype=float).T
        v_o = v_o.reshape(int(sel.sum()), sc.n)
        _, zd_dot, _ = sc.reference(t[sel])
        out["effort_ratio"] = float(np.mean(res.v[sel] ** 2) / np.mean(v_o**2))
        out["power_ratio"] = float(np.mean(np.sum(zd_dot * res.v[sel], axis=1))
                                   / np.mean(np.sum(zd_dot * v_o, axis=1)))
        out["v_rms"] = float(np.sqrt(np.mean(np.sum(res.v[sel] ** 2, axis=1))))
        out["v_o_rms"] = float(np.sqrt(np.mean(np.sum(v_o**2, axis=1))))
    else:
        out["effort_ratio"] = None
        out["power_ratio"] = None
    return out


def one_step_threshold(real: str, n_instructions: int) -> float:
    """The ``max_rel_error`` limit of one step (see the module notes).

    Parameters
    ----------
    real : {"double", "float"}
    n_instructions : int
        Instructions of the step Function (``casadi.Function.n_instructions``), an upper
        bound on the rounded operations between ``(x_k, z_k)`` and ``(x_{k+1}, u_k)``.

    Returns
    -------
    float
        float: ``n_instructions 2^-24``; double: ``max(1e-12, n_instructions 2^-53)``.
    """
    if real == "float":
        return n_instructions * 2.0**-24
    return max(DOUBLE_ONE_STEP_MAX, n_instructions * 2.0**-53)


def _component_rel(c: np.ndarray, ref: np.ndarray) -> tuple[float, int]:
    """``max_i max_k |c_ki - ref_ki| / max_k |ref_ki|`` (a zero column: absolute) and the worst row ``k``."""
    if c.size == 0:
        return 0.0, -1
    scale = np.abs(ref).max(axis=0)
    scale[scale == 0] = 1.0
    err = np.abs(c - ref) / scale
    if not np.all(np.isfinite(err)):
        return float("nan"), int(np.argmax(~np.isfinite(err).all(axis=1)))
    k = int(np.argmax(err.max(axis=1)))
    return float(err[k].max()), k


def one_step_error(dc, z, states, u, status, reinit: int | None = None) -> dict:
    """The generated C's step against the toolkit's step from the C's own state (``max_rel_error``).

    At every sample the C's state ``x_k`` and its input ``z_k`` (rounded to
    ``<name>_real``, as the C read it) are fed to :meth:`DiscreteController.step`
    (double precision, with the C's guards and saturation); its ``(x_{k+1}, u_k)`` is
    compared with the C's.  Errors are relative per component to the component's largest
    toolkit value over the run (the convention of ``tests/codegen_c_test.py``); ``x_0``
    (after ``<name>_init``) is compared with the design's initial state too.

    Parameters
    ----------
    dc : DiscreteController
    z : ndarray (N, nz)
        Inputs the C was fed.
    states : ndarray (N + 1, nx)
        The C's states ``x_0 .. x_N`` (:attr:`~.drivers.HostController.states`).
    u : ndarray (N, nz)
        The C's outputs.
    status : ndarray (N,)
        The C's step statuses.
    reinit : int, optional
        The sample before whose step the C was re-initialised (its input state is then
        the C's initial state ``x_0``).

    Returns
    -------
    dict
        ``max_rel_error`` (the larger of ``state`` and ``output``), ``state``,
        ``output``, ``worst_sample``, ``status_mismatch`` (samples whose status differs
        from the toolkit's) and ``per_sample`` (ndarray (N,): the relative error of
        ``(x_{k+1}, u_k)`` per sample, for the plot).
    """
    z = _as_real(np.asarray(z, dtype=float).reshape(-1, dc.nz), dc.real)
    N = len(z)
    states = np.asarray(states, dtype=float)
    if states.shape != (N + 1, dc.nx) or not np.all(np.isfinite(states)):
        return {"max_rel_error": None, "state": None, "output": None, "worst_sample": None,
                "status_mismatch": None, "note": "the C's states are missing or not finite",
                "per_sample": None}
    xk = states[:-1].copy()
    if reinit is not None and 0 <= reinit < N:
        xk[reinit] = states[0]
    xn, up = (np.asarray(v, dtype=float).T for v in dc.step_function.map(N)(xk.T, z.T))
    xn, up = xn.reshape(N, dc.nx), up.reshape(N, dc.nz)
    st = np.where(np.any(np.abs(up) > dc.u_max, axis=1), 8, 0)  # SATURATED: the only fault-free bit
    up = np.clip(up, -dc.u_max, dc.u_max)
    odd = np.nonzero((np.asarray(status) != 0) | ~np.all(np.isfinite(z), axis=1)
                     | ~np.all(np.isfinite(xn), axis=1) | ~np.all(np.isfinite(up), axis=1))[0]
    for k in odd:  # faults: the guarded step, sample by sample
        xn[k], up[k], st[k] = dc.step(xk[k], z[k])
    x_ref = np.vstack([_as_real(dc.x0, dc.real)[None, :], xn])
    uc = np.asarray(u, dtype=float).reshape(N, dc.nz)
    ex, kx = _component_rel(states, x_ref)
    eu, ku = _component_rel(uc, up)
    sx, su = np.abs(x_ref).max(axis=0), np.abs(up).max(axis=0)
    sx[sx == 0], su[su == 0] = 1.0, 1.0
    per = np.maximum((np.abs(states[1:] - xn) / sx).max(axis=1), (np.abs(uc - up) / su).max(axis=1))
    worst = max(ex, eu) if np.isfinite(ex) and np.isfinite(eu) else float("nan")
    where = None  # the step k whose result differs most (-1: x_0 after init), None for an exact match
    if not worst == 0.0:
        where = kx - 1 if not eu > ex else ku
    return {"max_rel_error": worst if np.isfinite(worst) else None, "state": ex, "output": eu,
            "worst_sample": where,
            "status_mismatch": int(np.sum(st != np.asarray(status))), "per_sample": per}


def switch_on_metrics(res: LoopResult, sc: Scenario) -> dict:
    """The force transient when the controller is switched on (``sc.switch_on``).

    ``switch_on_peak_force`` is the largest applied ``|u|`` over the first period after
    the switch; ``switch_on_peak_ratio`` divides it by the steady force amplitude, the
    largest ``|u|`` over the headline window (the last 10 periods).  Also reported: the
    force step at the switch (``|u|`` of the first applied sample, the amplifier's jump
    from 0), the largest ``|v|`` in the first period after the switch against the steady
    ``|v|`` amplitude, and the largest tracking deviation ``|z - z_d|`` over the first
    period relative to the amplitude of ``z_d``.

    Returns
    -------
    dict
    """
    t, u, v = res.t, np.abs(res.u).max(axis=1), np.abs(res.v).max(axis=1)
    head = sc.windows[0]
    period = 2 * math.pi / _omega_of(sc)
    after = (t >= sc.switch_on - 1e-12) & (t < sc.switch_on + period - 1e-12)
    steady = (t >= head.t0 - 1e-12) & (t <= head.t1 + 1e-12)
    zd, _, _ = sc.reference(t)
    dev = np.abs(res.z - zd).max(axis=1)
    k_on = int(np.argmax(after))
    return {"t": sc.switch_on, "window": [sc.switch_on, sc.switch_on + period],
            "switch_on_peak_force": float(u[after].max()),
            "steady_force_amplitude": float(u[steady].max()),
            "switch_on_peak_ratio": float(u[after].max() / u[steady].max()),
            "force_step": float(u[k_on]),
            "force_step_ratio": float(u[k_on] / u[steady].max()),
            "human_peak_force": float(v[after].max()),
            "human_steady_amplitude": float(v[steady].max()),
            "human_peak_ratio": float(v[after].max() / v[steady].max()),
            "peak_tracking_deviation": float(dev[after].max() / np.abs(zd[steady]).max())}


def _omega_of(sc: Scenario) -> float:
    """Frequency of ``z_d`` (the largest FFT peak of the reference over the headline window)."""
    w = sc.windows[0]
    if np.isfinite(w.omega):
        return float(w.omega)
    t = np.linspace(w.t0, w.t1, 4096, endpoint=False)
    zd, _, _ = sc.reference(t)
    spec = np.abs(np.fft.rfft(zd - zd.mean(axis=0), axis=0)).sum(axis=1)
    return 2 * math.pi * float(np.fft.rfftfreq(t.size, t[1] - t[0])[1 + int(np.argmax(spec[1:]))])


def _rel(a, b) -> float:
    scale = float(np.max(np.abs(b))) if np.size(b) else 0.0
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(scale, np.finfo(float).tiny))


def aligned_error(res: LoopResult, zc: np.ndarray, sc: Scenario) -> tuple[float, float]:
    """Phase-aligned relative error of an autonomous oscillation, and the final phase shift.

    Per block of one natural period (of the plant phase in force), the continuous run is
    shifted by the whole number of samples that best matches the block (cross-correlation
    by FFT, within half a period); the error is ``max |z_C - z_cont(shifted)|_inf`` over
    the block, relative to ``max |z_cont|_inf`` of the run.

    Returns
    -------
    error : float
    phase : float
        Shift of the last block times its natural frequency (rad).
    """
    t, z = res.t, res.z
    dt = t[1] - t[0]
    scale = float(np.abs(zc).max())
    worst, phase = 0.0, 0.0
    k, shift = 0, 0
    w_est = None
    while k < t.size:
        w = sc.natural_omega(t[k])
        if not np.isfinite(w):  # a free oscillation of unknown frequency: the reference's FFT peak
            if w_est is None:
                q = zc[:, 0] - zc[:, 0].mean()
                spec = np.abs(np.fft.rfft(q[q.size // 2:]))
                f = np.fft.rfftfreq(q.size - q.size // 2, dt)
                w_est = 2 * np.pi * f[1 + int(np.argmax(spec[1:]))]
            w = w_est
        L = max(8, int(round(2 * np.pi / w / dt)))
        reach = L // 4  # search a quarter period around the previous block's shift
        if t.size - (k + L) < L // 2:  # a short tail joins the last block
            L = t.size - k
        lo, hi = max(0, k + shift - reach), min(t.size, k + shift + L + reach)
        zm = np.ones(sc.n) if sc.z_modal is None else sc.z_modal
        blk = z[k:k + L] @ zm
        ref = zc[lo:hi] @ zm
        m = len(ref) - len(blk) + 1
        if m < 1:
            break
        n_fft = 1 << int(np.ceil(np.log2(len(ref) + len(blk))))
        corr = np.fft.irfft(np.fft.rfft(ref, n_fft) * np.conj(np.fft.rfft(blk, n_fft)), n_fft)[:m]
        c2 = np.concatenate([[0.0], np.cumsum(ref**2)])
        sse = (c2[len(blk):len(blk) + m] - c2[:m]) - 2 * corr  # + sum blk^2, the same for every shift
        best = int(np.argmin(sse))
        seg = zc[lo + best: lo + best + len(blk)]
        worst = max(worst, float(np.abs(z[k:k + len(seg)] - seg).max()) / scale)
        shift = lo + best - k
        phase = shift * dt * w
        k += L
    return worst, phase


def _python_outputs(dc, z: np.ndarray, status: np.ndarray, reinit: int | None = None) -> np.ndarray:
    """The toolkit's discrete controller on the input sequence ``z`` (saturated like the C), open loop.

    ``reinit``: restart from the initial state before this sample's step (as the C was).
    """
    if reinit is not None and 0 < reinit < len(z):
        return np.vstack([_python_outputs(dc, z[:reinit], status[:reinit]),
                          _python_outputs(dc, z[reinit:], status[reinit:])])
    if status.any():  # faults: the step with its guards, sample by sample
        return dc.simulate(z)[1]
    acc = dc.step_function.mapaccum("replay", len(z))
    _, u = acc(dc.x0, z.T)
    return np.clip(np.asarray(u, dtype=float).T.reshape(len(z), -1), -dc.u_max, dc.u_max)


def _continuous(sc: Scenario, doc: dict, dc, t: np.ndarray):
    X0 = np.concatenate([sc.xp0, dc.x0])
    if doc.controller == "rio":
        loop, out = rio_reference_loop(sc, {k: float(getattr(doc.params, k)) for k in ("g", "h", "mu", "varpi")})
    elif doc.controller == "rio_modal":
        loop, out = rio_multi_reference_loop(sc, doc)
    else:
        import casadi as ca

        cont = dc.continuous
        loop = controller_loop_function(sc, cont.f, cont.h)
        X = ca.SX.sym("X", loop.size1_in(0))
        tt = ca.SX.sym("t")
        p = ca.SX.sym("p", loop.size1_in(2))
        out = ca.Function("u", [X, tt, p], [cont.h(X[2 * sc.n:], X[:sc.n])])
    return simulate_continuous(sc, loop, X0, t, out)


def _without_controller(sc: Scenario, t: np.ndarray) -> np.ndarray:
    """``z`` of the same scenario with no controller (``u = 0``; the human's feedforward without ``u_d``)."""
    import casadi as ca
    from dataclasses import replace

    zero = ca.Function("zero_f", [ca.SX.sym("x", 1), ca.SX.sym("z", sc.n)], [ca.SX.zeros(1)])
    zero_h = ca.Function("zero_h", [ca.SX.sym("x", 1), ca.SX.sym("z", sc.n)], [ca.SX.zeros(sc.n)])
    if sc.has_human:
        sc = replace(sc, feedforward=sc.feedforward_without)
    loop = controller_loop_function(sc, zero, zero_h)
    X, _ = simulate_continuous(sc, loop, np.concatenate([sc.xp0, [0.0]]), t)
    return X[:, :sc.n]


# ----------------------------------------------------------------------------- the run
def verify(gendir, target: str = "host", scenario: str | None = None, build_dir=None, design=None,
           with_without: bool = True) -> VerifyResult:
    """Verify a generated controller (see the module notes); no files but the build cache.

    Parameters
    ----------
    gendir : path
        Output of ``cpgdesign codegen`` (``manifest.json``, ``<name>.c``, ``<name>.h``).
    target : {"host", "qemu-cortex-m4"}
    scenario : str, optional
        Default ``"nominal"``.
    build_dir : path, optional
        Build cache (default: a new temporary directory).
    design : path, optional
        The design.json (default: found next to GENDIR, :func:`find_design`).
    with_without : bool
        Also simulate the scenario without the controller (for the plots).

    Returns
    -------
    VerifyResult

    Raises
    ------
    SpecError
        Bad input: no manifest, unknown target or scenario, missing toolchain, no design.
    """
    import tempfile

    from cpgdesign.codegen import CodegenSettings, discrete_controller

    if target not in TARGETS:
        raise SpecError(f"--target: must be one of {', '.join(TARGETS)} (got {target!r})")
    m = read_manifest(gendir)
    toolchain(target)
    doc, design_path = find_design(m, design)
    sc = build_scenario(scenario, doc)
    if sc.n != m.nz:
        raise SpecError(f"--scenario {sc.name}: {sc.n}-DOF scenario for a controller with nz = {m.nz}")
    settings = CodegenSettings(real=m.real, dt=m.dt, substeps=m.substeps, u_max=m.u_max)
    dc = discrete_controller(doc, settings, str(design_path))
    build_dir = Path(build_dir) if build_dir is not None else Path(tempfile.mkdtemp(prefix="cpgdesign-verify-"))
    timings = {}
    report = {"pass": False, "target": target, "scenario": sc.name, "max_rel_error": None,
              "discretization_error": None, "tracking_error": None, "effort_ratio": None}
    report.update(name=m.name, controller=m.controller, real=m.real, dt=m.dt, t_end=sc.t_end,
                  samples=int(math.floor(sc.t_end / m.dt + 1e-9)) + 1, scenario_description=sc.description,
                  scenario_source=sc.source, design=str(design_path))
    failed = []
    tic = time.perf_counter()
    try:
        host = HostController(m, build_dir)
        reinit = sc.reset_sample(m.dt)
        trace = [host.state()]

        def recorded_step(z):
            if len(trace) - 1 == reinit:
                host.init()
            out = host.step(z)
            trace.append(host.state())
            return out

        res = simulate_sampled(sc, recorded_step, m.dt)
        states = np.array(trace)
        z_fed = res.z
        warnings = host.warnings
        if target == "qemu-cortex-m4":
            q = QemuController(m, build_dir)
            u_q, st_q = q.run(res.z, reinit=reinit)
            res_q = simulate_forced(sc, u_q, m.dt)
            res_q.status = st_q
            cons = _rel(res_q.z, res.z)
            report["qemu"] = {"machine": "mps2-an386", "loop_consistency": cons,
                              "host_vs_qemu_max_rel_error": _rel(u_q, res.u_c),
                              "host_vs_qemu_state_rel_error": _rel(q.states, states),
                              "bit_identical_to_host": bool(np.array_equal(u_q, res.u_c)
                                                            and np.array_equal(q.states, states))}
            warnings += q.warnings
            if cons > CONSISTENCY_MAX[m.real]:
                failed.append(f"qemu loop_consistency {cons:.3g} > {CONSISTENCY_MAX[m.real]:g}")
            res, states = res_q, q.states
    except BuildError as exc:
        report["failed"] = [f"build: {str(exc).splitlines()[0]}"]
        report["build_error"] = str(exc)
        return VerifyResult(report=report, scenario=sc)
    timings["closed_loop"] = time.perf_counter() - tic
    report["build_warnings"] = warnings
    if warnings.strip():
        failed.append("build: compiler warnings with the strict flags")
    bad = res.status != 0
    report["status_counts"] = {"nonzero_steps": int(bad.sum()),
                               **{k: int(np.sum((res.status & v) != 0)) for k, v in m.status_bits.items()}}
    if bad.any() or not np.all(np.isfinite(res.z)):
        failed.append(f"status: {int(bad.sum())} steps with a nonzero status")

    tic = time.perf_counter()
    finite = np.all(np.isfinite(res.z))
    one = one_step_error(dc, np.nan_to_num(z_fed), states, res.u_c, res.status, reinit)
    one_per_sample = one.pop("per_sample")
    report["max_rel_error"] = one["max_rel_error"]
    report["one_step"] = one
    rel_max = one_step_threshold(m.real, dc.step_function.n_instructions())
    if report["max_rel_error"] is None or report["max_rel_error"] > rel_max:
        failed.append(f"max_rel_error {report['max_rel_error']} > {rel_max:g} (one step from the C's state)")
    if one["status_mismatch"]:
        failed.append(f"status: {one['status_mismatch']} steps whose status differs from the toolkit's step")
    u_py = _python_outputs(dc, _as_real(np.nan_to_num(z_fed), m.real), res.status, reinit)
    report["replay_rel_error"] = _rel(res.u_c, u_py) if finite else None
    timings["python_step"] = time.perf_counter() - tic

    tic = time.perf_counter()
    Xc, uc = _continuous(sc, doc, dc, res.t)
    zc = Xc[:, :sc.n]
    if sc.autonomous and finite:
        report["discretization_error"], report["discretization_phase_drift"] = aligned_error(res, zc, sc)
    else:
        report["discretization_error"] = _rel(res.z, zc) if finite else None
    report["discretization_force_error"] = _rel(res.u, uc) if finite else None
    timings["continuous_reference"] = time.perf_counter() - tic
    if report["discretization_error"] is None or report["discretization_error"] > DISCRETIZATION_MAX:
        failed.append(f"discretization_error {report['discretization_error']} > {DISCRETIZATION_MAX:g}")

    windows = {}
    for w in sc.windows:
        windows[w.name] = window_metrics(res, sc, w) if finite else {"tracking_error": None, "effort_ratio": None}
        wm = windows[w.name]
        lim = sc.checks.get("tracking_max")
        if lim is not None and (wm["tracking_error"] is None or not wm["tracking_error"] <= lim):
            failed.append(f"tracking_error[{w.name}] {wm['tracking_error']} > {lim:g}")
        if w.target == "settled":
            if not wm.get("settle_change", np.inf) <= sc.checks["settle_max"]:
                failed.append(f"settled[{w.name}]: peak changes by {wm.get('settle_change')} z(0)")
            if not wm.get("peak", np.inf) <= sc.checks["bound"]:
                failed.append(f"bounded[{w.name}]: peak {wm.get('peak')} z(0) > {sc.checks['bound']:g}")
        if (sc.has_human and "effort_max" in sc.checks
                and w.name in sc.checks.get("effort_windows", [w.name])):
            if wm["effort_ratio"] is None or not wm["effort_ratio"] < sc.checks["effort_max"]:
                failed.append(f"effort_ratio[{w.name}] {wm['effort_ratio']} >= {sc.checks['effort_max']:g}")
    head = windows[sc.windows[0].name]
    report["tracking_error"] = head["tracking_error"]
    report["effort_ratio"] = head["effort_ratio"]
    report["power_ratio"] = head.get("power_ratio")
    report["windows"] = windows
    if sc.switch_on is not None and finite:
        report["switch_on"] = switch_on_metrics(res, sc)
        if sc.name == "physical_load":  # the other policy: the controller kept running (host, same real)
            from .scenarios import physical_load_scenario

            sc_run = physical_load_scenario(doc, running=True)
            host_run = HostController(m, build_dir)
            res_run = simulate_sampled(sc_run, host_run.step, m.dt)
            report["switch_on_running"] = {**switch_on_metrics(res_run, sc_run),
                                           **{k: window_metrics(res_run, sc_run, w)["tracking_error"]
                                              for k, w in [("tracking_error", sc_run.windows[0])]}}
        report.update({k: report["switch_on"][k] for k in ("switch_on_peak_force", "switch_on_peak_ratio")})
        lim = sc.checks.get("switch_on_max")
        if lim is not None and not report["switch_on_peak_ratio"] <= lim:
            failed.append(f"switch_on_peak_ratio {report['switch_on_peak_ratio']:.3g} > {lim:g}")

    if target == "host":
        tic = time.perf_counter()
        try:
            san = SanitizedHarness(m, build_dir)
            u_s, st_s = san.run(np.nan_to_num(res.z), reinit=reinit)
            rep = san.report
            same = bool(np.array_equal(u_s, res.u_c) and np.array_equal(st_s, res.status)
                        and np.array_equal(san.states, states))
            san_one = one_step_error(dc, np.nan_to_num(z_fed), san.states, u_s, st_s, reinit)["max_rel_error"]
            report["sanitizer"] = {"clean": rep.clean, "returncode": rep.returncode, "same_outputs": same,
                                   "max_rel_error_vs_ctypes": _rel(u_s, res.u_c), "one_step_rel_error": san_one,
                                   "null_status": rep.null_status, "nan_status": rep.nan_status,
                                   "report": rep.stderr[-2000:]}
            ok = (rep.clean and _rel(u_s, res.u_c) <= CONSISTENCY_MAX[m.real]
                  and san_one is not None and san_one <= rel_max
                  and rep.null_status == m.status_bits.get("BAD_ARGUMENT", 16)
                  and rep.nan_status == m.status_bits.get("NONFINITE_INPUT", 1))
            if not ok:
                failed.append("sanitizer: harness not clean or its outputs/guards differ")
        except BuildError as exc:
            report["sanitizer"] = {"clean": False, "error": str(exc)}
            failed.append("sanitizer: " + str(exc).splitlines()[0])
        timings["sanitizer"] = time.perf_counter() - tic

    without = _without_controller(sc, res.t) if with_without and finite else None
    report["thresholds"] = {"max_rel_error": rel_max, "step_instructions": dc.step_function.n_instructions(),
                            "discretization_error": DISCRETIZATION_MAX,
                            **sc.checks}
    report["timings_s"] = timings
    report["failed"] = failed
    report["pass"] = not failed
    return VerifyResult(report=report, loop=res, reference=zc, u_python=u_py, u_reference=uc, without=without,
                        scenario=sc, states=states, one_step=one_per_sample)


def _plot(vr: VerifyResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cpgdesign.design.figures.common import save_figure

    res, sc = vr.loop, vr.scenario
    t = res.t
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    zd, _, _ = sc.reference(t)
    for i in range(sc.n):
        ax[0].plot(t, res.z[:, i], lw=1, label=f"z{i + 1} (generated C)" if sc.n > 1 else "z (generated C)")
    if sc.has_human:
        ax[0].plot(t, zd[:, 0], "k--", lw=0.8, label="z_d")
    if vr.without is not None:
        ax[0].plot(t, vr.without[:, 0], color="0.6", lw=0.8, label="z without controller")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[0].set_ylabel("z")
    ax[0].set_title(f"{vr.report['name']}: scenario {sc.name}, target {vr.report['target']}, "
                    f"{'PASS' if vr.report['pass'] else 'FAIL'}")
    ax[1].plot(t, res.u[:, 0], lw=1, label="u applied (generated C)")
    ax[1].plot(t, vr.u_reference[:, 0], "k--", lw=0.7, label="u (continuous design)")
    ax[1].legend(loc="upper right", fontsize=8)
    ax[1].set_ylabel("u")
    if sc.has_human:
        v_o = np.asarray(sc.v_without.map(t.size)(t[None, :]), dtype=float).ravel()
        ax[2].plot(t, res.v[:, 0], lw=1, label="v with controller")
        ax[2].plot(t, v_o, color="0.5", lw=0.8, label="v_o without (eq. 3)")
        ax[2].legend(loc="upper right", fontsize=8)
    else:
        ax[2].text(0.5, 0.5, "no human (v = 0)", transform=ax[2].transAxes, ha="center")
    ax[2].set_ylabel("v")
    scale = max(float(np.max(np.abs(vr.u_python[:, 0]))), 1e-300)
    replay = np.abs(res.u_c[:, 0] - vr.u_python[:, 0]) / scale
    floor = 1e-17  # below double rounding: an exact match is drawn at the floor
    ax[3].semilogy(t, np.maximum(replay, floor), lw=0.6, color="0.6", label="open-loop replay (u, relative)")
    if vr.one_step is not None:
        ax[3].semilogy(t, np.maximum(vr.one_step, floor), lw=0.8, label="one step from the C's state (max_rel_error)")
    ax[3].axhline(vr.report["thresholds"]["max_rel_error"], color="C3", lw=0.8, ls="--", label="limit")
    ax[3].set_ylim(bottom=floor / 2)
    ax[3].legend(loc="upper right", fontsize=8)
    ax[3].set_ylabel("C vs toolkit step")
    ax[3].set_xlabel("t (s)")
    for w in sc.windows:
        for a in ax[:3]:
            a.axvspan(w.t0, w.t1, color="C2", alpha=0.06)
    return save_figure(fig, path, dpi=110)




def run_verify(gendir, out_dir, target: str = "host", scenario: str | None = None, design=None) -> int:
    """The ``cpgdesign verify`` command: verify, write ``verify.json`` and ``verify.png`` into ``out_dir``.

    Parameters
    ----------
    gendir : path
        Output of ``cpgdesign codegen``.
    out_dir : path
        Directory to write into (created if missing; the CLI passes its stage directory).
        The build cache is ``out_dir/build``.
    target : {"host", "qemu-cortex-m4"}
    scenario : str, optional
        Default ``"nominal"``.
    design : path, optional
        The design.json, if not next to ``gendir``.

    Returns
    -------
    int
        0 all pass conditions hold, 3 some do not (``verify.json`` ``failed`` says which).

    Raises
    ------
    SpecError
        Bad input (exit 2 at the command line).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    vr = verify(gendir, target=target, scenario=scenario, build_dir=out / "build", design=design)
    if vr.loop is not None:
        _plot(vr, out / "verify.png")
    VerifyDocument.parse(vr.report, "verify.json").write(out / VerifyDocument.FILE)
    r = vr.report
    fmt = lambda v: "null" if v is None else f"{v:.3g}"  # noqa: E731
    print(f"verify {r['name']} [{r['target']}, {r['scenario']}]: {'pass' if r['pass'] else 'FAIL'}; "
          f"max_rel_error {fmt(r['max_rel_error'])}, discretization_error {fmt(r['discretization_error'])}, "
          f"tracking_error {fmt(r['tracking_error'])}, effort_ratio {fmt(r['effort_ratio'])}"
          + ("" if r["pass"] else f"; failed: {'; '.join(r['failed'])}"), file=sys.stderr)
    return EXIT_PASS if r["pass"] else EXIT_FAIL

"""The metrics of a verification run: one step against the toolkit, tracking, effort, switch-on.

Every function here takes arrays or a :class:`~cpgdesign.verification.cosim.LoopResult`
and returns numbers or a dict of numbers; none builds, runs or writes anything.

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
  loop (2.21)+(2.26) :func:`cpgdesign.design.rio.modal.procedure.closed_loop_multi_function` for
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
* the switch-on transient (a scenario with a switch-on reports it through its
  :meth:`~cpgdesign.verification.scenarios.ScenarioDefinition.extra_metrics`): see
  :func:`switch_on_metrics` (the first period) and :func:`switch_on_span_metrics` (up to
  the headline window).
"""

from __future__ import annotations

import math

import numpy as np

from .cosim import LoopResult, Scenario, Window
from .drivers import _as_real

__all__ = ["tracking_error", "window_metrics", "window_failures", "one_step_error", "switch_on_metrics",
           "soft_start_gains", "switch_on_span_metrics", "switch_time", "tracking_deviation",
           "aligned_error", "replay_outputs", "rel_error", "reference_omega"]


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
    sel = res.window(window.t0, window.t1)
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


def window_failures(sc: Scenario, window: Window, wm: dict) -> list[str]:
    """The scenario's limits (:attr:`~.cosim.Scenario.checks`) that ``wm`` of ``window`` breaks.

    ``tracking_max`` in every window; for a ``"settled"`` window ``settle_max`` (peak
    change between its halves, relative to ``z(0)``) and ``bound`` (peak ``|z| / z(0)``);
    with a human ``effort_max`` (strict) in the windows named by ``effort_windows``
    (default all).

    Parameters
    ----------
    sc : Scenario
    window : Window
    wm : dict
        :func:`window_metrics` of the window (``None`` values when the run was not finite).

    Returns
    -------
    list of str
        One line per broken limit, naming the window.
    """
    out = []
    lim = sc.checks.get("tracking_max")
    if lim is not None and (wm["tracking_error"] is None or not wm["tracking_error"] <= lim):
        out.append(f"tracking_error[{window.name}] {wm['tracking_error']} > {lim:g}")
    if window.target == "settled":
        if not wm.get("settle_change", np.inf) <= sc.checks["settle_max"]:
            out.append(f"settled[{window.name}]: peak changes by {wm.get('settle_change')} z(0)")
        if not wm.get("peak", np.inf) <= sc.checks["bound"]:
            out.append(f"bounded[{window.name}]: peak {wm.get('peak')} z(0) > {sc.checks['bound']:g}")
    if sc.has_human and "effort_max" in sc.checks and window.name in sc.checks.get("effort_windows", [window.name]):
        if wm["effort_ratio"] is None or not wm["effort_ratio"] < sc.checks["effort_max"]:
            out.append(f"effort_ratio[{window.name}] {wm['effort_ratio']} >= {sc.checks['effort_max']:g}")
    return out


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


def one_step_error(dc, z, states, u, status, reinit: int | None = None, full_states=None) -> dict:
    """The generated C's step against the toolkit's step from the C's own state (``max_rel_error``).

    At every sample the C's state ``x_k`` and its input ``z_k`` (rounded to
    ``<name>_real``, as the C read it) are fed to :meth:`DiscreteController.step`
    (double precision, with the C's guards and saturation); its ``(x_{k+1}, u_k)`` is
    compared with the C's.  Errors are relative per component to the component's largest
    toolkit value over the run (the convention of ``tests/codegen/codegen_c_test.py``); ``x_0``
    (after ``<name>_init``) is compared with the design's initial state too.

    A step with a nonzero status (the envelope acted: an input rejected, a force saturated
    or slew-limited, a FAULT latched and its ramp) depends on the envelope's memory
    (``<name>_state``'s ``z_good``, ``u_last``, ``fault``, ``ramp``, ...), not on ``x``
    alone.  With ``full_states`` (the C's whole struct, the host library's
    :attr:`~.drivers.HostController.full_states`) those steps are replayed with
    :meth:`~cpgdesign.codegen.discrete.DiscreteController.step_state` from it, and the
    comparison is exact there too; without it (the sanitizer harness and QEMU record ``x``
    alone) they are replayed from ``x`` by
    :meth:`~cpgdesign.codegen.discrete.DiscreteController.step`, which is exact only where
    the envelope did not act, and ``at_status_zero`` says what the error is on the other
    steps.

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
    full_states : list of ControllerState, optional
        The C's whole state after init and after each step (``N + 1``).

    Returns
    -------
    dict
        ``max_rel_error`` (the larger of ``state`` and ``output``), ``state``,
        ``output``, ``worst_sample``, ``status_mismatch`` (samples whose status differs
        from the toolkit's), ``status_steps`` (samples with a nonzero status),
        ``at_status_zero`` (``max_rel_error`` over ``x_0`` and the samples with status 0
        alone), ``replayed_from`` (``"full_state"`` or ``"x"``: what the nonzero-status
        steps were replayed from) and ``per_sample`` (ndarray (N,): the relative error of
        ``(x_{k+1}, u_k)`` per sample, for the plot).
    """
    z = _as_real(np.asarray(z, dtype=float).reshape(-1, dc.nz), dc.real)
    N = len(z)
    states = np.asarray(states, dtype=float)
    if states.shape != (N + 1, dc.nx) or not np.all(np.isfinite(states)):
        return {"max_rel_error": None, "state": None, "output": None, "worst_sample": None,
                "status_mismatch": None, "status_steps": int(np.sum(np.asarray(status) != 0)), "at_status_zero": None,
                "replayed_from": None, "note": "the C's states are missing or not finite", "per_sample": None}
    xn, up, st = _toolkit_steps(dc, z, states, status, reinit, full_states)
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
    zero = np.asarray(status).ravel() == 0
    x0_err = float((np.abs(states[0] - x_ref[0]) / sx).max())
    at_zero = max(x0_err, float(per[zero].max())) if zero.any() else x0_err
    return {"max_rel_error": worst if np.isfinite(worst) else None, "state": ex, "output": eu,
            "worst_sample": where,
            "status_mismatch": int(np.sum(st != np.asarray(status))), "status_steps": int(np.sum(~zero)),
            "at_status_zero": at_zero if np.isfinite(at_zero) else None,
            "replayed_from": "x" if full_states is None else "full_state", "per_sample": per}


def _toolkit_steps(dc, z, states, status, reinit, full_states) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The toolkit's step from each of the C's states (:func:`one_step_error`): ``(x_{k+1}, u_k, status_k)``.

    All samples at once (``casadi.Function.map``) with the soft start and the saturation, then the
    samples where the envelope acted one by one: from the C's whole state when ``full_states`` is
    given, else from ``x`` (:meth:`~cpgdesign.codegen.discrete.DiscreteController.step`).
    """
    N = len(z)
    xk = states[:-1].copy()
    if reinit is not None and 0 <= reinit < N and not dc.engage_keeps_state:
        xk[reinit] = states[0]  # <name>_engage is <name>_init for this controller
    xn, up = (np.asarray(v, dtype=float).T for v in dc.step_function.map(N)(xk.T, z.T))
    xn, up = xn.reshape(N, dc.nx), up.reshape(N, dc.nz)
    soft, gains = soft_start_gains(dc, status, reinit)
    if gains is not None:
        up = up * gains[:, None]
    st = np.where(np.any(np.abs(up) > dc.u_max, axis=1), 8, 0)  # SATURATED: the only fault-free bit
    up = np.clip(up, -dc.u_max, dc.u_max)
    odd = np.nonzero((np.asarray(status) != 0) | ~np.all(np.isfinite(z), axis=1)
                     | ~np.all(np.isfinite(xn), axis=1) | ~np.all(np.isfinite(up), axis=1))[0]
    for k in odd:  # the envelope acted: the guarded step, sample by sample
        if full_states is None:
            xn[k], up[k], st[k] = dc.step(xk[k], z[k], soft=int(soft[k]))
        else:
            nxt, up[k], st[k] = dc.step_state(dc.engage_state(full_states[k]) if k == reinit else full_states[k], z[k])
            xn[k] = nxt.x
    return xn, up, st


#: Status bits of a step that does not count in the soft start (it returns before the force is computed).
_NOT_COUNTED = ("NONFINITE_STATE", "NONFINITE_OUTPUT", "BAD_ARGUMENT", "FAULT")


def soft_start_gains(dc, status, reinit: int | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """The soft start's counter and factor at every step of a run, from the steps' statuses.

    ``<name>_state.soft`` is 0 after ``<name>_init`` (sample 0, and ``reinit``) and counts
    up by one at every step that computes a force (no :data:`_NOT_COUNTED` bit) until
    ``max(soft_start, offset_arm)`` (it is the offset test's clock too); the force of step ``k`` is the controller's output times
    ``1 - exp(-soft_k rate)`` while ``soft_k < soft_start`` (the operations of
    :meth:`~cpgdesign.codegen.discrete.DiscreteController.step_state`, in double).

    Parameters
    ----------
    dc : DiscreteController
    status : array_like (N,)
        The steps' statuses.
    reinit : int, optional
        The sample before whose step the controller was re-initialised.

    Returns
    -------
    soft : ndarray (N,) of int
        The counter at the start of each step.
    gains : ndarray (N,) or None
        The factor of each step (None without a soft start).
    """
    from cpgdesign.codegen.discrete import STATUS_BITS

    status = np.asarray(status, dtype=int).ravel()
    n, rate = dc.envelope.soft_start, dc.envelope.soft_start_rate
    skip = sum(STATUS_BITS[b] for b in _NOT_COUNTED)
    cap = max(n, int(getattr(dc.envelope, "offset_arm", 0)))
    # the counted steps before each step (a running count capped at cap is the capped count), from 0 or reinit
    before = np.concatenate([[0], np.cumsum((status & skip) == 0)])[:-1]
    if reinit is not None and 0 <= reinit < status.size:
        before[reinit:] -= before[reinit]
    soft = np.minimum(before, cap).astype(int)
    if n == 0:
        return soft, None
    table = np.array([1.0 - math.exp(-float(c) * rate) for c in range(n)] + [1.0])  # libm's exp, as the C's
    return soft, table[np.minimum(soft, n)]


def tracking_deviation(z: np.ndarray, zd: np.ndarray, steady: np.ndarray) -> np.ndarray:
    """``|z - z_d|`` per sample relative to the amplitude, the worst DOF: ``max_i |z_i - z_d,i| / a_i``.

    ``a_i`` is the largest ``|z_d,i|`` over the samples ``steady`` (the headline window); a DOF
    whose target does not move there (``a_i = 0``) is measured against the largest ``a_i``.
    With one DOF this is ``|z - z_d| / a``.

    Parameters
    ----------
    z, zd : ndarray (N, n)
    steady : ndarray (N,) of bool

    Returns
    -------
    ndarray (N,)
    """
    amp = np.abs(zd[steady]).max(axis=0)
    amp = np.where(amp > 0, amp, amp.max())
    return (np.abs(z - zd) / amp).max(axis=1)


def switch_time(sc: Scenario) -> float:
    """When the controller's force is switched on: the first phase with ``assist = 1`` after one with 0.

    Raises
    ------
    ValueError
        The scenario has no switch-on.
    """
    for before, ph in zip(sc.phases, sc.phases[1:]):
        if before.assist == 0.0 and ph.assist == 1.0:
            return float(ph.t)
    raise ValueError(f"scenario {sc.name}: no phase switches the controller's force on")


def switch_on_metrics(res: LoopResult, sc: Scenario) -> dict:
    """The force transient when the controller is switched on (:func:`switch_time`).

    ``switch_on_peak_force`` is the largest applied ``|u|`` over the first period after
    the switch; ``switch_on_peak_ratio`` divides it by the steady force amplitude, the
    largest ``|u|`` over the headline window (the last 10 periods).  Also reported: the
    force step at the switch (``|u|`` of the first applied sample, the amplifier's jump
    from 0), the largest ``|v|`` in the first period after the switch against the steady
    ``|v|`` amplitude, and the largest tracking deviation ``|z - z_d|`` over the first
    period relative to the amplitude of ``z_d`` (:func:`tracking_deviation`: per DOF, the
    worst).

    Returns
    -------
    dict
    """
    t, u, v = res.t, np.abs(res.u).max(axis=1), np.abs(res.v).max(axis=1)
    head = sc.windows[0]
    period = 2 * math.pi / reference_omega(sc)
    t_on = switch_time(sc)
    after = res.window(t_on, t_on + period, closed=False)
    steady = res.window(head.t0, head.t1)
    zd, _, _ = sc.reference(t)
    dev = tracking_deviation(res.z, zd, steady)
    k_on = int(np.argmax(after))
    return {"t": t_on, "window": [t_on, t_on + period],
            "switch_on_peak_force": float(u[after].max()),
            "steady_force_amplitude": float(u[steady].max()),
            "switch_on_peak_ratio": float(u[after].max() / u[steady].max()),
            "force_step": float(u[k_on]),
            "force_step_ratio": float(u[k_on] / u[steady].max()),
            "human_peak_force": float(v[after].max()),
            "human_steady_amplitude": float(v[steady].max()),
            "human_peak_ratio": float(v[after].max() / v[steady].max()),
            "peak_tracking_deviation": float(dev[after].max())}


def switch_on_span_metrics(res: LoopResult, sc: Scenario, t1: float) -> dict:
    """The whole switch-on transient, from the switch (:func:`switch_time`) to ``t1``: tracking and force steps.

    ``peak_tracking_deviation`` is the largest ``|z - z_d|`` over ``[t_on, t1)``
    relative to the amplitude of ``z_d`` (its largest ``|z_d|`` over the headline
    window; per DOF, the worst: :func:`tracking_deviation`), at ``t_peak_deviation``.
    The force steps are per sample of the applied
    force: ``force_step`` from 0 (the amplifier off before the switch) to the first
    applied sample, ``peak_force_change`` the largest ``|u_k - u_(k-1)|`` over the span
    and ``steady_force_change`` the largest over the headline window (the orbit's own
    change per sample), with their ratio.

    Parameters
    ----------
    res : LoopResult
    sc : Scenario
        With a switch-on.
    t1 : float
        End of the span (s), e.g. the start of the headline window.

    Returns
    -------
    dict
    """
    t, u = res.t, np.abs(res.u).max(axis=1)
    head = sc.windows[0]
    t_on = switch_time(sc)
    span = res.window(t_on, t1, closed=False)
    steady = res.window(head.t0, head.t1)
    zd, _, _ = sc.reference(t)
    dev = tracking_deviation(res.z, zd, steady)
    du = np.abs(np.diff(res.u, axis=0)).max(axis=1)  # du[k] = |u_(k+1) - u_k|
    k_on = int(np.argmax(span))
    k_dev = k_on + int(np.argmax(dev[span]))
    span_du = du[max(k_on - 1, 0):int(np.nonzero(span)[0][-1])]
    steady_du = float(du[np.nonzero(steady)[0][:-1]].max())
    return {"window": [t_on, float(t1)],
            "peak_tracking_deviation": float(dev[k_dev]), "t_peak_deviation": float(t[k_dev]),
            "force_step": float(u[k_on]), "peak_force_change": float(span_du.max()),
            "steady_force_change": steady_du, "force_change_ratio": float(span_du.max() / steady_du),
            "peak_force": float(np.abs(res.u[span]).max()),
            "steady_force_amplitude": float(np.abs(res.u[steady]).max())}


def reference_omega(sc: Scenario) -> float:
    """Frequency of ``z_d`` (the largest FFT peak of the reference over the headline window)."""
    w = sc.windows[0]
    if np.isfinite(w.omega):
        return float(w.omega)
    t = np.linspace(w.t0, w.t1, 4096, endpoint=False)
    zd, _, _ = sc.reference(t)
    spec = np.abs(np.fft.rfft(zd - zd.mean(axis=0), axis=0)).sum(axis=1)
    return 2 * math.pi * float(np.fft.rfftfreq(t.size, t[1] - t[0])[1 + int(np.argmax(spec[1:]))])


def rel_error(a, b) -> float:
    """``max |a - b| / max |b|`` over all entries (the scale floored at the smallest normal double)."""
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



def replay_outputs(dc, z: np.ndarray, status: np.ndarray, reinit: int | None = None) -> np.ndarray:
    """The toolkit's discrete controller on the input sequence ``z`` (saturated like the C), open loop.

    ``reinit``: the switch-on (``<name>_engage``) before this sample's step, as the C had it: the
    soft start again, from the state reached (``engage_keeps_state``) or from the initial state.
    """
    if reinit is not None and 0 < reinit < len(z):
        u1, x1 = _replay(dc, z[:reinit], status[:reinit], dc.x0)
        u2, _ = _replay(dc, z[reinit:], status[reinit:], x1 if dc.engage_keeps_state else dc.x0)
        return np.vstack([u1, u2])
    return _replay(dc, z, status, dc.x0)[0]


def _replay(dc, z: np.ndarray, status: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`replay_outputs` of one stretch from ``x0`` (the soft start from its first sample): ``(u, last x)``."""
    if status.any():  # faults: the step with its guards, sample by sample
        x, u, _ = dc.simulate(z, x0)
        return u, x[-1]
    u, last = _open_loop(dc.step_function, np.asarray(x0, dtype=float), np.asarray(z, dtype=float).reshape(len(z), -1))
    _, gains = soft_start_gains(dc, status)
    if gains is not None:  # the soft start, then the saturation (as the C)
        u = u * gains[:, None]
    return np.clip(u, -dc.u_max, dc.u_max), last


#: Samples per call of the replay's accumulated step (:func:`_open_loop`).
REPLAY_CHUNK = 4096
#: The accumulated steps of the last few steps replayed (:func:`~cpgdesign.design.analysis.batch.derived`).
_ACCUMULATED: dict = {}


def _open_loop(step, x0: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``step`` (``(x, z) -> (x_next, u)``) over the rows of ``z`` from ``x0``: the outputs ``(N, nz)`` and the last
    state, :data:`REPLAY_CHUNK` samples a call of one accumulated step built once per step (a ``mapaccum`` over
    the whole sequence cost more to build than to run); the last chunk padded with zeros, its padding dropped:
    the same steps on the same values."""
    from cpgdesign.design.analysis.batch import derived

    acc = derived(_ACCUMULATED, step, REPLAY_CHUNK, lambda f, n: f.mapaccum("replay", n), size=8)
    (N, nz), x = z.shape, x0
    u = np.empty((N, nz))
    for k0 in range(0, N, REPLAY_CHUNK):
        m = min(REPLAY_CHUNK, N - k0)
        block = np.zeros((REPLAY_CHUNK, nz))
        block[:m] = z[k0:k0 + m]
        xs, us = acc(x, block.T)
        u[k0:k0 + m] = np.asarray(us, dtype=float).T[:m]
        x = np.asarray(xs, dtype=float)[:, m - 1]
    return u, x

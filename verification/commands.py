"""``cpgdesign verify GENDIR [--target host|qemu-cortex-m4] [--scenario NAME] [--out DIR]``.

:func:`run_verify` builds the generated C of ``GENDIR``, closes the loop of a scenario
(:mod:`cpgdesign.verification.scenarios`) with it, compares and writes ``verify.json``
and ``verify.png`` into ``out_dir`` (the caller stages the directory).

What is compared
----------------
* ``max_rel_error``: the generated C against the toolkit's own discrete-time controller
  (:func:`cpgdesign.codegen.discrete_controller`, the CasADi step the C was emitted
  from) fed the same input sequence, the ``z`` samples of the closed-loop run:
  ``max_k |u_C - u_py|_inf / max(max_k |u_py|_inf, tiny)``.
* ``discretization_error``: the closed loop with the C against the continuous-time closed
  loop of the design (the design layer's closed loop (13) for a 1-DOF RIO, the plant with
  the AHO's vector field and output map otherwise; CVODES at 1e-11):
  ``max_k |z_C(t_k) - z_cont(t_k)|_inf / max_k |z_cont(t_k)|_inf`` over the run.
* ``tracking_error``: ``sum |z - z_d|^2 / sum |z_d|^2`` over the headline window (the last
  10 periods; paper Sec. III-C2's average error).  ``z_d = 0`` (free response): ``sum |z|^2
  / (N z(0)^2)`` (and the window must be settled, see the free-response scenario).
  AHO: the first modal coordinate against the natural oscillation of
  amplitude ``alpha`` at the plant's ``omega_n``, phase fitted by least squares.
* ``effort_ratio``: ``mean v^2`` with the controller over ``mean v_o^2`` without it,
  ``v_o`` of (3) (paper Sec. III-C2's average effort); null when there is no human.

Pass conditions (all must hold; ``failed`` lists the ones that do not)
---------------------------------------------------------------------
* ``build``: the C compiles with the strict flags without a warning;
* ``status``: every step returned 0 (no non-finite value, no saturation);
* ``max_rel_error <= MAX_REL_ERROR[real]``: double ``1e-9`` (the C performs the CasADi
  operations in CasADi's order, only ``libm`` may differ by an ulp, damped by the loop);
  float ``1e-4`` (a step's rounding, about ``n_ops 2^-24 ~ 1e-5`` of the signal, is
  not amplified by an entrained, stable loop; measured: below 2e-5 on the bundled designs;
  for an AHO, whose phase is neutral, ``samples 2^-23``, :func:`max_rel_threshold`);
* ``discretization_error <= DISCRETIZATION_MAX`` (``0.05``): sampling, hold and the
  one-sample delay move the closed loop by less than 5 % (about 1 % at 1 ms on the
  bundled designs, halving with ``dt``);
* the scenario's own limits (:attr:`~.cosim.Scenario.checks`): ``tracking_error <=
  1e-3`` in every window (the loop stabilizes ``z_d``: rms error below 3 % of rms
  ``z_d``) and ``effort_ratio < 1`` in every window with a human (the controller
  reduces the effort, the purpose of the device); free response: settled and bounded
  (:mod:`~.scenarios` ``paper_fig2``); AHO: ``tracking_error <= 1e-2``;
* host target: the sanitizer harness runs clean, its outputs equal the ctypes outputs
  (same code, same inputs) and the guards answer ``BAD_ARGUMENT`` to a null pointer and
  ``NONFINITE_INPUT`` to a NaN;
* QEMU target: the emulator runs a whole input sequence at once (the harness has it
  compiled in), so the closed loop is first run with the host build of the same ``real``,
  its ``z`` samples are fed to the emulated Cortex-M4F, and the plant is driven by the
  target's forces (:func:`~.cosim.simulate_forced`); every metric is taken on that run.
  ``loop_consistency``, the relative distance of that run's ``z`` from the ``z`` fed, must
  be ``<= MAX_REL_ERROR[real]``: then the target's forces reproduce the closed loop they
  were computed in, to the comparison's own tolerance (0 when the target is bit-identical
  to the host; the newlib and glibc ``tanhf`` may differ by an ulp).
* AHO (an autonomous oscillation, whose phase is neutral: sampling shifts it once and
  the shift is kept forever): ``discretization_error`` is taken per natural period after
  the best time shift of the continuous run (:func:`aligned_error`); the shift is
  reported as ``discretization_phase_drift`` (rad).
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.output import json_safe

from .build import BuildError, Manifest, read_manifest, toolchain
from .cosim import (LoopResult, Scenario, Window, controller_loop_function, rio_reference_loop,
                    simulate_continuous, simulate_forced, simulate_sampled)
from .drivers import HostController, QemuController, SanitizedHarness
from .scenarios import build_scenario

__all__ = ["run_verify", "verify", "find_design", "VerifyResult", "MAX_REL_ERROR", "DISCRETIZATION_MAX",
           "max_rel_threshold", "aligned_error",
           "TARGETS", "window_metrics", "tracking_error", "EXIT_PASS", "EXIT_FAIL"]

TARGETS = ("host", "qemu-cortex-m4")
MAX_REL_ERROR = {"double": 1e-9, "float": 1e-4}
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


def find_design(m: Manifest, design=None) -> tuple[dict, Path]:
    """The design.json a GENDIR was generated from.

    Looked for, unless given, as ``GENDIR/<file>`` and ``GENDIR/../<file>`` with ``<file>``
    the manifest's ``design.file``; it must have the manifest's ``design.sha256``.

    Raises
    ------
    SpecError
    """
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
            try:
                return json.loads(data.decode("utf-8")), p
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise SpecError(f"{p}: not JSON ({exc})") from None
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
    out = {"window": [window.t0, window.t1], "target": window.target,
           "tracking_error": tracking_error(t, res.z, window, sc, z0=float(np.abs(sc.xp0[:sc.n]).max() or 1.0)),
           "u_rms": float(np.sqrt(np.mean(res.u[sel] ** 2)))}
    if window.target == "settled":  # peak |z| of the two halves of the window, relative to z(0)
        z0 = float(np.abs(sc.xp0[:sc.n]).max() or 1.0)
        zs = np.abs(res.z[sel]).max(axis=1)
        half = zs.size // 2
        out["settle_change"] = float(abs(zs[:half].max() - zs[half:].max()) / z0)
        out["peak"] = float(zs.max() / z0)
    if sc.has_human:
        v_o = np.asarray(sc.v_without.map(int(sel.sum()))(t[sel][None, :]), dtype=float).T
        out["effort_ratio"] = float(np.mean(res.v[sel] ** 2) / np.mean(v_o**2))
        out["v_rms"] = float(np.sqrt(np.mean(res.v[sel] ** 2)))
        out["v_o_rms"] = float(np.sqrt(np.mean(v_o**2)))
    else:
        out["effort_ratio"] = None
    return out


def max_rel_threshold(real: str, sc: Scenario, samples: int) -> float:
    """The ``max_rel_error`` limit: :data:`MAX_REL_ERROR`, for a float AHO at least ``samples 2^-23``.

    An autonomous oscillation's phase is neutral: each sample's float rounding along it is
    not damped, so the float run drifts from the double one by up to about one float
    epsilon per sample (the bound of the codegen tests, ``tests/codegen_c_test.py``).
    """
    if real == "float" and sc.autonomous:
        return max(MAX_REL_ERROR[real], samples * 2.0**-23)
    return MAX_REL_ERROR[real]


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


def _python_outputs(dc, z: np.ndarray, status: np.ndarray) -> np.ndarray:
    """The toolkit's discrete controller on the input sequence ``z`` (saturated like the C)."""
    if status.any():  # faults: the step with its guards, sample by sample
        return dc.simulate(z)[1]
    acc = dc.step_function.mapaccum("replay", len(z))
    _, u = acc(dc.x0, z.T)
    return np.clip(np.asarray(u, dtype=float).T.reshape(len(z), -1), -dc.u_max, dc.u_max)


def _continuous(sc: Scenario, doc: dict, dc, t: np.ndarray):
    X0 = np.concatenate([sc.xp0, dc.x0])
    if doc["controller"] == "rio" and sc.n == 1:
        loop, out = rio_reference_loop(sc, {k: float(doc["params"][k]) for k in ("g", "h", "mu", "varpi")})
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
        res = simulate_sampled(sc, host.step, m.dt)
        warnings = host.warnings
        if target == "qemu-cortex-m4":
            q = QemuController(m, build_dir)
            u_q, st_q = q.run(res.z)
            res_q = simulate_forced(sc, u_q, m.dt)
            res_q.status = st_q
            cons = _rel(res_q.z, res.z)
            report["qemu"] = {"machine": "mps2-an386", "loop_consistency": cons,
                              "host_vs_qemu_max_rel_error": _rel(u_q, res.u),
                              "bit_identical_to_host": bool(np.array_equal(u_q, res.u))}
            warnings += q.warnings
            if cons > MAX_REL_ERROR[m.real]:
                failed.append(f"qemu loop_consistency {cons:.3g} > {MAX_REL_ERROR[m.real]:g}")
            res = res_q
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
    u_py = _python_outputs(dc, np.nan_to_num(res.z), res.status)
    report["max_rel_error"] = _rel(res.u, u_py) if finite else None
    timings["python_replay"] = time.perf_counter() - tic
    rel_max = max_rel_threshold(m.real, sc, res.t.size)
    if report["max_rel_error"] is None or report["max_rel_error"] > rel_max:
        failed.append(f"max_rel_error {report['max_rel_error']} > {rel_max:g}")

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
        if sc.has_human and "effort_max" in sc.checks:
            if wm["effort_ratio"] is None or not wm["effort_ratio"] < sc.checks["effort_max"]:
                failed.append(f"effort_ratio[{w.name}] {wm['effort_ratio']} >= {sc.checks['effort_max']:g}")
    head = windows[sc.windows[0].name]
    report["tracking_error"] = head["tracking_error"]
    report["effort_ratio"] = head["effort_ratio"]
    report["windows"] = windows

    if target == "host":
        tic = time.perf_counter()
        try:
            san = SanitizedHarness(m, build_dir)
            u_s, st_s = san.run(np.nan_to_num(res.z))
            rep = san.report
            same = bool(np.array_equal(u_s, res.u) and np.array_equal(st_s, res.status))
            report["sanitizer"] = {"clean": rep.clean, "returncode": rep.returncode, "same_outputs": same,
                                   "max_rel_error_vs_ctypes": _rel(u_s, res.u), "null_status": rep.null_status,
                                   "nan_status": rep.nan_status, "report": rep.stderr[-2000:]}
            ok = (rep.clean and _rel(u_s, res.u) <= MAX_REL_ERROR[m.real]
                  and rep.null_status == m.status_bits.get("BAD_ARGUMENT", 16)
                  and rep.nan_status == m.status_bits.get("NONFINITE_INPUT", 1))
            if not ok:
                failed.append("sanitizer: harness not clean or its outputs/guards differ")
        except BuildError as exc:
            report["sanitizer"] = {"clean": False, "error": str(exc)}
            failed.append("sanitizer: " + str(exc).splitlines()[0])
        timings["sanitizer"] = time.perf_counter() - tic

    without = _without_controller(sc, res.t) if with_without and finite else None
    report["thresholds"] = {"max_rel_error": rel_max, "discretization_error": DISCRETIZATION_MAX,
                            **sc.checks}
    report["timings_s"] = timings
    report["failed"] = failed
    report["pass"] = not failed
    return VerifyResult(report=report, loop=res, reference=zc, u_python=u_py, u_reference=uc, without=without,
                        scenario=sc)


def _plot(vr: VerifyResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    ax[1].plot(t, res.u[:, 0], lw=1, label="u (generated C)")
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
    err = np.abs(res.u[:, 0] - vr.u_python[:, 0])
    scale = max(float(np.max(np.abs(vr.u_python[:, 0]))), 1e-300)
    floor = 1e-17 * scale  # below double rounding of u: an exact match is drawn at the floor
    ax[3].semilogy(t, np.maximum(err, floor), lw=0.8)
    ax[3].set_ylim(bottom=floor / 2)
    ax[3].set_ylabel("|u_C - u_py|")
    ax[3].set_xlabel("t (s)")
    for w in sc.windows:
        for a in ax[:3]:
            a.axvspan(w.t0, w.t1, color="C2", alpha=0.06)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path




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
    (out / "verify.json").write_text(json.dumps(json_safe(vr.report), indent=2) + "\n", encoding="utf-8")
    r = vr.report
    fmt = lambda v: "null" if v is None else f"{v:.3g}"  # noqa: E731
    print(f"verify {r['name']} [{r['target']}, {r['scenario']}]: {'pass' if r['pass'] else 'FAIL'}; "
          f"max_rel_error {fmt(r['max_rel_error'])}, discretization_error {fmt(r['discretization_error'])}, "
          f"tracking_error {fmt(r['tracking_error'])}, effort_ratio {fmt(r['effort_ratio'])}"
          + ("" if r["pass"] else f"; failed: {'; '.join(r['failed'])}"), file=sys.stderr)
    return EXIT_PASS if r["pass"] else EXIT_FAIL

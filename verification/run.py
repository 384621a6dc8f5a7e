"""``verify``: build the generated C, close the loop of a scenario with it, measure and check.

:func:`verify` builds the C of a generated directory (:mod:`.build`), closes the loop of
the scenario (:mod:`.scenarios`) with it on the settings' target (:mod:`.drivers`,
:mod:`.cosim`), compares it with the toolkit's discrete-time controller and the
continuous-time design (:mod:`.metrics`, :mod:`.references`) and returns a
:class:`VerifyResult` whose :attr:`~VerifyResult.document` is ``verify.json``
(:mod:`.report`).  It writes nothing but the build cache and prints nothing; the scenario
enters only through the hooks of its :class:`~.scenario_base.ScenarioDefinition`.

Nothing of GENDIR is believed before it is checked (:mod:`.trust`): every file of the
manifest's ``files`` and the design copy must have their recorded sha256, and the
header's ``nx``, ``nz``, real type, defines and API must be the manifest's, before anything
is built (bad input, :class:`~cpgdesign.design.errors.SpecError`: exit 2).

Pass conditions (all must hold; ``failed`` lists the ones that do not)
---------------------------------------------------------------------
* ``object``: the controller's object, compiled for the host and (QEMU runs) for the
  Cortex-M4F, has no symbol in ``.data`` / ``.bss`` / common (no mutable global) and no
  undefined reference to the heap, stdio or process control (:func:`~.trust.object_failures`);
* ``build``: the C compiles with the strict flags without a warning;
* ``status``: every step returned 0 (no non-finite value, no saturation, no FAULT), and the
  toolkit's step gives the same status from the C's state; the failed line names the bits set
  with their counts (:func:`~.report.status_phrase`: FAULT, SATURATED, INPUT_REJECTED, then the
  others), as the one-line summary does first;
* ``max_rel_error <= one_step_threshold(real, n)`` (:func:`~.settings.one_step_threshold`, ``n``
  the step Function's instruction count, an upper bound on the rounded operations of
  one step): float ``n 2^-24`` (each operation rounds by at most ``2^-24`` relative to
  its result, and the results are bounded by the run's largest values, the bound of
  ``tests/codegen/codegen_c_test.py``; about ``8e-6`` for the 140 instructions of a 1-DOF RIO,
  measured ``1e-7 .. 2e-7``); double ``max(1e-12, n 2^-53)`` (the C performs the
  CasADi SX operations in CasADi's order, so only ``libm`` may differ, by an ulp: ``n
  2^-53`` is below ``4e-14`` for the bundled designs; ``1e-12`` leaves room for a
  ``libm`` ulp seen through a few operations; measured 0 on the host);
* ``discretization_error <= discretization_max`` (:class:`~.settings.VerifySettings`, ``0.05``): sampling, hold and the
  one-sample delay move the closed loop by less than 5 % (about 1 % at 1 ms on the
  bundled designs, halving with ``dt``);
* the scenario's own limits (:attr:`~.cosim.Scenario.checks`): ``tracking_error <=
  1e-3`` in every window (the loop stabilizes ``z_d``: rms error below 3 % of rms
  ``z_d``) and ``effort_ratio < 1`` in every window with a human (or those named by
  ``effort_windows``; not before a switch-on, where the human works alone); free
  response: settled and bounded; AHO: ``tracking_error <= 1e-2``
  (:func:`~.metrics.window_failures`); and the checks a scenario adds
  (:meth:`~.scenario_base.ScenarioDefinition.extra_failures`, e.g. a switch-on peak);
* ``max_rel_error`` is taken from the C's whole state (``<name>_state``, envelope memory
  included) on the host, so it is exact at steps where the envelope acted too; a target that
  records ``x`` alone (QEMU, the sanitizer harness) is exact only at the steps with status 0,
  and an error found only at the nonzero-status steps is said to be that (the ``status``
  line is then the cause);
* host target: the sanitizer harness runs clean, its outputs and states equal the
  ctypes ones (same code, same inputs), its one-step error is within the limit, and the
  guards answer ``BAD_ARGUMENT`` to a null pointer and ``INPUT_REJECTED`` to a NaN; each
  failed check has its own line (:func:`sanitizer_failures`);
* QEMU target: the emulator runs a whole input sequence at once (the harness has it
  compiled in), so the closed loop is first run with the host build of the same ``real``,
  its ``z`` samples are fed to the emulated Cortex-M4F, and the plant is driven by the
  target's forces (:func:`~.cosim.simulate_forced`); every metric is taken on that run,
  the one-step error on the target's own states and the ``z`` it was fed.
* FMU target: GENDIR's ``<name>.fmu`` (``codegen --fmu``, its sha256 the manifest's) passes
  FMPy's validation and closes the scenario's loop itself, stepped by FMPy one ``doStep`` of
  dt per sample (:class:`~.fmu.FmuController`); every metric is taken on that run, the
  one-step error on the FMU's own states (its locals ``x``).  Its ``loop_consistency``
  against the host library's loop must be ``<= consistency_max[real]``
  (``bit_identical_to_host`` is reported: same C, same compiler and flags).
  ``loop_consistency``, the relative distance of that run's ``z`` from the ``z`` fed, must
  be ``<= consistency_max[real]`` (double ``1e-9``, float ``1e-4``): then the target's
  forces reproduce the closed loop they were computed in (0 when the target is
  bit-identical to the host; the newlib and glibc ``tanhf`` may differ by an ulp).
* AHO (an autonomous oscillation, whose phase is neutral: sampling shifts it once and
  the shift is kept forever): ``discretization_error`` is taken per natural period after
  the best time shift of the continuous run (:func:`~.metrics.aligned_error`); the shift is
  reported as ``discretization_phase_drift`` (rad).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cpgdesign.codegen.targets import CORTEX_M4F, FMU, HOST, QEMU_MACHINE
from cpgdesign.design.documents import VerifyDocument, load_design
from cpgdesign.design.errors import SpecError

from .build import (BuildError, Manifest, build_host_object, build_m4_object, read_manifest, symbol_tool,
                    toolchain)
from .cosim import LoopResult, Scenario, simulate_forced, simulate_sampled
from .drivers import HostController, QemuController, SanitizedHarness, StateTrace, _as_real
from .metrics import aligned_error, one_step_error, rel_error, replay_outputs, window_metrics
from .references import continuous_reference, without_controller
from .report import Findings, build_failure_document, report_header, status_phrase, verify_document
from .scenario_base import ScenarioDefinition, ScenarioRun
from .scenarios import scenario_definition
from .settings import PROOF_TARGET, VerifySettings
from .envelope_drive import drive_envelope, offset_margin
from .trust import check_generated, find_design_copy, object_failures
from .trust_envelope import certificate_failures, check_envelope_derivation, check_records

__all__ = ["verify", "VerifyResult", "find_design", "sanitizer_failures", "closed_loop"]


@dataclass
class VerifyResult:
    """Everything a verification run found.

    Attributes
    ----------
    document : VerifyDocument
        ``verify.json``.
    loop : LoopResult or None
        The closed loop every metric was taken on (None: the C did not build).
    reference : ndarray or None
        ``z`` of the continuous-time closed loop at the samples.
    u_python : ndarray or None
        The toolkit's step replayed open loop on the ``z`` the C was fed.
    u_reference : ndarray or None
        Force of the continuous-time closed loop.
    without : ndarray or None
        ``z`` without the controller (``with_without``).
    scenario : Scenario or None
    states : ndarray or None
        The C's states ``x_0 .. x_N``.
    one_step : ndarray or None
        One-step error per sample.
    """

    document: VerifyDocument
    loop: LoopResult | None = None
    reference: np.ndarray | None = None
    u_python: np.ndarray | None = None
    u_reference: np.ndarray | None = None
    without: np.ndarray | None = None
    scenario: Scenario | None = None
    states: np.ndarray | None = None
    one_step: np.ndarray | None = None

    @property
    def report(self) -> dict:
        """``verify.json`` as the JSON object written (:meth:`VerifyDocument.to_dict`)."""
        return self.document.to_dict()


def find_design(m: Manifest, design=None):
    """The design a GENDIR was generated from, as its document object, and its path.

    Looked for, unless given, as ``GENDIR/<file>`` (the copy ``codegen`` writes) and, for
    directories written before the copy existed, ``GENDIR/../<file>``, with ``<file>`` the
    manifest's ``design.file``; the one found must have the manifest's ``design.sha256``
    (:func:`~.trust.find_design_copy`).

    Parameters
    ----------
    m : Manifest
    design : path, optional
        Used as given, without the sha256 check.

    Returns
    -------
    doc : DesignDocument
    path : Path

    Raises
    ------
    SpecError
        Not found, or the copy found was edited (names the file).
    """
    if design is not None:
        p = Path(design)
        return load_design(p), p
    p = find_design_copy(m)
    return load_design(p), p


# ----------------------------------------------------------------------------- the parts of a run
@dataclass(frozen=True)
class _Setup:
    """The checked inputs of a run: manifest, design, scenario, the toolkit's controller, settings."""

    manifest: Manifest
    design: object
    design_path: Path
    definition: ScenarioDefinition
    scenario: Scenario
    dc: object
    settings: VerifySettings
    build_dir: Path
    reruns: dict = field(default_factory=dict)

    @property
    def reinit(self) -> int | None:
        """The sample before whose step the controller is re-initialised, or None."""
        return self.scenario.reset_sample(self.manifest.dt)

    @property
    def one_step_limit(self) -> float:
        """The ``max_rel_error`` limit of this controller."""
        return self.settings.one_step_limit(self.manifest.real, self.dc.step_function.n_instructions())


@dataclass(frozen=True)
class _Loop:
    """A closed loop with the C: the run (the target's), the C's states, the ``z`` it was fed, compiler warnings
    and, on the host, the C's whole state at every sample."""

    loop: LoopResult
    states: np.ndarray
    z_fed: np.ndarray
    warnings: str
    full_states: StateTrace | None = None  # the whole struct, where the driver can read it (the host library)
    host: HostController | None = None  # the host library the loop ran on (reused by the envelope drive)

    @property
    def finite(self) -> bool:
        """True when the plant stayed finite (else the metrics are null)."""
        return bool(np.all(np.isfinite(self.loop.z)))


def _prepare(gendir, settings: VerifySettings, design) -> _Setup:
    """Read and check the inputs (manifest, toolchain, design, scenario); no build yet."""
    from cpgdesign.codegen import CodegenSettings, discrete_controller

    m = read_manifest(gendir)
    check_records(m, check_generated(m))  # the sha256 of every file, the header and the records against the manifest
    toolchain(_built_by(settings.target))
    if settings.target == FMU.name:  # GENDIR's FMU exists and is the one codegen wrote
        from .fmu import fmu_path

        fmu_path(m)
    for target in _object_targets(settings.target):
        symbol_tool(target)
    doc, design_path = find_design(m, design)
    check_envelope_derivation(m, doc, str(design_path))
    definition = scenario_definition(doc.controller, settings.scenario)
    configure = getattr(definition, "configured", None)  # a definition that reads the run's settings (rig)
    if configure is not None:
        definition = configure(settings, m.dt)
    elif settings.rig is not None:
        raise SpecError(f"--rig: only the rig scenario reads a [rig] table (scenario {settings.scenario!r})")
    # the settings the C was generated with, envelope overrides included
    dc = discrete_controller(doc, CodegenSettings.from_manifest(m.document), str(design_path))
    if m.engage_keeps_state != dc.engage_keeps_state:  # a manifest without envelope.engage: init (older C)
        raise SpecError(f"{m.gendir / 'manifest.json'}: envelope.engage is "
                        f"{m.engage or 'init'!r}, the "
                        f"design's is {'keep_state' if dc.engage_keeps_state else 'init'} (regenerate the C)")
    definition = definition.for_controller(dc)  # its soft start and engage: the scenarios measure after the ramp
    sc = definition.build(doc)
    if sc.n != m.nz:
        raise SpecError(f"--scenario {sc.name}: {sc.n}-DOF scenario for a controller with nz = {m.nz}")
    if settings.target == FMU.name and sc.reset_sample(m.dt) is not None:  # refused before anything is built
        from .fmu import check_fmu_switch_on

        check_fmu_switch_on(m, f"scenario {sc.name}")
    build_dir = settings.build_dir or Path(tempfile.mkdtemp(prefix="cpgdesign-verify-"))
    return _Setup(m, doc, design_path, definition, sc, dc, settings, build_dir)


def _host_loop(setup: _Setup, sc: Scenario) -> _Loop:
    """The scenario ``sc`` closed with the host library (ctypes), the C's state recorded at every sample."""
    from .loop import host_loop

    host = HostController(setup.manifest, setup.build_dir)
    res, full = host_loop(sc, host, setup.manifest.dt)
    return _Loop(res, full.member("x").reshape(len(full), -1), res.z_meas, host.warnings, full, host)


def _rerun(setup: _Setup, sc: Scenario) -> LoopResult:
    """Another scenario closed with the host library (each scenario object once: the result is kept)."""
    key = id(sc)
    if key not in setup.reruns:
        setup.reruns[key] = (sc, _host_loop(setup, sc).loop)  # sc kept alive: its id is the key
    return setup.reruns[key][1]


def _on_qemu(setup: _Setup, host: _Loop, found: Findings) -> _Loop:
    """The host loop's ``z`` fed to the emulated Cortex-M4F, the plant driven by its forces."""
    m = setup.manifest
    q = QemuController(m, setup.build_dir)
    u_q, st_q = q.run(host.z_fed, engage=setup.reinit)
    res_q = simulate_forced(setup.scenario, u_q, m.dt)
    res_q.status = st_q
    cons = rel_error(res_q.z, host.loop.z)
    found.add(qemu={"machine": QEMU_MACHINE, "loop_consistency": cons,
                    "host_vs_qemu_max_rel_error": rel_error(u_q, host.loop.u_c),
                    "host_vs_qemu_state_rel_error": rel_error(q.states, host.states),
                    "bit_identical_to_host": bool(np.array_equal(u_q, host.loop.u_c)
                                                  and np.array_equal(q.states, host.states))})
    lim = setup.settings.consistency_max[m.real]
    if cons > lim:
        found.fail(f"qemu loop_consistency {cons:.3g} > {lim:g}")
    return _Loop(res_q, q.states, host.z_fed, host.warnings + q.warnings)


def _on_fmu(setup: _Setup, host: _Loop, found: Findings) -> _Loop:
    """The scenario's closed loop stepped through GENDIR's FMU with FMPy (one ``doStep`` of dt per sample)."""
    from .fmu import FmuController

    m = setup.manifest
    fmu = FmuController(m, setup.build_dir)
    try:
        trace = [fmu.state()]

        def recorded_step(z):
            if len(trace) - 1 == setup.reinit:
                fmu.engage()
            out = fmu.step(z)
            trace.append(fmu.state())
            return out

        res = simulate_sampled(setup.scenario, recorded_step, m.dt)
    finally:
        fmu.close()
    states = np.array(trace)
    same = bool(np.array_equal(res.u_c, host.loop.u_c) and np.array_equal(res.status, host.loop.status)
                and np.array_equal(states, host.states))
    cons = rel_error(res.z, host.loop.z)
    found.add(fmu={"file": fmu.path.name, "fmi_version": fmu.model_description.fmiVersion,
                   "validation_problems": fmu.problems, "loop_consistency": cons,
                   "host_vs_fmu_max_rel_error": rel_error(res.u_c, host.loop.u_c),
                   "host_vs_fmu_state_rel_error": rel_error(states, host.states), "bit_identical_to_host": same})
    if fmu.problems:
        found.fail(f"fmu: FMPy validation: {fmu.problems[0]}")
    lim = setup.settings.consistency_max[m.real]
    if not cons <= lim:
        found.fail(f"fmu loop_consistency {cons:.3g} > {lim:g}")
    return _Loop(res, states, res.z_meas, host.warnings + fmu.warnings)


def _sanitizer(setup: _Setup, cl: _Loop, found: Findings) -> None:
    """The ASan/UBSan harness on the same inputs: clean, the same outputs, the guards' answers."""
    m, dc, res = setup.manifest, setup.dc, cl.loop
    try:
        san = SanitizedHarness(m, setup.build_dir)
        u_s, st_s = san.run(np.nan_to_num(cl.z_fed), engage=setup.reinit)
    except BuildError as exc:
        found.add(sanitizer={"clean": False, "error": str(exc)})
        found.fail("sanitizer: " + str(exc).splitlines()[0])
        return
    rep = san.report
    same = bool(np.array_equal(u_s, res.u_c) and np.array_equal(st_s, res.status)
                and np.array_equal(san.states, cl.states))
    one = one_step_error(dc, np.nan_to_num(cl.z_fed), san.states, u_s, st_s, setup.reinit)
    vs_ctypes = rel_error(u_s, res.u_c)
    found.add(sanitizer={"clean": rep.clean, "returncode": rep.returncode, "same_outputs": same,
                         "max_rel_error_vs_ctypes": vs_ctypes, "one_step_rel_error": one["max_rel_error"],
                         "one_step_at_status_zero": one["at_status_zero"], "status_steps": one["status_steps"],
                         "null_status": rep.null_status, "nan_status": rep.nan_status, "report": rep.stderr[-2000:]})
    found.fail(*sanitizer_failures(rep, vs_ctypes, one, setup.settings.consistency_max[m.real], setup.one_step_limit,
                                   m.status_bits))


def _only_at_status_steps(one: dict, limit: float) -> bool:
    """True when a one-step error (:func:`~.metrics.one_step_error`) replayed from ``x`` alone exceeds ``limit``
    at the nonzero-status steps only (where ``x`` does not decide the step: the envelope's memory does)."""
    err, zero = one["max_rel_error"], one.get("at_status_zero")
    return bool(one.get("replayed_from") == "x" and one.get("status_steps") and zero is not None
                and zero <= limit and not (err is not None and err <= limit))


def sanitizer_failures(rep, vs_ctypes: float, one: dict, consistency: float, limit: float,
                       status_bits: dict) -> list[str]:
    """The sanitizer harness's failed checks, each by its own cause (empty: every check holds).

    Parameters
    ----------
    rep : SanitizerReport
        The harness run.
    vs_ctypes : float
        Relative distance of its outputs from the ctypes library's on the same inputs.
    one : dict
        :func:`~.metrics.one_step_error` on the harness's own states (replayed from ``x``).
    consistency : float
        The largest ``vs_ctypes`` accepted (:attr:`~.settings.VerifySettings.consistency_max`).
    limit : float
        The one-step limit (:meth:`~.settings.VerifySettings.one_step_limit`).
    status_bits : dict
        The manifest's status bits (``BAD_ARGUMENT`` and ``INPUT_REJECTED`` are the guards' answers).

    Returns
    -------
    list of str
        One line per failed check: the harness not clean (its exit code and the sanitizer's first
        report line), its outputs differ from ctypes, its one-step error (or, when it exceeds the
        limit only at nonzero-status steps, that: the loop's ``status`` line is the cause), the
        null-pointer and the NaN guards' answers.
    """
    out = []
    if not rep.clean:
        first = next((ln.strip() for ln in rep.stderr.splitlines()
                      if "Sanitizer" in ln or "runtime error:" in ln), "no complete output")
        out.append(f"sanitizer: harness not clean (exit {rep.returncode}: {first})")
    if not vs_ctypes <= consistency:
        out.append(f"sanitizer: its outputs differ from ctypes' (relative {vs_ctypes:.3g} > {consistency:g})")
    err = one["max_rel_error"]
    if _only_at_status_steps(one, limit):
        who = "sanitizer (clean, outputs as ctypes')" if not out else "sanitizer"
        out.append(f"{who}: its one-step error {err:.3g} is at the "
                   f"{one['status_steps']} nonzero-status steps only, which its recorded x alone does not decide "
                   f"({one['at_status_zero']:.3g} at the others): the cause is the status above")
    elif err is None:
        out.append("sanitizer: one-step error not computed (its states are missing or not finite)")
    elif err > limit:
        out.append(f"sanitizer: one-step error {err:.3g} > {limit:g}")
    bad_arg, rejected = status_bits.get("BAD_ARGUMENT", 16), status_bits["INPUT_REJECTED"]
    if rep.null_status != bad_arg:
        out.append(f"sanitizer: the null-pointer guard answered {rep.null_status}, not BAD_ARGUMENT ({bad_arg})")
    if rep.nan_status != rejected:
        out.append(f"sanitizer: a NaN input was answered {rep.nan_status}, not INPUT_REJECTED ({rejected})")
    return out


#: Per target: the build of the controller's object alone (read by :func:`~.trust.object_failures`).
_OBJECT_BUILDS = {HOST.name: build_host_object, CORTEX_M4F.name: build_m4_object}
#: Targets whose binary the host's toolchain builds (their tools and object are the host's).
_HOST_BUILT = {FMU.name: HOST.name}


def _built_by(target: str) -> str:
    """The toolchain (``verification.build.toolchain`` name) that builds ``target``'s binary."""
    return _HOST_BUILT.get(target, target)


def _object_targets(target: str) -> list[str]:
    """The targets whose object a run checks: the host (every run loads the host library) and the run's own."""
    return list(dict.fromkeys([HOST.name, _built_by(target)]))


def _objects(setup: _Setup, found: Findings) -> None:
    """No mutable global, heap, stdio or process call in the controller's object, per target."""
    for target in _object_targets(setup.settings.target):
        built = _OBJECT_BUILDS[target](setup.manifest, setup.build_dir)
        found.fail(*object_failures(built.path, symbol_tool(target), target))


#: Per target: a second stage of the closed loop (the run every metric is then taken on).
_TARGET_LOOP = {CORTEX_M4F.name: _on_qemu, FMU.name: _on_fmu}
#: Per target: checks of other builds after the metrics, and their timing key.
_TARGET_CHECKS = {HOST.name: ("sanitizer", _sanitizer)}


# ----------------------------------------------------------------------------- measurements
def _status(setup: _Setup, cl: _Loop, found: Findings) -> None:
    """Compiler warnings and the status bits the C returned."""
    found.add(build_warnings=cl.warnings)
    if cl.warnings.strip():
        found.fail("build: compiler warnings with the strict flags")
    bad = cl.loop.status != 0
    counts = {"nonzero_steps": int(bad.sum()), **{k: int(np.sum((cl.loop.status & v) != 0))
                                                  for k, v in setup.manifest.status_bits.items()}}
    found.add(status_counts=counts)
    if bad.any() or not cl.finite:
        found.fail(f"status: {status_phrase(counts)}" if bad.any() else "status: the plant did not stay finite")


def _envelope(setup: _Setup, cl: _Loop, found: Findings) -> None:
    """The certificate records (module notes) and the envelope driven on the host library (:mod:`.envelope_drive`)."""
    found.fail(*certificate_failures(setup.manifest))
    tol = 0.0 if setup.manifest.real == "double" else setup.one_step_limit
    record, failed = drive_envelope(cl.host, setup.dc, cl.z_fed, tol, cl.full_states)
    found.add(envelope_drive=record, offset_margin=offset_margin(cl.full_states, setup.dc.envelope))
    found.fail(*failed)


def _one_step(setup: _Setup, cl: _Loop, found: Findings) -> tuple[np.ndarray | None, np.ndarray]:
    """``max_rel_error`` (one step from the C's state) and the open-loop replay; returns both per sample."""
    res, dc = cl.loop, setup.dc
    z = np.nan_to_num(cl.z_fed)
    one = one_step_error(dc, z, cl.states, res.u_c, res.status, setup.reinit, full_states=cl.full_states)
    per_sample = one.pop("per_sample")
    err, lim = one["max_rel_error"], setup.one_step_limit
    found.add(max_rel_error=err, one_step=one)
    if _only_at_status_steps(one, lim):  # replayed from x alone: the envelope's memory decides those steps
        found.fail(f"max_rel_error {err:.3g} > {lim:g} only at the {one['status_steps']} nonzero-status steps "
                   f"(replayed from the C's x alone; {one['at_status_zero']:.3g} at the others)")
    elif err is None or err > lim:
        found.fail(f"max_rel_error {err} > {lim:g} (one step from the C's state)")
    if one["status_mismatch"] and not _only_at_status_steps(one, lim):
        found.fail(f"status: {one['status_mismatch']} steps whose status differs from the toolkit's step")
    u_py = replay_outputs(dc, _as_real(z, setup.manifest.real), res.status, setup.reinit)
    found.add(replay_rel_error=rel_error(res.u_c, u_py) if cl.finite else None)
    return per_sample, u_py


def _discretization(setup: _Setup, cl: _Loop, found: Findings) -> tuple[np.ndarray, np.ndarray]:
    """``discretization_error`` against the continuous-time design; returns its ``z`` and ``u``."""
    sc, res = setup.scenario, cl.loop
    reference = None if sc.rig is None else sc.rig.reference
    if reference is not None:  # a rig's effects are not discretization: measured on the loop without them
        sc, res = reference, _rerun(setup, reference)
    Xc, uc = continuous_reference(sc, setup.design, setup.dc, res.t)
    zc = Xc[:, :sc.n]
    if sc.autonomous and cl.finite:
        err, drift = aligned_error(res, zc, sc)
        found.add(discretization_phase_drift=drift)
    else:
        err = rel_error(res.z, zc) if cl.finite else None
    # the force applied to the plant: the reference's output gated as the sampled loop's is (assist 0 before a
    # switch-on: the firmware runs, its force is not applied)
    gate = sc.in_force(res.t + setup.dc.dt / 2, lambda ph: ph.assist)
    uc_applied = gate[:, None] * np.asarray(uc, dtype=float).reshape(len(res.t), -1)
    found.add(discretization_error=err, discretization_force_error=rel_error(res.u, uc_applied) if cl.finite else None)
    lim = setup.settings.discretization_max
    if err is None or err > lim:
        found.fail(f"discretization_error {err} > {lim:g}")
    return zc, uc


def _scenario_metrics(setup: _Setup, cl: _Loop, found: Findings) -> None:
    """The windows' metrics, the scenario's own metrics, and the scenario's checks on both."""
    sc, res = setup.scenario, cl.loop
    empty = {"tracking_error": None, "effort_ratio": None}
    windows = {w.name: window_metrics(res, sc, w) if cl.finite else dict(empty) for w in sc.windows}
    extra = {}
    if cl.finite:
        extra = setup.definition.extra_metrics(ScenarioRun(setup.design, sc, res, lambda other: _rerun(setup, other)))
    head = windows[sc.windows[0].name]
    found.add(tracking_error=head["tracking_error"], effort_ratio=head["effort_ratio"],
              power_ratio=head.get("power_ratio"), windows=windows, **extra)
    found.fail(*setup.definition.failures(sc, windows, extra))
    with_controller = getattr(setup.definition, "controller_metrics", None)  # needs the toolkit's controller
    if with_controller is not None and cl.finite:
        with found.timed("scenario_controller_metrics"):
            host = cl.host or HostController(setup.manifest, setup.build_dir)  # never stepped: copied per run
            values, failed = with_controller(ScenarioRun(setup.design, sc, res, lambda other: _rerun(setup, other),
                                                         host), setup.dc)
        found.add(**values)
        found.fail(*failed)


# ----------------------------------------------------------------------------- the run
def verify(gendir, settings: VerifySettings | None = None, *, design=None, **options) -> VerifyResult:
    """Verify a generated controller (see the module notes); no files but the build cache.

    Parameters
    ----------
    gendir : path
        Output of ``cpgdesign codegen`` (``manifest.json``, ``<name>.c``, ``<name>.h``).
    settings : VerifySettings, optional
        Target, scenario, build cache and limits (default: :class:`VerifySettings` ()).
    design : path, optional
        The design.json (default: found next to GENDIR, :func:`find_design`).
    **options
        Fields of :class:`VerifySettings` replacing those of ``settings`` (``target``,
        ``scenario``, ``build_dir``, ``with_without``, ...).

    Returns
    -------
    VerifyResult

    Raises
    ------
    SpecError
        Bad input: a bad setting, no manifest, a file whose sha256 differs from the
        manifest's, a header that disagrees with the manifest, an unknown scenario, a
        missing toolchain, no design.
    """
    settings = VerifySettings.of(settings, **options)
    if settings.target == PROOF_TARGET:  # no loop: Frama-C on every input
        from .proof_verify import verify_proof

        return verify_proof(gendir, settings)
    setup = _prepare(gendir, settings, design)
    header = report_header(setup.manifest, setup.scenario, settings.target, setup.design_path)
    found = Findings()
    try:
        with found.timed("object_check"):
            _objects(setup, found)
        with found.timed("closed_loop"):
            cl = host_cl = _host_loop(setup, setup.scenario)
            on_target = _TARGET_LOOP.get(settings.target)
            if on_target is not None:
                cl = on_target(setup, cl, found)
    except BuildError as exc:
        return VerifyResult(document=build_failure_document(header, exc), scenario=setup.scenario)
    _status(setup, cl, found)
    with found.timed("envelope_drive"):
        _envelope(setup, host_cl, found)
    with found.timed("python_step"):
        one_step, u_py = _one_step(setup, cl, found)
    with found.timed("continuous_reference"):
        zc, uc = _discretization(setup, cl, found)
    _scenario_metrics(setup, cl, found)
    if settings.target in _TARGET_CHECKS:
        name, check = _TARGET_CHECKS[settings.target]
        with found.timed(name):
            check(setup, cl, found)
    without = None
    if settings.with_without and cl.finite:
        sc = setup.scenario
        without = (without_controller(sc, cl.loop.t) if sc.rig is None
                   else sc.rig.without_controller(sc, setup.manifest.dt))
    found.add(thresholds={"max_rel_error": setup.one_step_limit,
                          "step_instructions": setup.dc.step_function.n_instructions(),
                          "discretization_error": settings.discretization_max, **setup.scenario.checks})
    return VerifyResult(document=verify_document(header, found), loop=cl.loop, reference=zc, u_python=u_py,
                        u_reference=uc, without=without, scenario=setup.scenario, states=cl.states,
                        one_step=one_step)


def closed_loop(gendir, settings: VerifySettings | None = None, *, design=None, **options) -> tuple[LoopResult, dict]:
    """The scenario's closed loop with GENDIR's C on the host, inputs checked as by :func:`verify`, no other metric:
    ``(loop, {window name: window_metrics})``, for studies that need the loop many times (benchmarks)."""
    settings = VerifySettings.of(settings, **options)
    setup = _prepare(gendir, settings, design)
    sc = setup.scenario
    res = _host_loop(setup, sc).loop
    return res, {w.name: window_metrics(res, sc, w) for w in sc.windows}

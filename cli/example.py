"""The main job: every stage of the pipeline that applies to one spec, with a report.

``cpgdesign example [SPEC] [--out DIR]`` runs, on the bundled physical-load spec by
default (the default spec of docs/spec.md: paper Sec. III-C3, model (23)), the stages
that apply to the spec's controller (:func:`controller_kind`; each kind names its stages before
``codegen``, :attr:`cpgdesign.design.kinds.ControllerKind.example_stages`, from :data:`KIND_STAGES`):

* **1-DOF RIO** (a 1-DOF plant and ``[rio]``):

  1. ``region``: the stability region of (17) and its zeta slices -> ``region/``;
  2. ``rio conditions``: the averaged polynomial (27) and its Routh conditions, as
     text and LaTeX -> ``conditions.txt``, ``conditions.tex``;
  3. ``rio design``: the Theorem 2 design procedure -> ``design/``;

* **modal n-DOF RIO** (an n-DOF plant ``M, D, K`` and ``[rio]``): there is no
  (varpi, r) region of the whole plant, so the first stage is

  1. ``rio design``: one RIO per mode (thesis Theorem 3) and the full closed loop -> ``design/``;

* **AHO** (``[aho]`` and no ``[rio]``):

  1. ``aho simulate``: the adaptive oscillator or the entrainment loop -> ``simulate/``;
  2. ``aho design``: the Lemma 1 certificate and orbital Floquet multipliers -> ``design/``;

  in oscillator mode the AHO has no force output, so the stages end here;

and then, for every controller with a force output:

* ``codegen``: the verified design as C99, double and float -> ``c/double/``, ``c/float/``;
* ``verify``: the generated C in closed loop, on the host (double and float) and on an
  emulated Cortex-M4F (float, QEMU) -> ``verify/<real>_<target>/``, with the scenario of
  :func:`pick_scenario`;
* ``switch_on``: wherever the scenario registry has a ``switch_on`` scenario for the
  controller kind (:func:`extra_scenarios`; every RIO it covers), the float C in that
  scenario on the host -> ``verify/switch_on/float_host/`` (the float build is the one the
  Cortex-M4F runs; the nominal scenario already covers the other builds and targets).

``report.md`` at the top of DIR summarises every stage and links the plots (relative to
``report.md``; the spec is named by its file name, never by an absolute path).  The exit
status is 0 when every stage verified, 3 otherwise: a design, a certificate or any
scenario that fails, and an AHO simulation that does not settle, are all exit 3 with the
report written.

Progress: one line per stage on stderr, terminal or not (``example: design ... done in
8.9 s (verified)``); the long stages (codegen, verify, switch_on) show a tqdm bar while
they run, only on a terminal (:class:`StageProgress`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import shutil
from importlib import resources
from pathlib import Path

from cpgdesign.cli.example_report import StageProgress, _at, _num, _ok, _Run, _table
from cpgdesign.design.documents import ManifestDocument, VerifyDocument, load_design
from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import kind_of
from cpgdesign.design.rio.choose import needs_choice
from cpgdesign.flow import controller_kind

__all__ = ["default_spec_path", "controller_kind", "pick_scenario", "extra_scenarios", "run_example", "StageProgress",
           "TARGETS", "EXTRA_SCENARIOS", "EXTRA_RUN", "KIND_STAGES"]

#: Verification targets of :func:`run_example`: the host runs the double and the float
#: build, the emulated Cortex-M4F the float build.
TARGETS = ("host", "qemu-cortex-m4")

_BUILDS = {"host": ("double", "float"), "qemu-cortex-m4": ("float",)}

#: Scenarios the example runs after ``verify`` wherever the scenario registry has them for the
#: design's controller kind (:func:`extra_scenarios`), each as a stage of its own.
EXTRA_SCENARIOS = ("switch_on",)

#: ``(real, target)`` of the extra scenarios: the float build (the one the Cortex-M4F runs) on the
#: host, one run each (the nominal scenario already covers the other builds and targets).
EXTRA_RUN = ("float", "host")


def default_spec_path() -> Path:
    """The bundled default example: ``physical_load.toml``."""
    return Path(str(resources.files("cpgdesign.design.spec").joinpath("examples/physical_load.toml")))


def pick_scenario(spec_name: str, doc) -> tuple[str, str]:
    """The verification scenario of the example, and why.

    A kind that says so (:attr:`~cpgdesign.design.kinds.ControllerKind.scenario_from_spec_name`: the
    AHO) is verified with the scenario the spec's name ends in (``thesis_fig33`` -> ``fig33``,
    ``thesis_fig34`` -> ``fig34``) when that is a registered scenario of the kind
    (:data:`cpgdesign.verification.scenarios.SCENARIOS`) that can be built for the design;
    every other case, and every RIO, uses ``nominal`` (the design's own plant, and its
    human and target for a RIO).

    Parameters
    ----------
    spec_name : str
    doc : DesignDocument
        The design that the C was generated from.

    Returns
    -------
    name : str
    reason : str
        One sentence for the report.
    """
    from cpgdesign.verification.scenarios import build_scenario, scenario_names

    kind = kind_of(doc)
    if kind.scenario_from_spec_name:
        parts = spec_name.split("_")
        for i in range(len(parts)):
            name = "_".join(parts[i:])
            if name == "nominal" or name not in scenario_names(kind.name):
                continue
            try:
                build_scenario(name, doc)
            except SpecError as exc:
                return "nominal", f"the spec's name ends in `{name}`, a scenario that does not fit this design ({exc})"
            return name, f"the spec's name {spec_name} ends in it"
        return "nominal", f"the spec's name {spec_name} names no other {kind.label} scenario"
    return "nominal", "a RIO is verified on its own design"


def extra_scenarios(kind: str) -> list[str]:
    """The scenarios of :data:`EXTRA_SCENARIOS` that the scenario registry has for a controller kind.

    Parameters
    ----------
    kind : str
        design.json ``controller`` (``"rio"``, ``"rio_modal"`` or ``"aho"``; :func:`controller_kind`
        gives the same value for the spec).

    Returns
    -------
    list of str
        In the order of :data:`EXTRA_SCENARIOS`; empty when none applies (the AHO).
    """
    from cpgdesign.verification.scenarios import scenario_names

    names = scenario_names(kind)
    return [name for name in EXTRA_SCENARIOS if name in names]


# ----------------------------------------------------------------------------- 1-DOF RIO
def _stage_region(run: _Run) -> int:
    from cpgdesign.cli.commands.region import run_region

    (run.out / "region").mkdir()
    log = io.StringIO()
    status = run_region(run.spec, run.out / "region", log=log)
    run.heading("Stability region (17) on the (varpi, r) plane")
    run.quote(log.getvalue())
    run.image("region", "region/region.png")
    run.image("region by zeta", "region/region_zeta.png")
    return status


def _stage_conditions(run: _Run) -> int:
    from cpgdesign.cli.commands.region import run_conditions

    text, tex = io.StringIO(), io.StringIO()
    status = run_conditions(run.spec, log=text)
    run_conditions(run.spec, latex=True, log=tex)
    (run.out / "conditions.txt").write_text(text.getvalue())
    (run.out / "conditions.tex").write_text(tex.getvalue())
    evaluated = text.getvalue().split("## Evaluated for", 1)[-1].splitlines()[1:]
    run.heading("Averaged polynomial (27) and Routh conditions")
    run.lines += ["Full derivation in [conditions.txt](conditions.txt) (LaTeX: [conditions.tex](conditions.tex)).", ""]
    run.quote("\n".join(ln.strip() for ln in evaluated))
    return status


def _stage_design_rio(run: _Run) -> int:
    from cpgdesign.cli.commands.rio import run_design

    (run.out / "design").mkdir()
    with contextlib.redirect_stdout(io.StringIO()):
        status = run_design(run.spec, run.out / "design")
    doc = load_design(run.out / "design" / "design.json")
    p = doc.params
    if needs_choice(run.spec):  # the later stages (region, conditions) read the values the design chose
        run.spec = dataclasses.replace(run.spec, rio=dataclasses.replace(
            run.spec.rio, delta=float(p.delta), varpi=float(p.varpi), mu=float(p.mu), h=float(p.h)))
    run.heading("RIO design (Theorem 2 procedure"
                + ("; delta and varpi chosen by the toolkit: design/report.md says how" if doc.choice else "") + ")")
    run.lines += ["Full report: [design/report.md](design/report.md); "
                  "design: [design/design.json](design/design.json).", ""]
    run.lines += _table(("g", "h", "mu", "varpi", "delta", "kappa", "zeta", "floquet_max", "verified"),
                        [(_num(p.g, ".6g"), _num(p.h), _num(p.mu), _num(p.varpi), _num(p.delta),
                          _num(doc.kappa, ".6g"), _num(doc.zeta, ".3g"), _num(doc.floquet_max, ".4g"), doc.verified)])
    run.lines += ["Conditions: " + _ok(doc.conditions), ""]
    for alt, rel in (("zeta scan", "zeta_scan.png"), ("floquet", "floquet.png"), ("orbit", "orbit.png")):
        run.image(alt, f"design/{rel}")
    return status


# ----------------------------------------------------------------------------- modal RIO
def _stage_design_modal(run: _Run) -> int:
    from cpgdesign.cli.commands.rio import run_design_multi

    (run.out / "design").mkdir()
    log = io.StringIO()
    status = run_design_multi(run.spec, run.out / "design", log=log)
    doc = load_design(run.out / "design" / "design.json")
    p = doc.params
    run.heading(f"Modal RIO design ({doc.n} DOF, one RIO per mode: thesis Theorem 3)")
    run.lines += ["The n-DOF plant has no (varpi, r) region of its own: each mode is designed with the 1-DOF "
                  "procedure for its modal target (2.28), then the full closed loop is checked. "
                  "Design: [design/design.json](design/design.json).", ""]
    rows = [(i + 1, _num(_at(doc.omega_n, i), ".4g"), _num(_at(p.g, i), ".6g"), _num(_at(p.h, i), ".4g"),
             _num(_at(p.mu, i)), _num(_at(p.varpi, i)), _num(_at(p.delta, i)), _num(_at(doc.kappa, i), ".6g"),
             _num(_at(doc.zeta, i), ".3g"), _num(_at(doc.floquet_max, i), ".4g"),
             _ok({k: _at(v, i) for k, v in (doc.mode_conditions or {}).items()}))
            for i in range(doc.n)]
    run.lines += _table(("mode", "omega_n", "g", "h", "mu", "varpi", "delta", "kappa", "zeta", "floquet_max",
                         "conditions"), rows)
    run.lines += _table(("closed_loop_floquet_max", "verified"),
                        [(_num(doc.closed_loop_floquet_max, ".4g"), doc.verified)])
    run.lines += ["Conditions: " + _ok(doc.conditions), ""]
    run.quote(log.getvalue())
    for alt, rel in (("per-mode floquet", "floquet.png"), ("zeta scan", "zeta_scan.png"),
                     ("orbits", "orbit.png"), ("human power", "power.png")):
        run.image(alt, f"design/{rel}")
    return status


# ----------------------------------------------------------------------------- AHO
def _stage_simulate_aho(run: _Run) -> int:
    """``aho simulate``; a run whose oscillation collapsed or did not settle is exit 3 (its amplitudes
    and frequencies are None: ``n/a`` in the report), never an error."""
    from cpgdesign.cli.commands.aho import run_simulate

    where = run.out / "simulate"
    where.mkdir()
    log = io.StringIO()
    status = run_simulate(run.spec, where, log=log)
    summary = json.loads((where / "summary.json").read_text())
    mode = summary.get("mode")
    run.heading(f"AHO simulation ({mode} mode)")
    run.lines += [f"    {ln}" for ln in log.getvalue().splitlines()] + [""]
    run.lines += ["Files: [simulate/summary.json](simulate/summary.json), "
                  "[simulate/trajectory.csv](simulate/trajectory.csv).", ""]
    truth = summary.get("true_values") or {}
    settle = summary.get("settling_time") or {}
    run.lines += _table(("estimate", "final", "true", "5 % settling time (s)"),
                        [(k, _num(v, ".6g"), _num(truth.get(k), ".6g"), _num(settle.get(k), ".4g"))
                         for k, v in (summary.get("final_estimates") or {}).items()])
    amp, freq = summary.get("amplitude") or {}, summary.get("frequency") or {}
    run.lines += _table(("signal", "amplitude", "frequency (rad/s)"),
                        [(k, _num(v, ".6g"), _num(freq.get(k), ".6g")) for k, v in amp.items()])
    outcome = summary.get("outcome")
    run.lines += [f"Converged: {summary.get('converged')}." + (f" Outcome: {_num(outcome)}." if outcome else ""), ""]
    if status != 0:
        run.lines += ["**The simulation did not verify** (a collapsed or unsettled oscillation, or an estimate that "
                      "did not converge): the example's exit status is 3; `aho simulate` prints the same verdict.", ""]
    run.image("simulation", "simulate/simulation.png")
    return status


def _stage_design_aho(run: _Run) -> int:
    from cpgdesign.cli.commands.aho import run_design

    (run.out / "design").mkdir()
    log = io.StringIO()
    status = run_design(run.spec, run.out / "design", log=log)
    doc = load_design(run.out / "design" / "design.json")
    p = doc.params
    run.heading(f"AHO design (Lemma 1 certificate, {doc.mode} mode)")
    run.lines += [f"    {ln}" for ln in log.getvalue().splitlines()] + [""]
    run.lines += ["Design: [design/design.json](design/design.json).", ""]
    run.lines += _table(("mu", "gamma", "eta", "kappa", "amplitude", "zeta"),
                        [(_num(p.mu), _num(p.gamma), _num(p.eta), _num(p.kappa), _num(p.amplitude), _num(p.zeta))])
    b_max = max((re for re, _ in (doc.averaged_eigenvalues or ()) if re is not None), default=None)
    run.lines += _table(("max Re eig(B)", "floquet_max", "trivial multiplier defect", "verified"),
                        [(_num(b_max, ".4g"), _num(doc.floquet_max, ".4g"),
                          _num(doc.trivial_multiplier_defect, ".2e"), doc.verified)])
    run.lines += ["Conditions: " + _ok(doc.conditions), ""]
    run.image("floquet multipliers", "design/floquet.png")
    run.image("gain sweep", "design/gain_sweep.png")
    return status


# ----------------------------------------------------------------------------- C and verification
def _stage_codegen(run: _Run) -> int:
    from cpgdesign.codegen.generate import generate
    from cpgdesign.codegen.sampled import RATES_HZ
    from cpgdesign.codegen.settings import CodegenSettings

    run.heading("Generated C (C API of docs/c_api.md)")
    run.progress.steps(2 + len(RATES_HZ), unit="step")
    rows, status, manifests = [], 0, {}
    for real in ("double", "float"):
        target = run.out / "c" / real
        target.mkdir(parents=True)
        written = generate(run.out / "design" / "design.json", target, CodegenSettings(real=real))
        man = ManifestDocument.read(target / ManifestDocument.FILE)
        manifests[real] = man
        files = ", ".join(f"[{p.name}](c/{real}/{p.name})" for p in written)
        sampled = ("n/a" if man.sampled_certified is None else
                   f"{_num(man.sampled_floquet_max, '.6g')} ({'certified' if man.sampled_certified else '**FAILS**'})")
        if man.sampled_certified is False:
            status = 3
        rows.append((real, files, f"{_num(man.dt)} s ({_num(1 / man.dt if man.dt else None)} Hz)", man.substeps,
                     _num(man.u_max, ".6g"), sampled))
        run.progress.step(f"{real} C")
    run.lines += _table(("build", "files", "sample time", "RK4 substeps", "u_max", "sampled-data floquet_max"), rows)
    _sampled_sweep(run, manifests["double"])
    return status


def _rate(dt) -> str:
    """``1000 Hz`` for ``dt = 0.001``."""
    return "n/a" if not dt else f"{1 / dt:g} Hz"


def _sampled_sweep(run: _Run, man) -> None:
    """The sampled-data certificate of the generated C (its rate, from ``man``, the manifest it was generated
    with) next to the usual rates ``codegen --dt auto`` tries, with the figure."""
    from cpgdesign.codegen.controllers import continuous_controller
    from cpgdesign.codegen.sampled import choose_dt
    from cpgdesign.codegen.settings import CodegenSettings
    from cpgdesign.design.documents import load_design
    from cpgdesign.design.figures.common import save_figure
    from cpgdesign.design.figures.sampled import sampled_figure

    doc = load_design(run.out / "design" / "design.json")
    chosen, tried = choose_dt(doc, continuous_controller(doc), CodegenSettings(),
                              progress=lambda cert: run.progress.step(f"{_rate(cert.dt)} certificate"))
    comp = (getattr(man.sampled, "compensation", None) or {}) if man.sampled is not None else {}
    generated = (man.dt, man.sampled_floquet_max, man.sampled_certified)
    if tried:
        save_figure(sampled_figure(tried, chosen_dt=chosen, generated=generated), run.out / "c" / "sampled.png")
    run.lines += [f"The generated C runs at {_rate(man.dt)} (dt = {_num(man.dt)} s, manifest.json; `codegen --dt` "
                  f"sets it): sampled-data floquet_max {_num(man.sampled_floquet_max, '.6g')}, "
                  + ("not checked" if man.sampled_certified is None else
                     "certified" if man.sampled_certified else "**not certified**") + ". "
                  "`codegen --dt auto` would take the longest of the usual rates whose certificate holds "
                  "(the closed loop with the generated step, zero-order hold): "
                  + ("none holds" if chosen is None else f"{_rate(chosen)} (dt = {chosen:g} s)") + ".", ""]
    rows = [(_rate(c.dt), "", _num(c.floquet_max, ".6g"),
             "n/a" if c.compensation is None else _num(c.compensation.get("error"), ".3g"),
             "yes" if c.certified else "no") for c in tried if c.dt != man.dt]
    rows.append((_rate(man.dt), "**the generated C** (manifest.json)", _num(man.sampled_floquet_max, ".6g"),
                 _num(comp.get("error"), ".3g"),
                 "n/a" if man.sampled_certified is None else "yes" if man.sampled_certified else "no"))
    rows.sort(key=lambda r: float(r[0].split()[0]) if r[0] != "n/a" else 0.0)
    run.lines += _table(("rate", "note", "sampled floquet_max", "compensation error", "certified"), rows)
    run.image("sampled-data certificate against dt", "c/sampled.png")


def _verify_runs(run: _Run) -> list:
    """``(real, target)`` pairs to verify; notes in the report for the targets left out."""
    runs = []
    for target in TARGETS:
        if target not in run.targets:
            run.lines += [f"The {target} run was not requested (targets: {', '.join(run.targets)}).", ""]
        elif target == "qemu-cortex-m4" and not (shutil.which("qemu-system-arm") and shutil.which("arm-none-eabi-gcc")):
            run.lines += ["QEMU / arm-none-eabi-gcc not installed (tools/setup.sh installs them): "
                          "Cortex-M4F run skipped.", ""]
        else:
            runs += [(real, target) for real in _BUILDS[target]]
    return runs


def _status_bits(r) -> str:
    """The status bits the C returned (``verify.json`` ``status_counts``), FAULT first: ``none`` when none."""
    counts = {k: v for k, v in (r.status_counts or {}).items() if k != "nonzero_steps" and v}
    if not counts:
        return "none" if r.status_counts is not None else "n/a"
    order = sorted(counts, key=lambda k: (k != "FAULT", k != "SATURATED", k))
    return ", ".join(f"{k} {counts[k]}" for k in order)


def _verify_table(run: _Run, scenario: str, runs: list, where) -> int:
    """Run ``scenario`` on each ``(real, target)`` of ``runs`` into ``where(real, target)``, with the report's table."""
    from cpgdesign.cli.commands.verify import run_verify

    run.progress.steps(len(runs))
    status, rows = 0, []
    for real, target in runs:
        rel = where(real, target)
        (run.out / rel).mkdir(parents=True)
        with contextlib.redirect_stderr(io.StringIO()):
            status = max(status, run_verify(run.out / "c" / real, run.out / rel, target=target, scenario=scenario))
        r = VerifyDocument.read(run.out / rel / VerifyDocument.FILE)
        rows.append((real, target, "yes" if r.passed else "**NO**", *(_num(v, ".3g") for v in (
            r.max_rel_error, r.discretization_error, r.tracking_error, r.effort_ratio)), _status_bits(r),
            ", ".join(r.failed) or "none", f"[verify.png]({rel}/verify.png)"))
        run.progress.step(f"{real} {target}")
    run.lines += _table(("build", "target", "pass", "max_rel_error", "discretization_error", "tracking_error",
                         "effort_ratio", "status bits", "failed", "plot"), rows)
    if runs:
        run.image(f"verification, {scenario}", f"{where(*runs[-1])}/verify.png")
    return status


def _stage_verify(run: _Run) -> int:
    from cpgdesign.verification.scenarios import SCENARIOS

    doc = load_design(run.out / "design" / "design.json")
    scenario, why = pick_scenario(run.spec.name, doc)
    kind = kind_of(doc)
    loop = "plant and human" if kind.has_human else f"plant; an {kind.label} has no human model"
    run.heading(f"Verification of the generated C (closed loop with the scenario's {loop})")
    run.lines += [f"Scenario: `{scenario}` ({SCENARIOS[doc.controller][scenario]}); chosen because {why}.", ""]
    return _verify_table(run, scenario, _verify_runs(run), lambda real, target: f"verify/{real}_{target}")


def _scenario_stage(name: str):
    """The stage that runs the extra scenario ``name`` (:data:`EXTRA_SCENARIOS`) on :data:`EXTRA_RUN`."""

    def stage(run: _Run) -> int:
        from cpgdesign.verification.scenarios import SCENARIOS

        doc = load_design(run.out / "design" / "design.json")
        run.heading(f"Scenario `{name}` of the generated C")
        real, target = EXTRA_RUN
        run.lines += [f"`{name}`: {SCENARIOS[doc.controller][name]}. Run on the {real} build on the {target} "
                      f"(`cpgdesign verify c/{real} --scenario {name}`); the nominal scenario above covers the "
                      "other builds and targets.", ""]
        return _verify_table(run, name, [EXTRA_RUN], lambda real, target: f"verify/{name}/{real}_{target}")

    stage.__name__ = f"_stage_{name}"
    return stage


#: The stages a controller kind's :attr:`~cpgdesign.design.kinds.ControllerKind.example_stages` name:
#: ``(name in the report, stage)``.
KIND_STAGES = {"region": ("region", _stage_region), "conditions": ("conditions", _stage_conditions),
               "rio_design": ("design", _stage_design_rio), "modal_design": ("design", _stage_design_modal),
               "aho_simulate": ("simulate", _stage_simulate_aho), "aho_design": ("design", _stage_design_aho)}


def _stages(spec, kind: str) -> list:
    """``(name, stage)`` pairs for ``kind``; ``stage`` None: does not apply (see :func:`_not_applicable`).

    The kind's stages first (:data:`KIND_STAGES`), the design first when it chooses values the spec leaves
    out (the others are drawn at them); codegen and verify where there is a force output; the extra scenarios.
    """
    k = kind_of(kind)
    first = [KIND_STAGES[name] for name in k.example_stages]
    if needs_choice(spec):
        first.sort(key=lambda stage: stage[0] != "design")  # stable: the others keep their order
    if not k.force_output(spec):
        return first + [("codegen", None), ("verify", None)]
    return (first + [("codegen", _stage_codegen), ("verify", _stage_verify)]
            + [(name, _scenario_stage(name)) for name in extra_scenarios(kind)])


def _not_applicable(run: _Run) -> None:
    """The report section of an AHO in oscillator mode, which has no force output."""
    run.heading("Generated C and verification: not applicable")
    run.lines += [f"The AHO in {run.spec.aho.mode} mode has no force output (it adapts to the input "
                  "signal of [input]), so there is no controller to generate C for: codegen and verify do not apply "
                  "to this spec.", ""]


def spec_label(spec) -> str:
    """The spec as a report names it: its file name (never an absolute path), or its label without a file."""
    return Path(str(spec.source)).name


def _result(status) -> str:
    return "not applicable" if status is None else "verified" if status == 0 else "NOT verified"


def run_example(spec, out_dir: Path, targets=TARGETS, progress: StageProgress | None = None) -> int:
    """Run every stage that applies to ``spec`` into ``out_dir`` and write ``report.md``.

    Parameters
    ----------
    spec : Spec
    out_dir : path
        Directory to write into (the command line passes its stage directory).
    targets : sequence of str, optional
        Verification targets, a subset of :data:`TARGETS` (default both): ``host`` runs
        the double and the float build, ``qemu-cortex-m4`` the float build in QEMU.
    progress : StageProgress, optional
        Where the stage lines go (default: a :class:`StageProgress` on stderr).

    Returns
    -------
    int
        0 when every stage verified, 3 otherwise (``report.md`` names the stages that did not).

    Raises
    ------
    SpecError
        Bad input: a table a stage needs is missing, or an unknown target.
    """
    targets = tuple(targets)
    unknown = [t for t in targets if t not in TARGETS]
    if unknown:
        raise SpecError(f"targets: unknown {', '.join(unknown)} (known: {', '.join(TARGETS)})")
    kind = controller_kind(spec)
    run = _Run(spec=spec, out=Path(out_dir), targets=targets, progress=progress or StageProgress())
    statuses = {}
    stages = _stages(spec, kind)
    for name, stage in stages:
        if stage is None:
            if name == "codegen":
                _not_applicable(run)
        elif name not in ("region", "conditions", "design", "simulate") and statuses["design"] != 0:
            run.heading("Generated C" if name == "codegen" else f"Scenario `{name}`" if name in EXTRA_SCENARIOS
                        else "Verification of the generated C")
            run.lines += ["Skipped: the design is not verified.", ""]
            statuses[name] = 3
            run.progress.skipped(name, "the design is not verified")
        else:
            run.progress.start(name)
            statuses[name] = stage(run)
            run.progress.done(_result(statuses[name]))
    failed = [n for n, s in statuses.items() if s != 0]
    verdict = "all stages verified." if not failed else "NOT verified: " + ", ".join(failed) + "."
    head = [f"# cpgdesign report: {spec.name}", "", f"Spec: `{spec_label(spec)}`; controller: {kind}.", "",
            f"**Verdict:** {verdict}", ""]
    times = run.progress.times
    head += _table(("stage", "result", "time (s)"),
                   [(n, _result(statuses.get(n)).replace("NOT verified", "**NOT verified**"),
                     _num(times.get(n), ".1f")) for n, _ in stages])
    (run.out / "report.md").write_text("\n".join(head + run.lines))
    print(f"{spec.name}: " + ", ".join(f"{n} {'ok' if s == 0 else 'NOT verified'}" for n, s in statuses.items()))
    return 0 if not failed else 3

"""`cpgdesign example` on every bundled example: 1-DOF RIO, modal n-DOF RIO and AHO (both modes).

The parametrization is the glob of the bundled examples, so a new example is covered
automatically.  Every example runs every stage that applies to it, including the QEMU
Cortex-M4F run when the cross tools are installed (skipped in the report otherwise), except
four run elsewhere (:data:`ELSEWHERE`, which says where and why): the test time of the whole set
was 2.5 minutes of a 15-minute suite.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from cpgdesign.cli.example import TARGETS, controller_kind, default_spec_path, extra_scenarios, pick_scenario, run_example
from cpgdesign.design.documents import VerifyDocument, load_design
from cpgdesign.design.errors import SpecError
from cpgdesign.design.spec.parse import load_spec

EXAMPLES = sorted(default_spec_path().parent.glob("*.toml"))
#: Run elsewhere: the default spec in full by tests/cli/cli_example_test.py (the README's main command, without
#: a SPEC); two_dof_rayleigh (the modal RIO) and thesis_sec26 (a 1-DOF RIO like the default) with the host
#: targets by test_example_without_the_qemu_run_says_so (the modal RIO's C runs on QEMU in
#: tests/verification/verification_scenarios_test.py, a 1-DOF RIO's in cli_example_test, the AHO's in thesis_fig33's run
#: here); thesis_fig34 (a 3-DOF AHO loop, 72 s as a whole example) by the verification of its generated
#: float C in its own scenario (test_fig34_c_passes_its_scenario; its design and codegen stages are
#: those of thesis_fig33 here and have their own tests); every other bundled example runs every stage here.
ELSEWHERE = ("physical_load", "thesis_fig34", "two_dof_rayleigh", "thesis_sec26")
HOST_ONLY = {"host only": "two_dof_rayleigh", "host only, 1-DOF RIO": "thesis_sec26"}
FULL = [p for p in EXAMPLES if p.stem not in ELSEWHERE]
GENERATED = Path(__file__).resolve().parents[2] / "generated"

#: A markdown link or image: ``[text](target)`` / ``![alt](target)``.
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _links(report: str) -> list[str]:
    return [t for t in _LINK.findall(report) if not re.match(r"[a-z]+:|#", t)]


def test_every_bundled_example_is_run_in_full_somewhere():
    assert {p.stem for p in EXAMPLES} == {p.stem for p in FULL} | set(ELSEWHERE)
    assert default_spec_path().stem == "physical_load"


@pytest.mark.parametrize("spec_path", FULL, ids=[p.stem for p in FULL])
def test_example_runs_every_stage_of_its_kind(run_cli, tmp_path, spec_path):
    spec = load_spec(spec_path)
    out = tmp_path / spec.name
    res = run_cli("example", spec_path, "--out", out)
    assert res.status == 0, res.err
    report = (out / "report.md").read_text()
    assert "**Verdict:** all stages verified." in report
    assert "## 1. " in report and "NOT verified" not in report
    for link in _links(report):
        target = (out / link).resolve()
        assert target.is_file() and out.resolve() in target.parents, f"report.md links {link}, not a file in {out}"
    doc = load_design(out / "design" / "design.json")
    assert doc.name == spec.name and doc.verified is True
    kind = controller_kind(spec)
    assert doc.controller == kind
    verify_files = sorted((out / "verify").glob("*/verify.json"))
    if kind == "aho" and doc.mode == "oscillator":
        assert not (out / "c").exists() and not verify_files
        assert "not applicable" in report and "no force output" in report
        return
    for real in ("double", "float"):
        assert (out / "c" / real / f"{spec.name}.c").stat().st_size > 0
    assert {p.parent.name for p in verify_files} >= {"double_host", "float_host"}
    scenario, _ = pick_scenario(spec.name, doc)
    for path in verify_files:
        ver = VerifyDocument.read(path)
        assert ver.passed is True, (path, ver.failed)
        assert ver.scenario == scenario and ver.name == spec.name
        assert f"| {ver.real} | {ver.target} | yes |" in report
    _check_kind(report, kind, doc)


def _check_kind(report: str, kind: str, doc) -> None:
    """What report.md says of a modal RIO (the others' sections are checked by the stage files)."""
    if kind == "rio_modal":
        assert "| mode | omega_n | g | h | mu |" in report and "closed_loop_floquet_max" in report
        assert "Stability region" not in report  # no (varpi, r) region of the whole plant
        assert f"{doc.params.g[doc.n - 1]:.6g}" in report


def test_fig34_c_passes_its_scenario(run_cli, tmp_path):
    """The 3-DOF AHO of thesis Fig. 3.4: its generated float C verifies in the scenario the example picks."""
    doc = load_design(GENERATED / "thesis_fig34" / "design.json")
    scenario, _ = pick_scenario("thesis_fig34", doc)
    res = run_cli("verify", GENERATED / "thesis_fig34" / "float", "--scenario", scenario, "--out", tmp_path / "v")
    assert res.status == 0, res.err
    ver = VerifyDocument.read(tmp_path / "v" / "verify.json")
    assert ver.passed is True and ver.scenario == scenario == "fig34" and ver.real == "float"


def test_controller_kind_dispatches_on_the_spec(write_spec):
    kinds = {p.stem: controller_kind(load_spec(p)) for p in EXAMPLES}
    assert kinds["physical_load"] == kinds["thesis_sec26"] == "rio"
    assert kinds["two_dof_rayleigh"] == "rio_modal"
    assert kinds["thesis_fig31"] == kinds["thesis_fig33"] == kinds["thesis_fig34"] == "aho"
    # not the file name: an AHO spec under a RIO-like name is still an AHO
    text = (default_spec_path().parent / "thesis_fig33.toml").read_text().replace("thesis_fig33", "physical_load")
    assert controller_kind(load_spec(write_spec(text))) == "aho"


def test_pick_scenario_from_the_spec_name_only_when_it_fits():
    fig33 = load_design(GENERATED / "thesis_fig33" / "design.json")
    assert pick_scenario("thesis_fig33", fig33)[0] == "fig33"
    assert pick_scenario("fig33", fig33)[0] == "fig33"
    assert pick_scenario("thesis_fig99", fig33)[0] == "nominal"
    name, why = pick_scenario("my_fig34", fig33)  # fig34 is the 3-DOF plant: does not fit a 1-DOF AHO
    assert name == "nominal" and "fig34" in why
    fig34 = load_design(GENERATED / "thesis_fig34" / "design.json")
    assert pick_scenario("thesis_fig34", fig34)[0] == "fig34"
    rio = load_design(GENERATED / "physical_load" / "design.json")
    assert pick_scenario("physical_load", rio)[0] == "nominal"  # a RIO is verified on its own design


def test_run_example_refuses_an_unknown_target(tmp_path):
    with pytest.raises(SpecError, match="targets"):
        run_example(load_spec(default_spec_path()), tmp_path, targets=("host", "arduino"))
    assert not any(tmp_path.iterdir()) and TARGETS == ("host", "qemu-cortex-m4")


@pytest.mark.parametrize("case", [*HOST_ONLY, "no cross tools"])
def test_example_without_the_qemu_run_says_so(tmp_path, monkeypatch, case):
    import cpgdesign.cli.example as example

    # host only: the modal RIO and a 1-DOF RIO, every stage but the QEMU run (ELSEWHERE)
    spec = load_spec(default_spec_path().parent / (HOST_ONLY.get(case, "thesis_fig33") + ".toml"))
    if case in HOST_ONLY:
        status = run_example(spec, tmp_path, targets=("host",))
        note = "The qemu-cortex-m4 run was not requested (targets: host)."
    else:
        which = example.shutil.which
        monkeypatch.setattr(example.shutil, "which",
                            lambda tool: None if tool in ("qemu-system-arm", "arm-none-eabi-gcc") else which(tool))
        status = run_example(spec, tmp_path)
        note = "Cortex-M4F run skipped."
    assert status == 0
    report = (tmp_path / "report.md").read_text()
    assert note in report and "| float | host | yes |" in report and "qemu-cortex-m4 | yes" not in report
    extra = extra_scenarios(controller_kind(spec))  # switch_on for every RIO the registry has it for
    assert sorted(p.name for p in (tmp_path / "verify").iterdir()) == sorted(["double_host", "float_host", *extra])
    assert all((tmp_path / link).is_file() for link in _links(report))
    doc = load_design(tmp_path / "design" / "design.json")
    for name in extra:
        ver = VerifyDocument.read(tmp_path / "verify" / name / "float_host" / VerifyDocument.FILE)
        assert ver.scenario == name and ver.real == "float" and ver.target == "host"
        assert ver.status_counts["nonzero_steps"] == 0 and ver.status_counts["FAULT"] == 0, (name, ver.failed)
        assert ver.passed is True, (name, ver.failed)
        assert f"| {name} | verified |" in report
    assert "**Verdict:** all stages verified." in report
    assert doc.verified is True and doc.controller == controller_kind(spec)
    scenario, _ = pick_scenario(spec.name, doc)
    for path in (tmp_path / "verify").glob("*/verify.json"):
        ver = VerifyDocument.read(path)
        assert ver.passed is True and ver.scenario == scenario, (path, ver.failed)
    _check_kind(report, doc.controller, doc)


@pytest.mark.parametrize("plant", ["m = 1.0\nd = 2.0\nk = 4.0", "M = [[1.0, 0.0], [0.0, 1.0]]\n"
                                   "D = [[2.0, 0.0], [0.0, 4.0]]\nK = [[1.0, 0.0], [0.0, 2.0]]"],
                         ids=["1-DOF", "2-DOF"])
def test_example_without_a_controller_table_is_bad_input(run_cli, write_spec, tmp_path, plant):
    out = tmp_path / "ex"
    res = run_cli("example", write_spec(f'name = "bare"\n[plant]\n{plant}\n'), "--out", out)
    assert res.status == 2 and "missing table [" in res.err and len(res.err.strip().splitlines()) == 1
    assert not out.exists()

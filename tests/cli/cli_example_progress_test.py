"""`cpgdesign example`: its progress lines, the extra scenarios it asks the registry for, the exit status
of a failed scenario, and a collapsed AHO run (exit 3 with a report, never exit 1).

The whole examples are run by tests/cli/cli_example_test.py and tests/cli/cli_example_kinds_test.py; here
the progress and aggregation logic runs on stages that return at once, and the AHO case on the
first-time user's load of issue 19 (m = 0.5, d = 8, k = 20 with the gains of thesis Fig. 3.3),
host target only.
"""

from __future__ import annotations

import io
import re

import pytest

import cpgdesign.cli.example as example
from cpgdesign.cli.example import EXTRA_SCENARIOS, StageProgress, extra_scenarios, run_example
from cpgdesign.design.spec.parse import load_spec

#: One stage line: ``example: NAME ... done in T s (RESULT)``.
LINE = re.compile(r"example: (\w+) \.\.\. done in (\d+\.\d) s \((verified|NOT verified|not applicable)\)")


class _Clock:
    """Seconds that advance by ``step`` at every reading."""

    def __init__(self, step: float):
        self.t, self.step = 0.0, step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


def test_stage_progress_writes_one_line_per_stage_without_a_terminal():
    out = io.StringIO()
    p = StageProgress(out, clock=_Clock(4.25))
    assert p.bar is False  # a StringIO is no terminal
    p.start("design")
    p.steps(3)
    for _ in range(3):
        p.step("x")
    p.done("verified")
    p.start("verify")
    p.done("NOT verified")
    assert out.getvalue().splitlines() == ["example: design ... done in 4.2 s (verified)",
                                           "example: verify ... done in 4.2 s (NOT verified)"]
    assert p.times == {"design": pytest.approx(4.25), "verify": pytest.approx(4.25)}


def test_stage_progress_bar_on_a_terminal_is_removed_before_the_line():
    out = io.StringIO()
    p = StageProgress(out, bar=True, clock=_Clock(1.0))
    p.start("verify")
    p.steps(2)
    p.step("double host")
    assert "example: verify" in out.getvalue() and "0/2" in out.getvalue()  # the tqdm bar
    p.step("float host")
    p.done("verified")
    assert out.getvalue().endswith("example: verify ... done in 1.0 s (verified)\n")


def test_extra_scenarios_come_from_the_registry(monkeypatch):
    from cpgdesign.verification import scenarios

    assert extra_scenarios("rio") == ["switch_on"] and extra_scenarios("aho") == []
    for kind in scenarios.KINDS:
        assert extra_scenarios(kind) == [n for n in EXTRA_SCENARIOS if n in scenarios.scenario_names(kind)]
    # a scenario registered for another kind is run for it: nothing is hard-coded per kind
    monkeypatch.setattr(scenarios, "scenario_names", lambda kind: ["nominal", "switch_on"])
    assert extra_scenarios("aho") == ["switch_on"]


def _fake_stages(results: dict):
    """Stages that return ``results[name]`` at once and write one report line each."""

    def make(name):
        def stage(run):
            run.heading(name)
            return results[name]

        return stage

    return lambda spec, kind: [(n, make(n)) for n in results]


@pytest.mark.parametrize("switch_on, status", [(0, 0), (3, 3)])
def test_a_failing_scenario_makes_the_example_exit_3(monkeypatch, tmp_path, switch_on, status):
    results = {"region": 0, "conditions": 0, "design": 0, "codegen": 0, "verify": 0, "switch_on": switch_on}
    monkeypatch.setattr(example, "_stages", _fake_stages(results))
    err = io.StringIO()
    spec = load_spec(example.default_spec_path())
    assert run_example(spec, tmp_path, progress=StageProgress(err)) == status
    lines = err.getvalue().splitlines()
    assert [LINE.fullmatch(ln).group(1) for ln in lines] == list(results)
    report = (tmp_path / "report.md").read_text()
    row = "| switch_on | verified |" if switch_on == 0 else "| switch_on | **NOT verified** |"
    assert row in report
    assert ("NOT verified: switch_on." in report) == (switch_on != 0)


def test_stages_after_an_unverified_design_are_skipped_with_a_line(monkeypatch, tmp_path):
    results = {"region": 0, "conditions": 0, "design": 3, "codegen": 0, "verify": 0, "switch_on": 0}
    monkeypatch.setattr(example, "_stages", _fake_stages(results))
    err = io.StringIO()
    assert run_example(load_spec(example.default_spec_path()), tmp_path, progress=StageProgress(err)) == 3
    lines = err.getvalue().splitlines()
    assert lines[3:] == [f"example: {n} ... skipped (the design is not verified)" for n in ("codegen", "verify",
                                                                                          "switch_on")]


def _aho_table() -> str:
    """The ``[aho]`` table of thesis_fig33.toml as written there (mode entrainment, the Fig. 3.3 gains)."""
    text = (example.default_spec_path().parent / "thesis_fig33.toml").read_text()
    return "[aho]" + text.split("[aho]", 1)[1].split("\n[", 1)[0] + "\n"


#: Issue 19's new load with thesis Fig. 3.3's [aho], from the initial estimates (y1, y2) = (1, 0).
COLLAPSING_AHO = ('name = "new_aho"\n[plant]\nm = 0.5\nd = 8.0\nk = 20.0\n' + _aho_table()
                  + "[simulation]\nt_end = 60.0\ny0 = [1.0, 0.0]\n")


def test_a_collapsed_aho_run_is_exit_3_with_a_report(run_cli, write_spec, tmp_path, monkeypatch):
    """Issue 19: the simulate stage formatted the amplitude of a collapsed oscillation (None) and exited 1.

    Through ``cpgdesign example`` (stderr is not a terminal here: the stage lines, no bar), with no
    verification target (the runs of the C are not what this checks: 20 s saved).
    """
    run = example.run_example
    monkeypatch.setattr(example, "run_example", lambda spec, out: run(spec, out, targets=()))
    out = tmp_path / "ex"
    res = run_cli("example", write_spec(COLLAPSING_AHO, "new_aho.toml"), "--out", out)
    assert res.status == 3, res.err
    assert "Traceback" not in res.err and "internal error" not in res.err and "\r" not in res.err
    names = [LINE.fullmatch(ln).group(1) for ln in res.err.splitlines() if LINE.fullmatch(ln)]
    assert names[:2] == ["simulate", "design"]
    assert '"converged": false' in (out / "simulate" / "summary.json").read_text()
    report = (out / "report.md").read_text()
    assert "| simulate | **NOT verified** |" in report and "NOT verified: simulate" in report
    assert "| z_modal | n/a | n/a |" in report  # the collapsed oscillation's amplitude and frequency
    assert "Spec: `new_aho.toml`" in report and str(tmp_path) not in report


def test_conditions_text_names_the_spec_by_its_file_name(run_cli, tmp_path):
    """conditions.txt (the ``rio conditions`` text the example writes) must not leak the spec's absolute path."""
    spec = tmp_path / "deep" / "my_load.toml"
    spec.parent.mkdir()
    spec.write_text(example.default_spec_path().read_text())
    res = run_cli("rio", "conditions", spec.resolve())
    assert res.status == 0, res.err
    assert "(my_load.toml)" in res.out.splitlines()[0] and str(tmp_path) not in res.out

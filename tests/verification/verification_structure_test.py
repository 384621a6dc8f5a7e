"""The verification layer's structure: settings that check themselves, the scenario registry, and its limits.

``verify`` is split into :class:`~cpgdesign.verification.settings.VerifySettings`, scenario
definitions (:mod:`cpgdesign.verification.scenarios`) and the report
(:mod:`cpgdesign.verification.report`); the run names no scenario, the package prints
nothing, and no module or function grows past the sizes the architecture issue set.
No C is built here.
"""

from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import pytest

from cpgdesign.design.errors import SpecError
from cpgdesign.verification import commands
from cpgdesign.verification.scenario_base import ScenarioDefinition
from cpgdesign.verification.scenarios import (KINDS, REGISTRY, SCENARIOS, build_scenario, scenario_definition,
                                              scenario_names)
from cpgdesign.verification.settings import (CONSISTENCY_MAX, DEFAULT_SCENARIO, DISCRETIZATION_MAX,
                                             DOUBLE_ONE_STEP_MAX, TARGETS, VerifySettings, one_step_threshold)

ROOT = Path(__file__).resolve().parents[2]
VERIFICATION = ROOT / "verification"
#: The modules of the split (verification/build.py is not part of it).
MODULES = sorted(set(VERIFICATION.glob("*.py")) - {VERIFICATION / "build.py"}) + [ROOT / "cli/commands/verify.py"]
#: Where no scenario may be named: the run, the report, the figure and the command (settings.py holds
#: DEFAULT_SCENARIO, the name of a run that names none).
GENERIC = [VERIFICATION / n for n in ("run.py", "report.py", "plots.py", "metrics.py", "references.py",
                                      "scenario_base.py")] + [ROOT / "cli/commands/verify.py"]


# ----------------------------------------------------------------------------- settings
def test_settings_defaults_are_the_module_constants():
    s = VerifySettings()
    assert (s.target, s.scenario, s.build_dir, s.with_without) == ("host", DEFAULT_SCENARIO, None, True)
    assert s.discretization_max == DISCRETIZATION_MAX == commands.DISCRETIZATION_MAX == 0.05
    assert dict(s.consistency_max) == dict(CONSISTENCY_MAX) == {"double": 1e-9, "float": 1e-4}
    assert s.double_one_step_max == DOUBLE_ONE_STEP_MAX == 1e-12
    assert commands.TARGETS == TARGETS == ("host", "qemu-cortex-m4", "fmu", "frama-c")
    assert s.one_step_limit("float", 140) == one_step_threshold("float", 140) == 140 * 2.0**-24
    assert s.one_step_limit("double", 140) == 1e-12
    assert VerifySettings(double_one_step_max=1e-10).one_step_limit("double", 140) == 1e-10


def test_settings_are_frozen_and_replaced_by_options():
    s = VerifySettings(target="qemu-cortex-m4", build_dir="b")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.target = "host"
    t = VerifySettings.of(s, scenario="fig33")
    # a relative build directory is made absolute: the harnesses run in directories of their own
    assert (t.target, t.scenario, t.build_dir) == ("qemu-cortex-m4", "fig33", Path("b").absolute())
    assert VerifySettings.of(s) is s and VerifySettings.of(None, target="host") == VerifySettings()


@pytest.mark.parametrize("options, said", [
    ({"target": "arduino"}, "--target: must be one of host, qemu-cortex-m4, fmu, frama-c (got 'arduino')"),
    ({"scenario": ""}, "--scenario: must be a scenario name"),
    ({"scenario": 3}, "--scenario: must be a scenario name"),
    ({"discretization_max": 0.0}, "discretization_max: must be a positive finite number"),
    ({"discretization_max": float("nan")}, "discretization_max: must be a positive finite number"),
    ({"double_one_step_max": True}, "double_one_step_max: must be a positive finite number"),
    ({"consistency_max": {"double": 1e-9}}, "consistency_max: must map double and float"),
    ({"consistency_max": {"double": 1e-9, "float": -1.0}}, "consistency_max.float: must be a positive"),
])
def test_bad_settings_are_spec_errors_naming_the_option(options, said):
    with pytest.raises(SpecError) as err:
        VerifySettings(**options)
    assert str(err.value).startswith(said) and "\n" not in str(err.value)


# ----------------------------------------------------------------------------- the registry
def test_registry_is_the_source_of_the_names():
    assert list(SCENARIOS) == list(KINDS)
    for kind in KINDS:
        defs = [d for d in REGISTRY if kind in d.kinds]
        assert scenario_names(kind) == [d.name for d in defs]
        assert len(set(scenario_names(kind))) == len(defs), kind
        assert DEFAULT_SCENARIO in scenario_names(kind)
        assert all(SCENARIOS[kind][d.name] == d.description for d in defs)
    assert scenario_names("pid") == []
    for d in REGISTRY:
        assert isinstance(d, ScenarioDefinition)
        assert d.name and d.kinds and set(d.kinds) <= set(KINDS) and d.description and d.source
        assert d.__doc__ and d.name in d.__doc__  # each class describes its scenario


def test_unknown_scenario_lists_the_known_names():
    names = scenario_names("rio")
    assert names[:4] == ["nominal", "thesis_table_2_1", "paper_fig2", "physical_load"]
    with pytest.raises(SpecError, match=r"unknown scenario 'fig33' for a rio controller \(known: "
                                        + re.escape(", ".join(names)) + r"\)"):
        scenario_definition("rio", "fig33")
    assert scenario_definition("aho", None).name == DEFAULT_SCENARIO


def test_built_scenario_carries_its_definition():
    import json

    from cpgdesign.codegen.regenerate import GENERATED

    doc = json.loads((GENERATED / "physical_load" / "design.json").read_text())
    for name in scenario_names("rio"):
        d, sc = scenario_definition("rio", name), build_scenario(name, doc)
        assert (sc.name, sc.description, sc.source, sc.checks) == (d.name, d.description, d.source, d.checks)
        assert sc.checks is not d.checks


# ----------------------------------------------------------------------------- the split
def _string_constants(path: Path) -> set[str]:
    return {n.value for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Constant)
            and isinstance(n.value, str)}


@pytest.mark.parametrize("path", GENERIC, ids=lambda p: p.name)
def test_run_and_report_name_no_scenario(path):
    # a name that is also a verify option (rig: --rig, VerifySettings.rig and Scenario.rig, the rig model) is not
    # a scenario reference there
    options = {f.name for f in dataclasses.fields(VerifySettings)}
    names = {n for table in SCENARIOS.values() for n in table} - options
    text = path.read_text()
    assert not [n for n in names if re.search(rf"\b{n}\b", text)], path.name
    assert not names & _string_constants(path)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_modules_and_functions_stay_small(path):
    text = path.read_text()
    assert text.count("\n") <= 620, f"{path.name}: {text.count(chr(10))} lines"
    long = [f"{n.name}: {n.end_lineno - n.lineno + 1}" for n in ast.walk(ast.parse(text))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > 80]
    assert not long, f"{path.name}: {long}"


def test_verification_prints_nothing_and_imports_no_cli():
    for path in VERIFICATION.glob("*.py"):
        tree = ast.parse(path.read_text())
        calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "print"]
        assert not calls, path.name
        top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
        assert not [n for n in top if "cli" in (getattr(n, "module", "") or "")], path.name


def test_matplotlib_only_in_the_plots_module():
    users = sorted(p.name for p in VERIFICATION.glob("*.py") if "matplotlib" in p.read_text())
    assert users == ["plots.py"]

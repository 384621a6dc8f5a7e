"""The front door (``cpgdesign.flow``): design -> C -> verification from Python, as the command line does it.

Sources: issue 21's done-when (``design(spec).codegen(...).verify("nominal")`` runs from Python) and
the command line's own outputs for the same spec: ``cpgdesign codegen`` on the design.json the
front door writes must give the bytes the front door's codegen gives.
"""

from __future__ import annotations

import json

import pytest

from cpgdesign.codegen.pipeline import plan_codegen
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.codegen.settings import CodegenSettings
from cpgdesign.design.documents import load_design
from cpgdesign.design.errors import SpecError
from cpgdesign.flow import DesignResult, Generated, design, load_generated

EXAMPLES = GENERATED.parent / "design" / "spec" / "examples"


@pytest.fixture(scope="module")
def physical_load() -> DesignResult:
    return design(EXAMPLES / "physical_load.toml")


def test_design_makes_the_commands_design(physical_load):
    d = physical_load
    assert d.kind == "rio" and d.verified and d.failed == []
    shipped = json.loads((GENERATED / "physical_load" / "design.json").read_text())
    for k, v in shipped["params"].items():
        assert getattr(d.document.params, k) == pytest.approx(v, rel=1e-9), k
    assert d.document.floquet_max == pytest.approx(shipped["floquet_max"], rel=1e-6)
    text = d.report()
    assert text.startswith("#") and "physical_load" in text


def test_write_and_plot_give_the_commands_files(physical_load, tmp_path):
    path = physical_load.write(tmp_path / "design")
    assert path == tmp_path / "design" / "design.json" and load_design(path).verified
    names = {p.name for p in (tmp_path / "design").iterdir()}
    assert {"design.json", "report.md", "zeta_scan.png", "floquet.png", "orbit.png"} <= names


def test_codegen_then_verify_from_python(physical_load, tmp_path, run_cli):
    g = physical_load.codegen(tmp_path / "c")
    assert isinstance(g, Generated) and g.certified and any("sampled-data certificate" in m for m in g.messages)
    r = run_cli("codegen", physical_load.write(tmp_path / "design"), "--out", tmp_path / "cli")
    assert r.status == 0, r.err
    for name in ("physical_load.c", "physical_load.h", "design.json"):  # the bytes cpgdesign codegen writes
        assert (tmp_path / "c" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    v = g.verify("nominal", out_dir=tmp_path / "v")
    assert v.document.pass_, v.document.failed
    assert (tmp_path / "v" / "verify.json").is_file()
    sys = g.nlsys()
    assert sys.dt == 0.001 and sys.ninputs == 1


def test_an_aho_and_a_modal_rio_take_the_same_door(tmp_path):
    for example, kind in (("thesis_fig33", "aho"), ("two_dof_rayleigh", "rio_modal")):
        d = design(EXAMPLES / f"{example}.toml")
        assert d.kind == kind and d.verified, (example, d.failed)
        assert d.report().startswith(f"# {example}") or kind == "rio"
        g = d.codegen(tmp_path / example)
        assert g.verify().document.pass_, example


def test_load_generated_verifies_a_shipped_directory(tmp_path):
    import shutil

    shutil.copytree(GENERATED / "thesis_sec26" / "double", tmp_path / "g")
    g = load_generated(tmp_path / "g")
    assert g.certified is None and g.controller.name == "thesis_sec26"
    assert g.verify(out_dir=tmp_path / "v").document.pass_


def test_a_refused_codegen_is_a_one_line_error_and_writes_nothing(tmp_path):
    doc = json.loads((GENERATED / "physical_load" / "design.json").read_text())
    doc["floquet_max"] = 0.5 * doc["floquet_max"]  # the claim no longer matches the recomputed certificate
    (tmp_path / "design.json").write_text(json.dumps(doc))
    plan = plan_codegen(tmp_path / "design.json", CodegenSettings())
    assert plan.refused is not None and "--force" in plan.refused
    with pytest.raises(ValueError, match="refused"):
        plan.write(tmp_path / "out")
    assert not (tmp_path / "out").exists()
    d = design(EXAMPLES / "physical_load.toml")
    with pytest.raises(SpecError, match="^--dt"):
        d.codegen(tmp_path / "c", dt=-1.0)
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("doc, heading", [("docs/python.md", "## Design, C and verification in three calls"),
                                          ("README.md", "### From Python")])
def test_the_docs_block_runs_as_written(tmp_path, monkeypatch, doc, heading):
    """The cpgdesign.flow blocks of docs/python.md and README.md, as they stand, from a directory with the specs."""
    import re

    text = (GENERATED.parent / doc).read_text()
    section = text[text.index(heading):]
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    (tmp_path / "design").symlink_to(GENERATED.parent / "design")
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    exec(compile(block, "docs/python.md", "exec"), env)  # noqa: S102 (the documented example)
    assert env["d"].verified and (tmp_path / "out" / "physical_load" / "c" / "double" / "manifest.json").is_file()
    if "v" in env:
        assert env["v"].document.pass_
        assert (tmp_path / "out" / "physical_load" / "verify" / "verify.json").is_file()
        assert (tmp_path / "out" / "physical_load" / "design" / "report.md").is_file()

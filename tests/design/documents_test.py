"""design.json, manifest.json and verify.json: one class each, its JSON Schema, read/write and errors.

Sources of the expected values: the files the toolkit itself writes (generated/, fresh designs of
the bundled examples, a verify run) validated by the ``jsonschema`` library against
``cpgdesign schema KIND``; the schema's keys against the class's dataclass fields; legacy files
from before ``schema_version`` rebuilt from this test's own edit of a current file.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import jsonschema
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpgdesign.design.documents import (AHODesignDocument, DesignDocument, ManifestDocument, RIODesignDocument,
                                        RIOModalDesignDocument, VerifyDocument, load_design, schema)
from cpgdesign.design.documents.base import Record
from cpgdesign.design.errors import SpecError

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "generated"
DESIGNS = sorted(GENERATED.glob("*/design.json")) + sorted(GENERATED.glob("*/*/design.json"))
MANIFESTS = sorted(GENERATED.glob("*/*/manifest.json"))
KIND_OF = {"physical_load": RIODesignDocument, "thesis_sec26": RIODesignDocument,
           "two_dof_rayleigh": RIOModalDesignDocument, "thesis_fig33": AHODesignDocument,
           "thesis_fig34": AHODesignDocument}


def _validator(kind):
    s = schema(kind)
    jsonschema.Draft202012Validator.check_schema(s)
    return jsonschema.Draft202012Validator(s)


@pytest.mark.parametrize("kind", ["design", "manifest", "verify"])
def test_schema_command_prints_a_valid_schema(run_cli, kind):
    r = run_cli("schema", kind)
    assert r.status == 0, r.err
    printed = json.loads(r.out)
    jsonschema.Draft202012Validator.check_schema(printed)
    assert printed == schema(kind)


def test_schema_command_unknown_kind_exit_2(run_cli):
    r = run_cli("schema", "report")
    assert r.status == 2
    assert "kind" in r.err


@pytest.mark.parametrize("path", DESIGNS, ids=lambda p: str(p.relative_to(GENERATED)))
def test_generated_design_validates_and_round_trips(path):
    raw = json.loads(path.read_text())
    _validator("design").validate(raw)
    doc = load_design(path)
    example = path.relative_to(GENERATED).parts[0]
    assert type(doc) is KIND_OF[example]
    assert doc.to_dict() == raw and list(doc.to_dict()) == list(raw)
    assert doc.text() == path.read_text()
    assert doc.source_sha256 == doc.sha256()


@pytest.mark.parametrize("path", MANIFESTS, ids=lambda p: str(p.relative_to(GENERATED)))
def test_generated_manifest_validates_and_names_the_design_copy(path):
    raw = json.loads(path.read_text())
    _validator("manifest").validate(raw)
    m = ManifestDocument.read(path)
    assert m.to_dict() == raw
    copy = path.parent / m.design.file
    assert copy.is_file()
    assert load_design(copy).source_sha256 == m.design.sha256
    assert m.controller == load_design(copy).controller


@pytest.mark.parametrize("cls", [RIODesignDocument, RIOModalDesignDocument, AHODesignDocument, ManifestDocument,
                                 VerifyDocument])
def test_schema_keys_are_the_class_fields(cls):
    s = cls.schema()
    names = [cls.JSON_NAMES.get(f.name, f.name) for f in dataclasses.fields(cls)]
    assert list(s["properties"]) == names
    required = [cls.JSON_NAMES.get(f.name, f.name) for f in dataclasses.fields(cls)
                if not f.metadata.get("optional") and f.default is dataclasses.MISSING]
    assert s["required"] == required
    assert s["additionalProperties"] is False
    # nested records carry their own properties
    for f in dataclasses.fields(cls):
        sub = s["properties"][cls.JSON_NAMES.get(f.name, f.name)]
        if "properties" in sub:
            assert sub["additionalProperties"] is False


def test_contract_keys_present_in_schemas():
    """The keys of the contract (docs/documents.md) are properties, never renamed."""
    rio = RIODesignDocument.schema()["properties"]
    for k in ("name", "controller", "params", "kappa", "zeta", "zeta_interval", "floquet_max", "forced_floquet_max",
              "conditions", "verified", "schema_version"):
        assert k in rio
    assert set(rio["params"]["properties"]) == {"g", "h", "mu", "varpi", "delta"}
    ver = VerifyDocument.schema()["properties"]
    for k in ("pass", "target", "scenario", "max_rel_error", "discretization_error", "tracking_error", "effort_ratio"):
        assert k in ver
    man = ManifestDocument.schema()["properties"]
    assert {"name", "controller", "real", "dt", "substeps", "nx", "nz", "u_max", "design", "files"} <= set(man)


@pytest.fixture(scope="module")
def fresh_designs():
    """Fresh design documents of the three kinds from the bundled examples (what rio/aho design write)."""
    from cpgdesign.codegen.regenerate import run_design

    return {ex: run_design(ex) for ex in ("thesis_sec26", "two_dof_rayleigh", "thesis_fig33")}


def test_fresh_designs_validate(fresh_designs, tmp_path):
    v = _validator("design")
    for ex, doc in fresh_designs.items():
        assert type(doc) is KIND_OF[ex]
        p = doc.write(tmp_path / f"{ex}.json")
        v.validate(json.loads(p.read_text()))
        back = load_design(p)  # reads back as the document at its stated precision, and writes the same bytes
        assert back.to_dict() == doc.stated_dict() and back.text() == p.read_text() == doc.text()
        if ex != "two_dof_rayleigh":
            assert back != doc  # the stated precision dropped digits (the modal design's figures happen to be short)


def test_cli_design_outputs_validate(run_cli, tmp_path):
    """`rio design` (1 DOF and modal) and `aho design` write design.json through the classes."""
    ex = ROOT / "design" / "spec" / "examples"
    v = _validator("design")
    for spec, kind in (("thesis_sec26", "rio"), ("two_dof_rayleigh", "rio"), ("thesis_fig31", "aho")):
        out = tmp_path / spec
        r = run_cli(kind, "design", ex / f"{spec}.toml", "--out", out)
        assert r.status in (0, 3), r.err
        v.validate(json.loads((out / "design.json").read_text()))


def test_legacy_design_without_schema_version_is_upgraded(tmp_path):
    for ex in ("physical_load", "two_dof_rayleigh", "thesis_fig34"):
        raw = json.loads((GENERATED / ex / "design.json").read_text())
        raw.pop("schema_version")
        if ex == "two_dof_rayleigh":
            raw["controller"] = "rio"  # the n-DOF RIO's discriminator before schema_version 1
        p = tmp_path / f"{ex}.json"
        p.write_text(json.dumps(raw))
        doc = load_design(p)
        assert type(doc) is KIND_OF[ex]
        assert doc.schema_version == 1
        _validator("design").validate(doc.to_dict())


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.pop("kappa"), r"design.json: kappa: missing$"),
    (lambda d: d.update(extra=1), r"design.json: extra: unknown key$"),
    (lambda d: d["params"].update(h="0.1"), r"design.json: params.h: must be a number \(got '0.1'\)$"),
    (lambda d: d["params"].update(varpi=-0.1), r"design.json: params.varpi: must be > 0 "),
    (lambda d: d.update(schema_version=7), r"design.json: schema_version: must be one of 1 "),
    (lambda d: d.update(controller="pid"), r"design.json: controller: must be one of 'rio', 'rio_modal', 'aho'"),
    (lambda d: d["plant"].pop("m"), r"design.json: plant.m: missing$"),
    (lambda d: d["multipliers"].append([1.0]), r"design.json: multipliers\[6\]: has 1 entries"),
])
def test_bad_design_is_one_line_naming_the_key(tmp_path, edit, match):
    raw = json.loads((GENERATED / "physical_load" / "design.json").read_text())
    edit(raw)
    p = tmp_path / "design.json"
    p.write_text(json.dumps(raw))
    with pytest.raises(SpecError, match=match) as info:
        load_design(p)
    assert "\n" not in str(info.value)


def test_nan_token_names_the_key(tmp_path):
    text = (GENERATED / "physical_load" / "design.json").read_text().replace('"kappa": 0.', '"kappa": NaN, "x": 0.')
    p = tmp_path / "design.json"
    p.write_text(text)
    with pytest.raises(SpecError, match=r"design.json: kappa: must be finite"):
        load_design(p)


def test_modal_shapes_checked_against_n(tmp_path):
    raw = json.loads((GENERATED / "two_dof_rayleigh" / "design.json").read_text())
    raw["params"]["g"] = raw["params"]["g"][:1]
    p = tmp_path / "design.json"
    p.write_text(json.dumps(raw))
    with pytest.raises(SpecError, match=r"params.g: must have 2 entries"):
        load_design(p)


_JSON = st.recursive(st.none() | st.booleans() | st.integers(-5, 5) | st.floats(-1e3, 1e3) | st.text(max_size=4),
                     lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=3), c, max_size=3),
                     max_leaves=6)


def _leaves(v, where=()):
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _leaves(x, (*where, k))
    elif isinstance(v, list) and v:
        for i, x in enumerate(v):
            yield from _leaves(x, (*where, i))
    else:
        yield where


def _set(doc, where, value):
    d = doc
    for k in where[:-1]:
        d = d[k]
    d[where[-1]] = value


@pytest.mark.parametrize("example", ["physical_load", "two_dof_rayleigh", "thesis_fig34"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_edit_reads_or_fails_with_one_line(tmp_path, example, data):
    """Replace any value of a valid design.json by any JSON value: the file reads, or a one-line
    SpecError names the file; never another exception."""
    raw = json.loads((GENERATED / example / "design.json").read_text())
    leaves = list(_leaves(raw))
    where = data.draw(st.sampled_from(leaves))
    _set(raw, where, data.draw(_JSON))
    p = tmp_path / "design.json"
    p.write_text(json.dumps(raw))
    try:
        doc = load_design(p)
    except SpecError as exc:
        msg = str(exc)
        assert msg.startswith(f"{p}: ") and "\n" not in msg
    else:
        assert isinstance(doc, DesignDocument)
        _validator("design").validate(doc.to_dict())


def test_verify_json_validates_and_moved_gendir_verifies(run_cli, tmp_path):
    """A generated directory moved elsewhere verifies with `cpgdesign verify DIR` alone."""
    moved = tmp_path / "somewhere" / "else"
    shutil.copytree(GENERATED / "thesis_sec26" / "double", moved)
    assert not (moved.parent / "design.json").exists()
    r = run_cli("verify", moved, "--out", tmp_path / "v")
    assert r.status == 0, r.err
    raw = json.loads((tmp_path / "v" / "verify.json").read_text())
    _validator("verify").validate(raw)
    v = VerifyDocument.read(tmp_path / "v" / "verify.json")
    assert v.passed is True and v.to_dict() == raw


def test_edited_design_copy_is_refused(run_cli, tmp_path):
    """verify trusts no edited file: the copy must have the manifest's sha256."""
    moved = tmp_path / "gen"
    shutil.copytree(GENERATED / "thesis_sec26" / "double", moved)
    raw = json.loads((moved / "design.json").read_text())
    raw["params"]["g"] *= 2
    (moved / "design.json").write_text(json.dumps(raw, indent=2) + "\n")
    r = run_cli("verify", moved, "--out", tmp_path / "v")
    assert r.status == 2
    assert "sha256" in r.err and not (tmp_path / "v").exists()


def test_records_have_docs():
    """Every key of every document is described (the reference docs are generated from these)."""
    def walk(s, where):
        for k, sub in s.get("properties", {}).items():
            assert sub.get("description"), f"{where}.{k}"
            walk(sub, f"{where}.{k}")
    for kind in ("manifest", "verify"):
        walk(schema(kind), kind)
    for cls in (RIODesignDocument, RIOModalDesignDocument, AHODesignDocument):
        walk(cls.schema(), cls.__name__)
    assert issubclass(RIODesignDocument, Record)


def test_docs_documents_md_is_generated_from_the_schemas():
    """docs/documents.md is the output of the reference generator (rerun it with --update)."""
    from cpgdesign.design.documents.reference import DOCS_FILE, markdown

    assert (ROOT / DOCS_FILE).read_text(encoding="utf-8") == markdown()


def test_python_api_load_design_is_the_document_reader():
    """cpgdesign.design.load_design(PATH) (the Python API) returns the document object of its kind."""
    import cpgdesign.design

    doc = cpgdesign.design.load_design(GENERATED / "thesis_fig34" / "design.json")
    assert isinstance(doc, AHODesignDocument) and doc.n == 3 and doc.mode == "entrainment"


def test_ragged_averaged_matrix_is_refused_by_name(tmp_path):
    """A ragged B of Lemma 1 in an AHO design.json (found by the fuzz suite: it reached the re-certification)."""
    raw = json.loads((GENERATED / "thesis_fig33" / "design.json").read_text())
    raw["averaged_matrix"][0] = []
    p = tmp_path / "design.json"
    p.write_text(json.dumps(raw))
    with pytest.raises(SpecError, match=r"averaged_matrix: must be a square matrix \(got rows of different lengths\)"):
        load_design(p)

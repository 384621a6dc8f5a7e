"""The trust chain design.json -> codegen -> verify: no stage believes a flag or a hash it can check.

* codegen recomputes a design's certificate from its parameters (:mod:`cpgdesign.design.certify`)
  and refuses, with exit 3 and one line, a design whose ``verified`` or values disagree with it;
* verify refuses (exit 2, one line naming the file and key) a generated directory whose files do
  not have the manifest's sha256, or whose header disagrees with the manifest;
* verify fails (exit 3, ``failed`` names it) C whose object has a mutable global, or references
  the heap or stdio, on the host and on the Cortex-M4F.

Each case was measured to get through before the check existed (generated, or verified with exit
0; a manifest saying ``"real": "float"`` for double C crashed with a segmentation fault, ``"nx": 1``
with a bus error).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
from pathlib import Path

import pytest

from conftest import EXAMPLES
from cpgdesign.design.certify import recertify
from cpgdesign.design.documents import load_design
from cpgdesign.verification.build import build_m4_object, read_manifest, symbol_tool
from cpgdesign.verification.trust import object_failures

GENERATED = Path(__file__).resolve().parents[2] / "generated"
needs_arm = pytest.mark.requires_tools("arm-none-eabi-gcc", "arm-none-eabi-nm")


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def _write(path: Path, doc: dict) -> Path:
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def _generated_design(name: str) -> dict:
    return json.loads((GENERATED / name / "design.json").read_text())


# ----------------------------------------------------------------------------- codegen re-certifies
@pytest.fixture(scope="module")
def failing_design() -> dict:
    """A real design whose routh and floquet fail: thesis sec. 2.6 with mu = 1.2 outside (1, 1 + epsilon)."""
    from cpgdesign.design.rio.design import design_rio
    from cpgdesign.design.spec.parse import load_spec

    spec = load_spec(EXAMPLES / "thesis_sec26.toml")
    spec = dataclasses.replace(spec, name="bad_mu", rio=dataclasses.replace(spec.rio, mu=1.2))
    doc = design_rio(spec).to_dict()
    assert doc["failed"] == ["routh", "floquet"] and doc["verified"] is False
    return doc


def test_codegen_refuses_verified_edited_over_its_own_failed_list(run_cli, tmp_path, failing_design):
    doc = dict(failing_design, verified=True)  # the measured defect: failed still names routh, floquet
    path = _write(tmp_path / "design.json", doc)
    r = run_cli("codegen", path, "--out", tmp_path / "c")
    assert r.status == 3, r.err
    line = _one_line(r.err)
    assert "verified" in line and "routh" in line and "floquet" in line
    assert not (tmp_path / "c").exists()
    forced = run_cli("codegen", path, "--force", "--out", tmp_path / "f")
    assert forced.status == 3 and (tmp_path / "f" / "bad_mu.c").is_file()


def test_codegen_refuses_a_doubled_gain(run_cli, tmp_path):
    doc = _generated_design("thesis_sec26")
    doc["params"]["g"] *= 2  # conditions, verified and failed untouched
    r = run_cli("codegen", _write(tmp_path / "design.json", doc), "--out", tmp_path / "c")
    assert r.status == 3, r.err
    line = _one_line(r.err)
    assert "params.g" in line and "(11a)" in line
    assert not (tmp_path / "c").exists()


def test_codegen_refuses_mu_outside_the_interval(run_cli, tmp_path):
    doc = _generated_design("thesis_sec26")
    doc["params"]["mu"] = 1 + 2 * doc["epsilon"]  # zeta leaves the Hurwitz interval of (27)
    r = run_cli("codegen", _write(tmp_path / "design.json", doc), "--out", tmp_path / "c")
    assert r.status == 3, r.err
    line = _one_line(r.err)
    assert line.split("certificate re-check: ")[1].startswith("routh: recomputed fails")
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("name,edit,key", [
    ("two_dof_rayleigh", lambda d: d["params"]["h"].__setitem__(1, 3 * d["params"]["h"][1]), "mode 2: params.g"),
    ("two_dof_rayleigh", lambda d: d["E"][0].__setitem__(1, 0.0), "modal_basis"),
    ("thesis_fig34", lambda d: d["params"].__setitem__("kappa", 30 * d["params"]["kappa"]), "floquet"),
    ("thesis_fig34", lambda d: d["modal"]["t_out"][0].__setitem__(1, 0.5), "modal.t_out[0, 1]"),
])
def test_codegen_refuses_tampered_modal_and_aho_designs(run_cli, tmp_path, name, edit, key):
    doc = _generated_design(name)
    edit(doc)
    r = run_cli("codegen", _write(tmp_path / "design.json", doc), "--out", tmp_path / "c")
    assert r.status == 3, r.err
    assert f"certificate re-check: {key}" in _one_line(r.err)
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("name", ["thesis_sec26", "physical_load", "two_dof_rayleigh", "thesis_fig33",
                                  "thesis_fig34"])
def test_bundled_designs_recertify(name):
    cert = recertify(load_design(GENERATED / name / "design.json"))
    assert cert.ok, cert.problem()
    assert cert.holds and cert.problem() is None
    assert {c.kind for c in cert.checks} == {"condition", "value", "claim"}
    assert 0 < cert.timings["total"] < 30


def test_codegen_of_a_verified_design_says_it_was_recomputed(run_cli, tmp_path):
    r = run_cli("codegen", GENERATED / "thesis_sec26" / "design.json", "--out", tmp_path / "c")
    assert r.status == 0, r.err
    assert "certificate recomputed" in r.err and (tmp_path / "c" / "thesis_sec26.c").is_file()


# ----------------------------------------------------------------------------- verify: hashes and header
def _copy(tmp_path: Path, example: str = "thesis_sec26", real: str = "double") -> Path:
    gd = tmp_path / "gen"
    shutil.copytree(GENERATED / example / real, gd)
    return gd


def _rehash(gd: Path) -> None:
    """Make the manifest's sha256 agree with the files as they are now (what an attacker would do)."""
    mp = gd / "manifest.json"
    man = json.loads(mp.read_text())
    for fname in man["files"]:
        man["files"][fname] = hashlib.sha256((gd / fname).read_bytes()).hexdigest()
    man["design"]["sha256"] = hashlib.sha256((gd / man["design"]["file"]).read_bytes()).hexdigest()
    mp.write_text(json.dumps(man, indent=2) + "\n")


def _edit_manifest(gd: Path, **changes) -> None:
    """Change manifest keys; a new ``nx`` / ``nz`` resizes the per-state / per-DOF lists too, so the
    manifest is consistent in itself (its own checks pass) and only the header disagrees."""
    mp = gd / "manifest.json"
    man = json.loads(mp.read_text())
    man.update(changes)
    sized = {"nx": [("state_names",), ("x0",), ("envelope", "x_max")],
             "nz": [("envelope", "z_max"), ("envelope", "dz_max")]}
    for key, paths in sized.items():
        if key in changes:
            for path in paths:
                parent = man
                for k in path[:-1]:
                    parent = parent.get(k) or {}
                if path[-1] in parent:
                    lst = parent[path[-1]]
                    parent[path[-1]] = (lst * changes[key])[:changes[key]]
    mp.write_text(json.dumps(man, indent=2) + "\n")


@pytest.mark.parametrize("fname", ["design.json", "thesis_sec26.c", "thesis_sec26.h", "Makefile"])
def test_verify_refuses_a_file_whose_sha256_differs(run_cli, tmp_path, fname):
    gd = _copy(tmp_path)
    p = gd / fname
    p.write_text(p.read_text() + "\n")
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 2, r.err
    line = _one_line(r.err)
    assert f"{fname}: sha256" in line and "differs" in line
    assert not (tmp_path / "v").exists()


@pytest.mark.parametrize("changes,key", [
    ({"real": "float"}, "real"),  # measured: exit 139 (segmentation fault), nothing printed
    ({"nx": 1}, "nx"),  # measured: exit 135 (bus error)
    ({"nz": 2}, "nz"),
    ({"substeps": 3}, "substeps"),
])
def test_verify_refuses_a_manifest_that_disagrees_with_the_header(run_cli, tmp_path, changes, key):
    gd = _copy(tmp_path)
    _edit_manifest(gd, **changes)  # the manifest holds the hashes, so it is checked against the header
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 2, r.err
    line = _one_line(r.err)
    assert "thesis_sec26.h" in line and f"manifest.json {key} is" in line
    assert not (tmp_path / "v").exists()


@pytest.mark.parametrize("old,new,says", [
    ("typedef double thesis_sec26_real;", "typedef float thesis_sec26_real;",
     "thesis_sec26_real is 'float' but {mp} real is 'double'"),
    ("#define THESIS_SEC26_NX 4", "#define THESIS_SEC26_NX 3", "THESIS_SEC26_NX is 3 but {mp} nx is 4"),
    ("const thesis_sec26_real *z", "thesis_sec26_real *z", "thesis_sec26_step is declared"),
])
def test_verify_refuses_an_edited_header_even_with_consistent_hashes(run_cli, tmp_path, old, new, says):
    gd = _copy(tmp_path)
    h = gd / "thesis_sec26.h"
    assert old in h.read_text()
    h.write_text(h.read_text().replace(old, new))
    _rehash(gd)  # the sha256 agree: the header itself is checked against the manifest
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 2, r.err
    assert says.format(mp=gd / "manifest.json") in _one_line(r.err)
    assert not (tmp_path / "v").exists()


# ----------------------------------------------------------------------------- verify: the objects
_HEADER_LINE = '#include "thesis_sec26.h"\n'
EDITS = {
    "mutable_global": ("", "static unsigned long thesis_sec26_calls;\n", "thesis_sec26_calls++;",
                       "mutable globals in .data/.bss: thesis_sec26_calls"),
    "initialised_global": ("", "int thesis_sec26_mode = 1;\n", "",
                           "mutable globals in .data/.bss: thesis_sec26_mode (D)"),
    "malloc": ("#include <stdlib.h>\n", "", "{ void *volatile p = malloc(8); free(p); }",
               "heap / stdio / process calls: free, malloc"),
    "printf": ("#include <stdio.h>\n", "", 'printf("init %d\\n", 1);', "heap / stdio / process calls: "),
}


def _edit_c(gd: Path, edit: str, name: str = "thesis_sec26") -> None:
    include, top, in_init, _ = EDITS[edit]
    c = gd / f"{name}.c"
    text = c.read_text()
    assert _HEADER_LINE.replace("thesis_sec26", name) in text
    text = text.replace(_HEADER_LINE.replace("thesis_sec26", name),
                        _HEADER_LINE.replace("thesis_sec26", name) + include + top, 1)
    marker = f"void {name}_init({name}_state *s)\n{{\n"
    assert marker in text
    text = text.replace(marker, marker + "    " + in_init + "\n", 1)
    c.write_text(text)


@pytest.mark.parametrize("edit", list(EDITS))
def test_verify_fails_c_with_mutable_globals_heap_or_stdio(run_cli, tmp_path, edit):
    gd = _copy(tmp_path)
    _edit_c(gd, edit)
    _rehash(gd)  # else the sha256 check refuses the edited C before anything is built
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 3, r.err
    doc = json.loads((tmp_path / "v" / "verify.json").read_text())
    assert doc["pass"] is False
    found = [f for f in doc["failed"] if f.startswith("object (host): ")]
    assert found and EDITS[edit][3] in found[0], doc["failed"]
    if edit == "printf":
        assert "printf" in found[0]


def test_generated_objects_are_clean_on_the_host(tmp_path):
    from cpgdesign.verification.build import build_host_object

    for example, real in (("thesis_sec26", "double"), ("thesis_fig34", "float"), ("two_dof_rayleigh", "float")):
        m = read_manifest(GENERATED / example / real)
        obj = build_host_object(m, tmp_path / "b").path
        assert object_failures(obj, symbol_tool("host"), "host") == []


@needs_arm
@pytest.mark.parametrize("edit", [None, *EDITS])
def test_cortex_m4_object_check(tmp_path, edit):
    gd = _copy(tmp_path, real="float")
    if edit is not None:
        _edit_c(gd, edit)
    m = read_manifest(gd)
    obj = build_m4_object(m, tmp_path / "b").path
    found = object_failures(obj, symbol_tool("qemu-cortex-m4"), "qemu-cortex-m4")
    if edit is None:
        assert found == []
    else:
        assert len(found) == 1 and found[0].startswith("object (qemu-cortex-m4): ") and EDITS[edit][3] in found[0]


@pytest.mark.requires_tools("arm-none-eabi-gcc", "arm-none-eabi-nm", "qemu-system-arm")
def test_verify_on_qemu_fails_a_mutable_global(run_cli, tmp_path):
    gd = _copy(tmp_path, real="float")
    _edit_c(gd, "mutable_global")
    _rehash(gd)
    r = run_cli("verify", gd, "--target", "qemu-cortex-m4", "--out", tmp_path / "v")
    assert r.status == 3, r.err
    failed = json.loads((tmp_path / "v" / "verify.json").read_text())["failed"]
    for where in ("host", "qemu-cortex-m4"):
        assert any(f.startswith(f"object ({where}): mutable globals") for f in failed), failed

"""``cpgdesign verify GENDIR --target frama-c``: the proof as a verification run (verification/proof_verify.py).

Its verify.json is checked against :func:`cpgdesign.verification.proof.prove` called here with the same input
models, its verdict against that result's own ``proved``, and its refusals (another scenario, no frama-c, an edited
C) against the bad-input rules.  Needs ``frama-c`` (``tools/setup.sh``) except for the refusals.
"""

from __future__ import annotations

import json
import shutil

import pytest

from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification import proof
from conftest import assert_bad_input

GENDIR = GENERATED / "physical_load" / "float"


@pytest.mark.requires_tools("frama-c")
def test_the_frama_c_target_records_both_analyses_and_passes_only_on_a_proof(run_cli, tmp_path):
    out = tmp_path / "v"
    res = run_cli("verify", GENDIR, "--target", "frama-c", "--out", out)
    doc = json.loads((out / "verify.json").read_text())
    direct = {"finite": proof.prove(GENDIR, nonfinite=False), "nonfinite": proof.prove(GENDIR, nonfinite=True)}
    for model, r in direct.items():
        rec = doc["proof"][model]
        assert rec["alarm_count"] == r.alarm_count and rec["assertion"] == r.assertion and rec["proved"] == r.proved
        assert [a["kind"] for a in rec["alarms"]] == [a.kind for a in r.alarms]
        assert any(a.startswith("inputs: ") and ("NaN" in a) == (model == "nonfinite") for a in rec["assumptions"])
    proved = all(r.proved for r in direct.values())
    assert doc["pass"] is proved and res.status == (0 if proved else 3), res.err
    assert (doc["target"], doc["scenario"], doc["real"], doc["samples"]) == ("frama-c", "any_input", "float", 100)
    assert [doc[k] for k in ("max_rel_error", "discretization_error", "tracking_error", "effort_ratio")] == [None] * 4
    assert bool(doc["failed"]) is not proved
    if not direct["finite"].proved and direct["finite"].alarms:  # the count and the kinds are named
        assert any(f"{direct['finite'].alarm_count} alarms" in f for f in doc["failed"])
    assert res.err.startswith(f"verify physical_load [frama-c, any_input]: {'pass' if proved else 'FAIL'}; ")
    assert not (out / "verify.png").exists()  # nothing ran in closed loop: no figure


def test_the_frama_c_target_takes_no_scenario(run_cli, tmp_path):
    out = tmp_path / "v"
    assert_bad_input(run_cli("verify", GENDIR, "--target", "frama-c", "--scenario", "rig", "--out", out),
                     "--scenario", out)


def test_the_frama_c_target_without_frama_c_is_bad_input(run_cli, tmp_path, monkeypatch):
    monkeypatch.setattr(proof, "frama_c", lambda: None)
    out = tmp_path / "v"
    line = assert_bad_input(run_cli("verify", GENDIR, "--target", "frama-c", "--out", out), "--target frama-c", out)
    assert "frama-c-base" in line


def test_the_frama_c_target_checks_the_files_first(run_cli, tmp_path):
    """An edited C is refused before it is analysed, as by every target (the manifest's sha256)."""
    gendir = tmp_path / "c"
    shutil.copytree(GENDIR, gendir)
    src = gendir / "physical_load.c"
    src.write_text(src.read_text().replace("return", "return ", 1))
    out = tmp_path / "v"
    assert_bad_input(run_cli("verify", gendir, "--target", "frama-c", "--out", out), "sha256", out)

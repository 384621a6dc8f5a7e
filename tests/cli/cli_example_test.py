"""`cpgdesign example`: the main job of README.md on the bundled physical-load spec."""

from __future__ import annotations

import json
import re

from cpgdesign.cli.example import default_spec_path


def test_example_runs_every_stage(run_cli, tmp_path):
    out = tmp_path / "ex"
    res = run_cli("example", "--out", out)
    assert res.status == 0, res.err
    report = (out / "report.md").read_text()
    assert "all stages verified" in report
    for f in ("region/region.csv", "region/region.png", "conditions.txt", "conditions.tex", "design/design.json",
              "design/report.md", "design/zeta_scan.png", "design/floquet.png", "design/orbit.png",
              "c/double/physical_load.h", "c/double/physical_load.c", "c/float/physical_load.c",
              "c/float/manifest.json", "verify/double_host/verify.json", "verify/float_host/verify.json",
              "verify/double_host/verify.png"):
        assert (out / f).stat().st_size > 0, f
    doc = json.loads((out / "design" / "design.json").read_text())
    assert doc["name"] == "physical_load" and doc["verified"] is True
    # the report quotes the design's own numbers, not a copy of something else
    assert f"{doc['params']['g']:.6g}" in report
    man = json.loads((out / "c" / "float" / "manifest.json").read_text())
    assert man["real"] == "float" and man["name"] == "physical_load"
    ver = json.loads((out / "verify" / "float_host" / "verify.json").read_text())
    assert ver["pass"] is True and ver["target"] == "host" and ver["scenario"] == "nominal"
    assert ver["effort_ratio"] < 1  # the assistive controller takes effort off the human
    assert "| float | host | yes |" in report
    # what tests/cli/cli_example_kinds_test.py checks of every example (this one runs here, not there)
    assert "**Verdict:** all stages verified." in report and "NOT verified" not in report
    for link in re.findall(r"!?\[[^\]]*\]\(([^)\s]+)\)", report):
        if not re.match(r"[a-z]+:|#", link):
            assert (out / link).resolve().is_file(), link
    verifies = sorted(p.parent.name for p in (out / "verify").glob("*/verify.json"))
    assert {"double_host", "float_host"} <= set(verifies)
    for name in verifies:
        v = json.loads((out / "verify" / name / "verify.json").read_text())
        assert v["pass"] is True and v["scenario"] == "nominal", name
    # switch_on too (issue 19): the float C on the host, in the report's stage table and its own section
    so = json.loads((out / "verify" / "switch_on" / "float_host" / "verify.json").read_text())
    assert so["scenario"] == "switch_on" and so["real"] == "float" and so["target"] == "host"
    assert so["pass"] is True and so["status_counts"]["FAULT"] == 0, so["failed"]
    assert "| switch_on | verified |" in report and "## 6. Scenario `switch_on`" in report
    # one progress line per stage on stderr (not a terminal here: no bar)
    stages = re.findall(r"^example: (\w+) \.\.\. done in \d+\.\d s \(verified\)$", res.err, re.M)
    assert stages == ["region", "conditions", "design", "codegen", "verify", "switch_on"], res.err
    # the rate table's row of the generated C is the manifest's rate (1 kHz), not only --dt auto's candidates
    assert f"| {1 / man['dt']:g} Hz | **the generated C** (manifest.json) | {man['sampled_floquet_max']:.6g} |" in report
    # reports name the spec by its file name, never by an absolute path
    assert "Spec: `physical_load.toml`" in report
    for path in [out / "report.md", out / "design" / "report.md", out / "conditions.txt", out / "conditions.tex"]:
        assert str(default_spec_path().parent) not in path.read_text(), path


def test_example_default_spec_is_the_physical_load():
    text = default_spec_path().read_text()
    assert 'name = "physical_load"' in text and "m = 1.18" in text and "d = 25.8" in text


def test_example_unverified_design_skips_codegen(run_cli, write_spec, tmp_path):
    text = default_spec_path().read_text().replace("beta = -1.0", "beta = 0.0").replace("delta = 25.0", "delta = 25.8")
    out = tmp_path / "ex"
    res = run_cli("example", write_spec(text), "--out", out)
    assert res.status == 3
    report = (out / "report.md").read_text()
    assert "NOT verified" in report and "Skipped: the design is not verified." in report
    assert not (out / "c").exists() and not (out / "verify").exists()

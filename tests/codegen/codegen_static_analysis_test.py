"""Static analysis of the generated C: MISRA C:2012 (cppcheck's addon), clang-tidy (bugprone, cert) and
gcc -fanalyzer, on every controller in generated/ (double and float).

Source of the expectations: the deviations file codegen ships beside the C
(``misra_deviations.md``, templates/misra_deviations.md.j2): every MISRA finding must be one of its
deviations, each with a reason; clang-tidy and the analyzer must report nothing beyond its exclusion.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GENDIRS = sorted(p.parent for p in (ROOT / "generated").glob("*/*/manifest.json"))
DEVIATIONS = "misra_deviations.md"


def _copy(gendir: Path, tmp_path: Path) -> Path:
    """cppcheck writes .dump files next to the source: analyse a copy of the controller's .c and .h (the
    CMake package's bare-metal example beside them is an example, not the shipped controller)."""
    out = tmp_path / gendir.parent.name / gendir.name
    out.mkdir(parents=True)
    name = json.loads((gendir / "manifest.json").read_text())["name"]
    for f in (f"{name}.c", f"{name}.h"):
        shutil.copy(gendir / f, out / f)
    return out


def _table(text: str, section: str) -> dict[str, str]:
    """``{first column: last column}`` of the Markdown table under ``## <section>``."""
    part = text.split(f"## {section}", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in part.splitlines() if ln.startswith("|") and not ln.startswith("|---")][1:]
    return {r.split("|")[1].strip(): r.split("|")[-2].strip() for r in rows}


@pytest.mark.parametrize("gendir", GENDIRS, ids=lambda p: f"{p.parent.name}-{p.name}")
def test_deviations_file_ships_beside_the_c(gendir):
    text = (gendir / DEVIATIONS).read_text()
    misra = _table(text, "MISRA C:2012 deviations")
    assert misra and all(len(reason) > 40 for reason in misra.values()), misra
    assert _table(text, "clang-tidy exclusion")


@pytest.mark.requires_tools("cppcheck")
@pytest.mark.parametrize("gendir", GENDIRS, ids=lambda p: f"{p.parent.name}-{p.name}")
def test_misra_findings_are_the_documented_deviations(gendir, tmp_path):
    work = _copy(gendir, tmp_path)
    name = next(work.glob("*.c")).name
    proc = subprocess.run(["cppcheck", "--addon=misra", "--std=c99", "--quiet", name], cwd=work,
                          capture_output=True, text=True, timeout=300)
    found = set(re.findall(r"\[misra-c2012-([0-9.]+)\]", proc.stderr + proc.stdout))
    allowed = set(_table((gendir / DEVIATIONS).read_text(), "MISRA C:2012 deviations"))
    assert found <= allowed, f"undocumented MISRA findings {sorted(found - allowed)}:\n{proc.stderr}"


@pytest.mark.requires_tools("clang-tidy")
@pytest.mark.parametrize("gendir", GENDIRS, ids=lambda p: f"{p.parent.name}-{p.name}")
def test_clang_tidy_bugprone_cert_clean(gendir, tmp_path):
    work = _copy(gendir, tmp_path)
    excluded = _table((gendir / DEVIATIONS).read_text(), "clang-tidy exclusion")
    checks = ",".join(["-*", "bugprone-*", "cert-*"] + [f"-{c}" for c in excluded])
    proc = subprocess.run(["clang-tidy", "--quiet", f"--checks={checks}", "--warnings-as-errors=*",
                           next(work.glob("*.c")).name, "--", "-std=c99"], cwd=work, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0 and "warning:" not in proc.stdout, proc.stdout + proc.stderr


@pytest.mark.parametrize("gendir", GENDIRS, ids=lambda p: f"{p.parent.name}-{p.name}")
def test_gcc_analyzer_clean(gendir, tmp_path):
    work = _copy(gendir, tmp_path)
    proc = subprocess.run(["gcc", "-std=c99", "-O2", "-fanalyzer", "-Wall", "-Wextra", "-Werror", "-c",
                           next(work.glob("*.c")).name, "-o", str(tmp_path / "x.o")], cwd=work,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr

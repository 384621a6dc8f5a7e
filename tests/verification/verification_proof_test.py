"""The Frama-C EVA proof of ``verification/proof.py``: it finds a real runtime error, proves a safe function, and
proves the bundled C (0 alarms, the output bound valid: issue 22) with an independent harness and command line
written here as well as with the project's own.

Needs ``frama-c`` (Debian ``frama-c-base``, installed by ``tools/setup.sh``): skipped without it, a failure under
``CPGDESIGN_REQUIRE_CROSS=1`` (``tests/conftest.py``).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification import proof
from cpgdesign.verification.build import read_manifest

pytestmark = pytest.mark.requires_tools("frama-c")

#: In the suite, a 1-DOF RIO and an AHO (each analysis takes 3-10 s, twice per case); the whole of generated/
#: with CPGDESIGN_PROOF_ALL=1.
_ALL = sorted(str(p.relative_to(GENERATED)) for p in GENERATED.glob("*/*") if (p / "manifest.json").is_file())
GENDIRS = _ALL if os.environ.get("CPGDESIGN_PROOF_ALL") else ["physical_load/float", "thesis_fig33/float"]
#: The independent harness's results by (GENDIR, nonfinite, tanh): one analysis per case in a run.
_INDEPENDENT: dict = {}

# a division by an input that may be 0, and a cast of any float to int: two sure kinds of runtime error
UNSAFE = """
#include "__fc_builtin.h"
int ratio(int a, int b) { return a / b; }
int to_int(float x) { return (int)x; }
int main(void)
{
    int r = ratio(Frama_C_interval(-10, 10), Frama_C_interval(-3, 3));
    int c = to_int(Frama_C_float_interval(-1e30f, 1e30f));
    return r + c;
}
"""

# the saturation of any float, NaN and both infinities included: no alarm and the bound proved
SAFE = """
#include <math.h>
#include "__fc_builtin.h"
static float saturate(float v, float lim)
{
    if (isfinite(v) == 0) { return 0.0f; }
    if (v > lim) { return lim; }
    if (v < -lim) { return -lim; }
    return v;
}
int main(void)
{
    int c = Frama_C_interval(0, 3);
    float v = Frama_C_float_interval(-1e30f, 1e30f);
    float u;
    if (c == 1) { v = NAN; } else if (c == 2) { v = INFINITY; } else if (c == 3) { v = -INFINITY; }
    u = saturate(v, 61.5f);
    /*@ assert output_bounded: -61.5f <= u <= 61.5f; */
    return 0;
}
"""


def test_an_input_that_may_be_zero_or_out_of_range_is_an_alarm_of_its_kind():
    r = proof.analyse({"unsafe.c": UNSAFE}, ["unsafe.c"])
    assert r.available and not r.reason, r.reason
    kinds = {(a.kind, a.function) for a in r.alarms}
    assert ("division_by_zero", "ratio") in kinds
    assert ("float_to_int", "to_int") in kinds
    assert r.alarm_count == r.summary_alarms >= 2
    assert r.assertion == "absent" and not r.proved


def test_a_saturation_of_any_float_has_no_alarm_and_proves_its_bound():
    r = proof.analyse({"safe.c": SAFE}, ["safe.c"], options=("-warn-special-float", "none"))
    assert r.available and not r.reason, r.reason
    assert r.alarms == () and r.summary_alarms == 0
    assert r.assertion == "valid"
    assert r.proved
    assert "__finitef" in r.libm and any(a.startswith("__finitef: Frama-C's libc") for a in r.assumptions)


def test_the_saturation_with_the_nan_check_removed_is_not_proved():
    r = proof.analyse({"safe.c": SAFE.replace("if (isfinite(v) == 0) { return 0.0f; }", "")}, ["safe.c"],
                      options=("-warn-special-float", "none"))
    assert r.assertion in ("unknown", "invalid") and not r.proved


def test_the_harness_gives_tanh_a_contract_only_when_asked():
    m = read_manifest(GENERATED / "physical_load" / "float")
    plain = proof.render_harness(m)
    assert "tanhf" not in plain and "output_bounded" in plain and "Frama_C_float_interval" in plain
    given = proof.render_harness(m, contracts=["tanhf"])
    assert "extern float tanhf(float x);" in given and "-1. <= \\result <= 1." in given
    assert "Frama_C_double_interval" in proof.render_harness(read_manifest(GENERATED / "physical_load" / "double"))


def test_without_frama_c_the_result_says_not_available(monkeypatch):
    monkeypatch.setattr(proof.shutil, "which", lambda name: None)
    r = proof.prove(GENERATED / "physical_load" / "float")
    assert not r.available and "frama-c" in r.reason and not r.proved


def _independent_alarms(gendir: Path, tmp_path: Path, nonfinite: bool, tanh: str = "") -> tuple[int, str]:
    """The issue's harness and command, written here: (the summary's alarm count, the assertion's status).

    ``tanh``: the name of a tanh function the harness gives the contract |result| <= 1 (but for NaN).
    """
    key = (str(gendir), nonfinite, tanh)
    if key not in _INDEPENDENT:
        _INDEPENDENT[key] = _independent_run(gendir, tmp_path, nonfinite, tanh)
    return _INDEPENDENT[key]


def _independent_run(gendir: Path, tmp_path: Path, nonfinite: bool, tanh: str) -> tuple[int, str]:
    """:func:`_independent_alarms` computed."""
    m = read_manifest(gendir)
    n, big = m.name, m.name.upper()
    contract = (f"/*@ assigns \\result \\from x;\n    behavior a: assumes !\\is_NaN(x); "
                f"ensures \\is_finite(\\result) && \\result <= 1. && \\result >= -1.;\n"
                f"    behavior b: assumes \\is_NaN(x); ensures \\is_NaN(\\result);\n"
                f"    complete behaviors; disjoint behaviors; */\nextern {m.real} {tanh}({m.real} x);\n") if tanh else ""
    choice = ("int c = Frama_C_interval(0, 3);\n    if (c == 1) return (R)NAN;\n"
              "    if (c == 2) return (R)INFINITY;\n    if (c == 3) return (R)-INFINITY;\n") if nonfinite else ""
    (tmp_path / "h.c").write_text(f"""#include <math.h>
#include "__fc_builtin.h"
#include "{n}.h"
{contract}typedef {n}_real R;
static R any(void)
{{
    {choice}    return Frama_C_{m.real}_interval(-1e30, 1e30);
}}
int main(void)
{{
    {n}_state s; R z[{big}_NZ]; R u[{big}_NZ]; int k, i; const R umax = {big}_U_MAX; /* ACSL: 61.6867 exact */
    {n}_init(&s);
    for (k = 0; k < 100; ++k) {{
        for (i = 0; i < {big}_NZ; ++i) z[i] = any();
        (void){n}_step(&s, z, u);
        for (i = 0; i < {big}_NZ; ++i) {{
            /*@ assert bound: -umax <= u[i] <= umax; */
        }}
    }}
    return 0;
}}
""")
    cmd = ["frama-c", "-eva", "-eva-precision", "2", *(["-warn-special-float", "none"] if nonfinite else []),
           f"-cpp-extra-args=-I{gendir}", str(m.source), str(tmp_path / "h.c")]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=900, check=True,
                         env={**os.environ, "PWD": str(tmp_path)}).stdout
    count = re.search(r"^\s*(\d+) alarms? generated by the analysis", out, re.M)
    status = re.search(r"Assertions\s+(\d+) valid\s+(\d+) unknown\s+(\d+) invalid", out)
    valid, unknown, invalid = (int(g) for g in status.groups())
    verdict = "invalid" if invalid else "unknown" if unknown else "valid" if valid else "absent"
    return (int(count.group(1)) if count else 0), verdict


@pytest.mark.slow
@pytest.mark.parametrize("nonfinite", [False, True], ids=["finite", "nonfinite"])
@pytest.mark.parametrize("gendir", GENDIRS)
def test_the_bundled_c_is_proved_by_an_independent_harness(gendir, nonfinite, tmp_path):
    # issue 22's "done when": 0 alarms and the output bound valid, any float (and NaN, +-inf) for 100 steps
    g = GENERATED / gendir
    count, verdict = _independent_alarms(g, tmp_path, nonfinite=nonfinite)
    assert (count, verdict) == (0, "valid")
    r = proof.prove(g, nonfinite=nonfinite)
    assert r.available and not r.reason, r.reason
    assert r.alarm_count == r.summary_alarms == 0 and r.assertion == "valid" and r.proved
    assert ("-warn-special-float" in r.command) == nonfinite
    if "tanh" in r.libm or "tanhf" in r.libm:  # the RIOs: tanh's bound is the C's own contract, an assumption
        assert any(a.startswith(f"tanh{'f' if read_manifest(g).real == 'float' else ''}: the generated C's "
                                "contract") for a in r.assumptions)


def test_without_its_tanhf_contract_the_c_is_not_proved_and_the_harness_contract_restores_it(tmp_path):
    # the contract of controller.c.j2 (#ifdef __FRAMAC__) removed: Frama-C 25's libc has none, tanhf's result is any
    # float; the harness's contract (proof.CONTRACTS) in its place proves it again
    src = GENERATED / "physical_load" / "float"
    g = tmp_path / "physical_load"
    shutil.copytree(src, g)
    c = g / "physical_load.c"
    text = c.read_text()
    stripped = re.sub(r"#ifdef __FRAMAC__\n(?:.*\n)*?#endif\n", "", text)
    assert stripped != text and "__FRAMAC__" not in stripped
    c.write_text(stripped)
    plain, _ = _independent_alarms(g, tmp_path, nonfinite=False)  # (the bound itself: valid under those alarms)
    assert plain > 0  # measured: 48, tanhf's result and what is computed from it possibly not finite
    r = proof.prove(g, nonfinite=False)
    assert r.alarm_count == plain and not r.proved
    assert any(a.startswith("tanhf: no specification") for a in r.assumptions)
    given, verdict = _independent_alarms(g, tmp_path, nonfinite=False, tanh="tanhf")
    assert (given, verdict) == (0, "valid")
    r = proof.prove(g, nonfinite=False, libm_contracts=True)
    assert r.alarm_count == 0 and r.proved
    assert any(a.startswith("tanhf: the harness's contract") for a in r.assumptions)


def test_the_c_s_own_contract_is_not_given_twice_by_the_harness():
    source = (GENERATED / "physical_load" / "float" / "physical_load.c").read_text()
    assert set(proof.source_contracts(source)) == {"tanhf"}
    assert proof.source_contracts((GENERATED / "thesis_fig33" / "float" / "thesis_fig33.c").read_text()) == {}
    r = proof.prove(GENERATED / "physical_load" / "float", nonfinite=False, libm_contracts=True)
    assert r.proved and not any("the harness's contract" in a for a in r.assumptions)

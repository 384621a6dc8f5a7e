"""Verification of generated C on the host and on QEMU: nominal scenarios, precision, order, faults.

The bundled examples ``generated/<example>/{double,float}`` are verified in their
``nominal`` scenario (design plant, human and target; perturbed start).  Where a number is
asserted, its source is named: the paper's eq. (3)-(4) and the design's own Theorem 1
check (``damping_compensation`` of design.json) for the effort, the order of a zero-order
hold for the discretization error, IEEE unit roundoff for the float build (one step of
``n`` rounded operations: at most ``n 2^-24``, the bound of ``tests/codegen/codegen_c_test.py``).
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from cpgdesign.cli.commands.verify import run_verify
from cpgdesign.cli.status import ExitCode
from cpgdesign.codegen import CodegenSettings, discrete_controller, generate
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.errors import SpecError
from cpgdesign.verification.run import verify

CONTRACT_KEYS = {"pass", "target", "scenario", "max_rel_error", "discretization_error", "tracking_error",
                 "effort_ratio"}


@pytest.fixture(scope="module")
def verified(tmp_path_factory):
    """``verify`` of a bundled example once per module."""
    cache = {}
    build = tmp_path_factory.mktemp("build")

    def _get(example, real, target="host", scenario=None):
        key = (example, real, target, scenario)
        if key not in cache:
            cache[key] = verify(GENERATED / example / real, target=target, scenario=scenario, build_dir=build,
                                with_without=False)
        return cache[key]

    return _get


def _rehash(gd: Path) -> None:
    """Record the edited files' sha256 in the manifest (else verify refuses them before building)."""
    import hashlib

    mp = gd / "manifest.json"
    man = json.loads(mp.read_text())
    man["files"] = {f: hashlib.sha256((gd / f).read_bytes()).hexdigest() for f in man["files"]}
    mp.write_text(json.dumps(man, indent=2) + "\n")


def _copy_example(tmp_path: Path, example: str, real: str) -> Path:
    """``tmp/<example>/{design.json, <real>/}``: the layout of generated/, for editing the C."""
    dst = tmp_path / example
    dst.mkdir()
    shutil.copy(GENERATED / example / "design.json", dst / "design.json")
    shutil.copytree(GENERATED / example / real, dst / real)
    return dst / real


# ----------------------------------------------------------------------------- nominal
@pytest.mark.parametrize("example", ["thesis_sec26", "physical_load"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_nominal_host_passes(verified, example, real):
    r = verified(example, real).report
    assert CONTRACT_KEYS <= set(r)
    assert r["pass"] is True, r["failed"]
    assert r["target"] == "host" and r["scenario"] == "nominal"
    assert r["status_counts"]["nonzero_steps"] == 0


@pytest.mark.parametrize("example", ["thesis_sec26", "physical_load"])
def test_max_rel_error_double_is_rounding_level(verified, example):
    # The C performs CasADi's SX operations in CasADi's order (codegen/emit.py): only libm may differ.
    assert verified(example, "double").report["max_rel_error"] <= 1e-12


def _step_instructions(example: str, real: str) -> int:
    doc = json.loads((GENERATED / example / "design.json").read_text())
    return discrete_controller(doc, CodegenSettings(real=real)).step_function.n_instructions()


@pytest.mark.parametrize("example", ["thesis_sec26", "physical_load", "two_dof_rayleigh"])
def test_max_rel_error_float_is_single_precision_and_bounded(verified, example):
    r = verified(example, "float").report
    err = r["max_rel_error"]
    # Above the float unit roundoff 2^-24 (the build really computes in float, not double) ...
    assert err > 2.0**-24
    # ... and within one step's rounding: each of the step's operations rounds by <= 2^-24
    assert err <= _step_instructions(example, "float") * 2.0**-24
    assert err == max(r["one_step"]["state"], r["one_step"]["output"])
    assert r["one_step"]["status_mismatch"] == 0


@pytest.mark.parametrize("example", ["thesis_sec26", "physical_load"])
def test_effort_ratio_matches_theorem1_prediction(verified, example):
    """Effort with the RIO vs eq. (3)-(4): v_d = v_o - u_d, u_d's first harmonic from design.json.

    ``damping_compensation`` of design.json is the design layer's first harmonic of ``u_d``
    against ``delta z_d'`` (amplitude ratio and phase, computed on the RIO orbit, not on
    the C loop).  With ``z = z_d``, ``v = v_d`` and, in phasors of ``e^{j omega t}``,
    ``V_o = a (k - m omega^2) - j a d omega``... written below with sin/cos components.
    """
    doc = json.loads((GENERATED / example / "design.json").read_text())
    m, d, k = (doc["plant"][s] for s in "mdk")
    a, w = doc["target"]["amplitude"], doc["target"]["omega"]
    delta = doc["params"]["delta"]
    dc = doc["damping_compensation"]
    # z_d = a sin wt: v_o = a (k - m w^2) sin + a d w cos  -> phasor (sin -> 1, cos -> j)
    V_o = a * (k - m * w**2) + 1j * a * d * w
    U_d = 1j * delta * a * w * dc["amplitude_ratio"] * np.exp(1j * dc["phase"])
    predicted = abs(V_o - U_d) ** 2 / abs(V_o) ** 2
    measured = verified(example, "double").report["effort_ratio"]
    assert measured < 1.0
    # higher harmonics of u_d and the residual tracking error are not in the prediction
    assert measured == pytest.approx(predicted, rel=0.25), (measured, predicted)


@pytest.mark.parametrize("example", ["thesis_sec26", "physical_load"])
def test_tracking_float_equals_double(verified, example):
    """The float build's closed loop tracks like the double one (to the float threshold)."""
    rd, rf = verified(example, "double").report, verified(example, "float").report
    assert rf["tracking_error"] == pytest.approx(rd["tracking_error"], rel=1e-2)
    assert rf["discretization_error"] == pytest.approx(rd["discretization_error"], rel=1e-2)


def test_discretization_error_is_first_order_in_dt(tmp_path):
    """Halving dt halves the distance to the continuous loop (zero-order hold + one-sample delay: O(dt))."""
    src = GENERATED / "thesis_sec26" / "design.json"
    errs = []
    for dt in (0.002, 0.001):
        gd = tmp_path / f"dt{dt}"
        shutil.copy(src, tmp_path / "design.json")
        generate(tmp_path / "design.json", gd, CodegenSettings(real="double", dt=dt))
        r = verify(gd, build_dir=tmp_path / "build", with_without=False).report
        assert r["pass"], r["failed"]
        errs.append(r["discretization_error"])
    ratio = errs[0] / errs[1]
    assert 1.8 <= ratio <= 2.2, errs


# ----------------------------------------------------------------------------- faults
def test_sign_flipped_gain_fails_verification(tmp_path, capsys):
    gd = _copy_example(tmp_path, "thesis_sec26", "double")
    c = gd / "thesis_sec26.c"
    g = json.loads((GENERATED / "thesis_sec26" / "design.json").read_text())["params"]["g"]
    text = c.read_text()
    lit = repr(g)
    assert text.count(lit) >= 1, "the RIO gain g should appear as a literal in the emitted step"
    c.write_text(text.replace(lit, "-" + lit))
    _rehash(gd)
    status = run_verify(gd, tmp_path / "out")
    assert status is ExitCode.NOT_VERIFIED
    r = json.loads((tmp_path / "out" / "verify.json").read_text())
    assert r["pass"] is False
    assert any(f.startswith("max_rel_error") for f in r["failed"])
    # one step from the C's own state: u_C = -u_py, |u_C - u_py| = 2 |u_py| (relative 2 at the peak)
    assert r["max_rel_error"] > 1.0 and r["one_step"]["output"] == pytest.approx(2.0, rel=1e-9)
    assert (tmp_path / "out" / "verify.png").is_file()
    assert "FAIL" in capsys.readouterr().err


def test_sanitizer_harness_runs_clean(verified):
    r = verified("thesis_sec26", "float").report
    s = r["sanitizer"]
    # same outputs, statuses and per-sample states as the ctypes run (same code, same inputs)
    assert s["clean"] and s["returncode"] == 0 and s["same_outputs"]
    assert s["one_step_rel_error"] == r["max_rel_error"]
    assert s["null_status"] == 16 and s["nan_status"] == 1  # BAD_ARGUMENT, INPUT_REJECTED (the NaN held)


def test_sanitizer_catches_an_out_of_bounds_write(tmp_path):
    """Control for the test above: a one-past-the-end write to u is reported by ASan."""
    gd = _copy_example(tmp_path, "thesis_sec26", "double")
    c = gd / "thesis_sec26.c"
    text = c.read_text()
    marker = "int thesis_sec26_step("
    head, body = text.split(marker)
    brace = body.index("{") + 1
    c.write_text(head + marker + body[:brace] + "\n    if (u != 0) { u[THESIS_SEC26_NZ] = 0.0; }\n" + body[brace:])
    _rehash(gd)
    r = verify(gd, build_dir=tmp_path / "build", with_without=False).report
    assert r["sanitizer"]["clean"] is False
    assert "AddressSanitizer" in r["sanitizer"]["report"]
    assert r["pass"] is False


@pytest.mark.requires_tools("arm-none-eabi-gcc", "qemu-system-arm")
def test_qemu_cortex_m4_float_matches_host(verified):
    r = verified("thesis_sec26", "float", target="qemu-cortex-m4").report
    assert r["pass"] is True, r["failed"]
    q = r["qemu"]
    # newlib's tanhf vs glibc's may differ by an ulp; everything else is the same IEEE float code
    assert q["bit_identical_to_host"] or q["host_vs_qemu_max_rel_error"] <= 1e-5
    # the target's own states, dumped per sample, give a one-step error of float rounding
    assert r["max_rel_error"] <= _step_instructions("thesis_sec26", "float") * 2.0**-24
    assert q["loop_consistency"] <= 1e-5
    host = verified("thesis_sec26", "float").report
    assert r["tracking_error"] == pytest.approx(host["tracking_error"], rel=1e-3)


# ----------------------------------------------------------------------------- bad input
def test_bad_inputs_are_one_line_spec_errors(tmp_path, monkeypatch):
    with pytest.raises(SpecError, match="manifest.json: missing"):
        verify(tmp_path)
    with pytest.raises(SpecError, match="unknown scenario 'fig33' for a rio controller"):
        verify(GENERATED / "thesis_sec26" / "double", scenario="fig33")
    with pytest.raises(SpecError, match="--target"):
        verify(GENERATED / "thesis_sec26" / "double", target="arduino")
    gd = tmp_path / "lonely"
    shutil.copytree(GENERATED / "thesis_sec26" / "double", gd)
    (gd / "design.json").unlink()  # the copy codegen writes: without it (and none beside) no design
    with pytest.raises(SpecError, match="design it was generated from was not found"):
        verify(gd)
    import cpgdesign.verification.build as build

    real_which = shutil.which
    monkeypatch.setattr(build.shutil, "which", lambda t: None if t == "qemu-system-arm" else real_which(t))
    with pytest.raises(SpecError, match="qemu-system-arm not found") as exc:
        verify(GENERATED / "thesis_sec26" / "float", target="qemu-cortex-m4")
    assert "\n" not in str(exc.value)


def test_verify_json_has_the_contract_keys_and_exit_zero(tmp_path):
    status = run_verify(GENERATED / "physical_load" / "float", tmp_path, scenario="physical_load")
    r = json.loads((tmp_path / "verify.json").read_text())
    assert status is ExitCode.OK and r["pass"] is True
    assert CONTRACT_KEYS <= set(r)
    assert r["scenario"] == "physical_load" and r["target"] == "host"
    assert r["design"] == "design.json"  # GENDIR's copy, relative: the record survives moving the directories
    assert all(isinstance(r[k], float) for k in ("max_rel_error", "discretization_error", "tracking_error",
                                                  "effort_ratio", "replay_rel_error", "power_ratio",
                                                  "switch_on_peak_force", "switch_on_peak_ratio"))
    assert (tmp_path / "verify.png").stat().st_size > 10_000
    assert not math.isnan(r["windows"]["last 10 periods"]["v_rms"])

"""verify checks and drives the envelope (issue 20, item 3).

Each case is one of issue 20's measured defects, each of which verified with exit 0 before the
check existed: an envelope define edited in the header with its sha256 updated, the manifest's
``envelope`` edited (alone, or with the header), a file dropped from ``files`` and replaced,
``design.file`` outside GENDIR, ``-ffast-math`` appended to ``build.host``, ``design.verified`` or
``sampled_certified`` false, and a ``.c`` whose fault ramp holds the last force.  The drive's
expectations are the envelope's documented rules (docs/c_api.md, the envelope): a glitch and a NaN
rejected, FAULT one sample past ``REJECT_LIMIT``, the ramp linear over ``FAULT_RAMP`` samples.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from trust_chain_test import _one_line, _rehash
from trust_chain_test import _copy as _copy_example


def _copy(tmp_path: Path, example: str = "physical_load", real: str = "double") -> Path:
    return _copy_example(tmp_path, example, real)


def _manifest(gd: Path, edit) -> None:
    mp = gd / "manifest.json"
    man = json.loads(mp.read_text())
    edit(man)
    mp.write_text(json.dumps(man, indent=2) + "\n")


def _edit_define(gd: Path, key: str, factor: float) -> None:
    h = gd / "physical_load.h"
    text = h.read_text()
    mm = re.search(rf"#define PHYSICAL_LOAD_{key} (\S+)", text)
    assert mm, key
    value = float(mm.group(1))
    new = repr(value * factor) if "." in mm.group(1) or "e" in mm.group(1) else str(int(value * factor))
    h.write_text(text.replace(mm.group(0), f"#define PHYSICAL_LOAD_{key} {new}", 1))


@pytest.mark.parametrize("key", ["Z_MAX_0", "DZ_MAX_0", "DZ_NOISE_0", "X_MAX_0", "DU_MAX", "REJECT_LIMIT",
                                 "FAULT_RAMP", "OFFSET_MAX_0", "OFFSET_RATE", "STUCK_LIMIT", "STUCK_FORCE",
                                 "SOFT_START", "SOFT_START_RATE"])
def test_an_envelope_define_edited_with_its_sha256_is_refused(run_cli, tmp_path, key):
    gd = _copy(tmp_path)
    _edit_define(gd, key, 3.0)
    _rehash(gd)
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 2, r.err
    line = _one_line(r.err)
    assert f"PHYSICAL_LOAD_{key} is" in line and "manifest.json envelope." in line
    assert not (tmp_path / "v").exists()


def test_an_edited_envelope_record_is_refused_against_the_design(run_cli, tmp_path):
    gd = _copy(tmp_path)
    _edit_define(gd, "Z_MAX_0", 3.0)  # header and manifest edited together: only the design can tell
    _manifest(gd, lambda m: m["envelope"].update(z_max=[m["envelope"]["z_max"][0] * 3.0]))
    _rehash(gd)
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 2, r.err
    line = _one_line(r.err)
    assert "envelope.z_max is" in line and "codegen derives" in line and "design.json" in line


def test_the_manifest_envelope_alone_edited_is_refused(run_cli, tmp_path):
    gd = _copy(tmp_path)
    _manifest(gd, lambda m: m["envelope"].update(z_max=[m["envelope"]["z_max"][0] * 2.0]))
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 2 and "envelope.z_max" in _one_line(r.err), r.err


def test_a_file_dropped_from_files_is_refused(run_cli, tmp_path):
    gd = _copy(tmp_path)
    (gd / "Makefile").write_text("all:\n\ttrue\n")
    _manifest(gd, lambda m: m["files"].pop("Makefile"))
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 2, r.err
    assert "files: Makefile not listed" in _one_line(r.err)


@pytest.mark.parametrize("where", ["../../x.json", "/etc/passwd", "sub/design.json", ".."])
def test_a_design_file_outside_gendir_is_refused(run_cli, tmp_path, where):
    gd = _copy(tmp_path)
    _manifest(gd, lambda m: m["design"].update(file=where))
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 2, r.err
    assert f"design.file {where!r} is not a file name" in _one_line(r.err)


def test_build_flags_that_are_not_the_toolkits_are_refused(run_cli, tmp_path):
    gd = _copy(tmp_path)
    _manifest(gd, lambda m: m["build"].update(host=m["build"]["host"] + " -ffast-math"))
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 2 and "build.host" in _one_line(r.err) and "-ffast-math" in r.err, r.err


@pytest.mark.parametrize("key,edit", [("design.verified", lambda m: m["design"].update(verified=False)),
                                      ("sampled_certified", lambda m: m.update(sampled_certified=False))])
def test_a_false_certificate_record_fails_the_run(run_cli, tmp_path, key, edit):
    gd = _copy(tmp_path)
    _manifest(gd, edit)
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 3, r.err
    doc = json.loads((tmp_path / "v" / "verify.json").read_text())
    assert doc["pass"] is False and any(f.startswith(f"manifest: {key}") for f in doc["failed"]), doc["failed"]


@pytest.mark.parametrize("real", ["double", "float"])
def test_every_run_drives_the_envelope_and_the_c_does_what_the_toolkit_does(run_cli, tmp_path, real):
    gd = _copy(tmp_path, real=real)
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 0, r.err
    drive = json.loads((tmp_path / "v" / "verify.json").read_text())["envelope_drive"]
    man = json.loads((gd / "manifest.json").read_text())["envelope"]
    assert drive["glitch"] == {"rejected": True, "next_accepted": True}
    assert drive["nan"] == {"rejected": True, "next_accepted": True}
    assert drive["burst"] == {"samples": man["reject_limit"] + 1, "fault_at": man["reject_limit"]}
    assert drive["stuck"] == {"limit": man["stuck_limit"], "fault_at": man["stuck_limit"] + 1, "sensor_stuck": True}
    # 3 OFFSET_MAX reached after the ramp: the two stages' step response 1 - (1 + s) e^-s crosses 1/3 at s = 1.189,
    # 1.19 tau after it at most (the mean has moved during the ramp)
    off = drive["offset"]
    tau = man["offset_time"] / json.loads((gd / "manifest.json").read_text())["dt"]
    assert off["sensor_offset"] and off["rejected"] == 0 and abs(off["offset"]) == pytest.approx(3 * man["offset_max"][0])
    assert off["ramp_samples"] < off["fault_at"] < off["ramp_samples"] + 1.5 * tau
    assert drive["ramp"]["samples"] == man["fault_ramp_samples"] and drive["ramp"]["zero_after"]
    assert drive["ramp"]["max_rel_error"] <= 1e-5 and drive["ramp"]["fault_held"]
    assert drive["init_clears"] and drive["toolkit_mismatches"] == 0
    assert abs(drive["ramp"]["u_last"][0]) > 0  # the ramp started from a force, so its shape was seen


def test_a_fault_ramp_that_holds_the_last_force_fails_the_run(run_cli, tmp_path):
    gd = _copy(tmp_path)
    c = gd / "physical_load.c"
    text = c.read_text()
    old = "u[i] = s->u_last[i] * ((physical_load_real)s->ramp / (physical_load_real)PHYSICAL_LOAD_FAULT_RAMP);"
    assert old in text
    c.write_text(text.replace(old, "u[i] = s->u_last[i];"))
    _rehash(gd)
    r = run_cli("verify", gd, "--out", tmp_path / "v")
    assert r.status == 3, r.err
    doc = json.loads((tmp_path / "v" / "verify.json").read_text())
    assert any("fault ramp is not linear" in f for f in doc["failed"]), doc["failed"]


def test_the_drive_of_a_run_that_latched_fault_is_skipped_not_misreported(tmp_path):
    """A run whose C latched FAULT fails on its status; the drive then has nothing to drive (a glitch on a latched
    C reads FAULT, not INPUT_REJECTED) and says so instead of reporting the glitch as not rejected."""
    import math

    import numpy as np

    from cpgdesign.codegen import CodegenSettings, discrete_controller
    from cpgdesign.design.documents import load_design
    from cpgdesign.verification.build import read_manifest
    from cpgdesign.verification.drivers import HostController
    from cpgdesign.verification.envelope_drive import drive_envelope

    gd = _copy(tmp_path)
    m = read_manifest(gd)
    dc = discrete_controller(load_design(gd / "design.json"), CodegenSettings.from_manifest(m.document))
    t = np.arange(20000) * m.dt
    z = (0.3 * np.sin(t))[:, None]
    z[500:500 + dc.envelope.reject_limit + 1] = math.nan  # a dropout past the limit: FAULT at sample ~560
    record, failed = drive_envelope(HostController(m, tmp_path / "b"), dc, z, 0.0)
    assert failed == [] and record["skipped"].startswith("the C has FAULT latched at sample")


def test_the_offset_drive_fits_the_run_or_says_why_it_cannot():
    """A run near the range limit (thesis_table_2_1 on a small design) or moving near the jump limit cannot carry a
    drift to 3 OFFSET_MAX without rejections: the drive is skipped with the reason, not failed (found on a random
    load); an ordinary run gets a drift slower than what the jump test leaves beside the run's own motion."""
    import math

    import numpy as np

    from cpgdesign.codegen import CodegenSettings, discrete_controller
    from cpgdesign.codegen.regenerate import GENERATED
    from cpgdesign.design.documents import load_design
    from cpgdesign.verification.build import read_manifest
    from cpgdesign.verification.envelope_drive import OFFSET_DRIVE, _offset_plan

    m = read_manifest(GENERATED / "physical_load" / "double")
    dc = discrete_controller(load_design(GENERATED / "physical_load" / "design.json"),
                             CodegenSettings.from_manifest(m.document))
    env = dc.envelope
    a, w, n = 0.5 * env.z_max[0] / 6, 1.5707963267948966, 200_000
    t = np.arange(n) * dc.dt
    plain = _offset_plan(dc, (a * np.sin(w * t))[:, None], np.ones(n, bool), 1000)
    room = env.dz_max[0] - np.max(np.abs(np.diff(a * np.sin(w * t))))
    assert plain["target"] == OFFSET_DRIVE * env.offset_max[0]
    assert plain["ramp"] == math.ceil(plain["target"] / (0.5 * room))
    wide = _offset_plan(dc, (0.9 * env.z_max[0] * np.sin(w * t))[:, None], np.ones(n, bool), 1000)
    assert "range leaves no room" in wide["skipped"]
    fast = _offset_plan(dc, (a * np.sin(0.6 * env.dz_max[0] / (a * dc.dt) * t))[:, None], np.ones(n, bool), 1000)
    assert "jump limit" in fast["skipped"]

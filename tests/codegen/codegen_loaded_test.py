"""``cpgdesign.codegen.load_generated(GENDIR)``: the generated controller back in Python, equal to its C.

Sources: the contract's Python API (``load_generated(GENDIR).nlsys()`` is a
``control.NonlinearIOSystem`` equal to the generated C step for step, soft start and envelope
included) and issue 21's done-when (equal to the generated C with its default soft start to
1e-12 over 10 design periods).  The reference is the C itself, built for the host and called
through ctypes (:class:`cpgdesign.verification.drivers.HostController`).
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil

import control
import numpy as np
import pytest

from cpgdesign.codegen import load_generated
from cpgdesign.codegen.discrete import STATE_FIELDS
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.errors import SpecError
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController


def _target(gendir, n: int) -> np.ndarray:
    """The design's target at the sample times (every DOF the same sine for an n-DOF design), with glitches."""
    design = json.loads((gendir / "design.json").read_text())
    target = design.get("target") or {"amplitude": design.get("amplitude", 1.0), "omega": 1.0}
    a = float(np.max(np.abs(np.atleast_1d(target.get("amplitude", 1.0)))))
    w = float(np.max(np.atleast_1d(target.get("omega", 1.0))))
    nz = read_manifest(gendir).nz
    t = np.arange(n) * read_manifest(gendir).dt
    z = np.repeat((a * np.sin(w * t))[:, None], nz, axis=1)
    z[n // 3, 0] += 0.5 * a  # an in-range jump: rejected
    z[n // 2, 0] = 1e6  # out of range: rejected
    return z


def test_nlsys_is_the_c_over_ten_design_periods_with_its_soft_start(tmp_path):
    gd = GENERATED / "physical_load" / "double"
    g = load_generated(gd)
    omega = g.design.target.omega
    n = int(round(10 * 2 * math.pi / omega / g.dt))
    assert g.discrete.envelope.soft_start > 0  # the default soft start is in the window
    z = _target(gd, n)
    sys = g.nlsys()
    assert isinstance(sys, control.NonlinearIOSystem) and sys.dt == g.dt
    assert sys.ninputs == sys.noutputs == 1 and sys.nstates == len(g.state_names)
    res = control.input_output_response(sys, np.arange(n) * g.dt, z.T, X0=sys.x0)
    host = HostController(read_manifest(gd), tmp_path / "b")
    u, st = host.run(z)
    assert np.any(st != 0)  # the envelope acted (the two glitches)
    assert np.max(np.abs(np.ravel(res.outputs) - u[:, 0])) <= 1e-12 * g.discrete.u_max
    np.testing.assert_allclose(res.states[:, -1], g.state_vector(host.full_states[-2]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("example", ["two_dof_rayleigh", "thesis_fig33", "thesis_fig34"])
def test_the_step_is_the_c_bit_for_bit_for_every_kind(tmp_path, example):
    """The double build of a modal RIO and of two AHOs, NaN included (through :meth:`run`, sample by sample)."""
    gd = GENERATED / example / "double"
    g = load_generated(gd)
    z = _target(gd, 3000)
    z[2000, -1] = math.nan
    host = HostController(read_manifest(gd), tmp_path / "b")
    u, st = host.run(z, engage=1500)
    u_py, st_py = g.run(z, engage=1500)
    assert np.array_equal(u_py, u) and np.array_equal(st_py, st)
    s = g.init_state()
    for k, zk in enumerate(z):
        s = g.step(g.engage(s) if k == 1500 else s, zk)[0]
    assert s.equals(host.full_states[-1])  # all of <name>_state, bit for bit


def test_the_float_build_is_matched_within_single_precision(tmp_path):
    gd = GENERATED / "physical_load" / "float"
    g = load_generated(gd)
    z = _target(gd, 4000)
    u, st = HostController(read_manifest(gd), tmp_path / "b").run(z)
    u_py, st_py = g.run(z)
    assert np.array_equal(st_py, st)
    assert np.max(np.abs(u_py - u)) <= 1e-4 * g.discrete.u_max


def test_the_state_vector_names_every_member():
    g = load_generated(GENERATED / "two_dof_rayleigh" / "double")
    names = g.state_names
    for key, _, length, _ in STATE_FIELDS:
        n = {"NX": g.nx, "NZ": g.nz, None: None}[length]
        assert ([key] if n is None else [f"{key}[{i}]" for i in range(n)]) == [m for m in names if m.split("[")[0] == key]
    s = g.init_state()
    assert g.state_of(g.state_vector(s)).equals(s)


def test_a_bad_gendir_is_one_line(tmp_path):
    with pytest.raises(SpecError, match="manifest.json: missing"):
        load_generated(tmp_path)
    gd = tmp_path / "g"
    shutil.copytree(GENERATED / "physical_load" / "double", gd)
    d = json.loads((gd / "design.json").read_text())
    d["params"]["g"] *= 1.01
    (gd / "design.json").write_text(json.dumps(d))
    with pytest.raises(SpecError, match="sha256") as err:
        load_generated(gd)
    assert "\n" not in str(err.value)
    m = json.loads((gd / "manifest.json").read_text())
    m["design"]["file"] = "../design.json"
    m["design"]["sha256"] = hashlib.sha256((gd / "design.json").read_bytes()).hexdigest()
    (gd / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(SpecError, match="design.file"):
        load_generated(gd)


def test_the_docs_block_runs_as_written(tmp_path, monkeypatch):
    """docs/python.md's load_generated block, run as it stands (from the source tree), gives the C's force."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "python.md").read_text()
    section = text[text.index("## The controller that ships"):]
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(GENERATED.parent)
    env: dict = {}
    exec(compile(block, "docs/python.md", "exec"), env)  # noqa: S102 (the documented example)
    host = HostController(read_manifest(GENERATED / "physical_load" / "double"), tmp_path / "b")
    u, _ = host.run(env["z"][:, None])
    assert np.array_equal(np.ravel(env["u"]), u[:, 0])
    assert env["status"] == 0 and env["u0"][0] == 0.0  # the first force after init is 0 (soft start)

"""``load_design(PATH).nlsys(dt)``: the designed controller as a python-control system (design/models/controller.py).

Sources of the asserted numbers: the generated C itself, built and driven through ctypes by the
verification layer (:class:`cpgdesign.verification.drivers.HostController`), generated with no
soft start and driven inside its envelope so its safety layer is idle; the toolkit's own closed
loop (13) (:func:`cpgdesign.design.models.rio.closed_loop_function` with the feedforward of
(2.4)) integrated by CasADi's CVODES, against the python-control interconnection of
docs/python.md run as the document shows it.
"""

from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import control
import numpy as np
import pytest

from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design import load_design
from cpgdesign.design.errors import SpecError
from cpgdesign.design.models.rio import closed_loop_function
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController

ROOT = Path(__file__).resolve().parents[2]


def _blocks() -> list:
    return re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "python.md").read_text(), flags=re.S)


@pytest.mark.parametrize("design", ["physical_load", "two_dof_rayleigh", "thesis_fig33"])
def test_the_discrete_system_is_the_generated_c_step_for_step(design, tmp_path, run_cli):
    gen = tmp_path / "gen"
    r = run_cli("codegen", GENERATED / design / "design.json", "--soft-start", "0", "--out", gen)
    assert r.status == 0, r.err
    m = read_manifest(gen)
    doc = load_design(gen / "design.json")
    sys_ = doc.nlsys(dt=m.document.dt, substeps=m.document.substeps)
    assert sys_.isdtime() and sys_.input_labels == [f"z[{i}]" for i in range(m.document.nz)]
    assert sys_.output_labels == [f"u[{i}]" for i in range(m.document.nz)]
    env = m.document.envelope
    dt = m.document.dt
    n = 600
    t = np.arange(n) * dt
    # inside the envelope: a sixth of z_max at the frequency its jump bound implies
    amp = np.array(env.z_max) / 12
    w = np.array(env.dz_max) / (np.array(env.z_max) * dt)
    z = amp[:, None] * np.sin(w[:, None] * t[None, :] + 0.3)
    u_c, status = HostController(m, tmp_path / "build").run(z.T)
    assert not np.any(np.asarray(status) & 1)  # no sample rejected: the envelope was idle
    resp = control.input_output_response(sys_, t, z, X0=np.asarray(m.document.x0))
    np.testing.assert_allclose(resp.outputs.reshape(m.document.nz, n).T, u_c, rtol=1e-12, atol=1e-12 * np.abs(u_c).max())
    assert np.abs(u_c).max() > 0


def test_the_documented_interconnection_reproduces_the_toolkits_closed_loop(monkeypatch):
    monkeypatch.chdir(ROOT)
    ns: dict = {}
    exec(compile(_blocks()[0], "docs/python.md", "exec"), ns)
    T, z = ns["T"], ns["z"]
    design, ff = ns["design"], ns["ff"]
    p = design.params
    x = ca.SX.sym("x", 6)
    t = ca.SX.sym("t")
    pars = (design.plant.m, design.plant.d, design.plant.k, design.human.alpha, design.human.beta,
            p.g, p.h, p.mu, p.varpi)
    rhs = closed_loop_function()(x, ff(t)[2], *pars)
    F = ca.integrator("cl", "cvodes", {"x": x, "t": t, "ode": rhs}, 0.0, T, {"abstol": 1e-12, "reltol": 1e-11})
    X0 = np.concatenate([[0.0, design.target.amplitude * design.target.omega], np.zeros(4)])
    ref = np.asarray(F(x0=X0)["xf"])
    np.testing.assert_allclose(z, ref[0], atol=1e-6)
    # the loop settles on z_d = a sin(w t), the human's intended orbit (the RIO started at rest)
    zd = design.target.amplitude * np.sin(design.target.omega * T)
    last = T >= T[-1] - 2 * np.pi / design.target.omega
    assert np.max(np.abs(z - zd)[last]) < 1e-3 * design.target.amplitude


def test_the_second_block_runs(monkeypatch):
    monkeypatch.chdir(ROOT)
    ns: dict = {}
    # the discrete block needs the first block's names: run both in one namespace
    exec(compile(_blocks()[0].split("plant = control.nlsys")[0], "docs/python.md", "exec"), ns)
    exec(compile(_blocks()[1], "docs/python.md", "exec"), ns)
    assert ns["u"].shape == (2000,) and np.all(np.isfinite(ns["u"]))


def test_bad_dt_is_refused():
    doc = load_design(GENERATED / "physical_load" / "design.json")
    for dt in (0.0, -1.0, float("nan")):
        with pytest.raises(SpecError, match="dt"):
            doc.nlsys(dt=dt)
    with pytest.raises(SpecError, match="substeps"):
        doc.nlsys(dt=0.001, substeps=0)

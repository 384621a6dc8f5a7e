"""Every CLI route of docs/commands.md end to end through `cpgdesign.cli.main.main`: exit codes and files.

The numbers behind each command are tested in the layer's own test files; here the routes, the
staging of --out and the one-line errors are.  Data for `identify` is simulated in the test (plant (1)
under the mixed human model (18) with Table I's m = 2, d = 10 values; paper eq. (22) target).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from conftest import EXAMPLES

GENERATED = Path(__file__).resolve().parents[2] / "generated"


def test_cli_codegen_routes(run_cli, tmp_path):
    design = GENERATED / "thesis_sec26" / "design.json"
    res = run_cli("codegen", design, "--real", "float", "--dt", "0.002", "--out", tmp_path / "c")
    assert res.status == 0, res.err
    man = json.loads((tmp_path / "c" / "manifest.json").read_text())
    assert man["real"] == "float" and man["dt"] == 0.002 and man["name"] == "thesis_sec26"
    for f in ("thesis_sec26.h", "thesis_sec26.c", "Makefile"):
        assert (tmp_path / "c" / f).stat().st_size > 0
    bad = run_cli("codegen", design, "--dt", "-1", "--out", tmp_path / "bad")
    assert bad.status == 2 and "--dt" in bad.err and len(bad.err.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()


def test_cli_codegen_refuses_unverified_unless_forced(run_cli, tmp_path):
    doc = json.loads((GENERATED / "thesis_sec26" / "design.json").read_text())
    doc["verified"] = False
    path = tmp_path / "design.json"
    path.write_text(json.dumps(doc))
    res = run_cli("codegen", path, "--out", tmp_path / "c")
    assert res.status == 2 and "verified is false" in res.err and not (tmp_path / "c").exists()
    forced = run_cli("codegen", path, "--force", "--out", tmp_path / "c")
    assert forced.status == 3 and (tmp_path / "c" / "thesis_sec26.c").exists()


def test_cli_verify_routes(run_cli, tmp_path):
    res = run_cli("verify", GENERATED / "thesis_sec26" / "double", "--out", tmp_path / "v")
    assert res.status == 0, res.err
    doc = json.loads((tmp_path / "v" / "verify.json").read_text())
    for key in ("pass", "target", "scenario", "max_rel_error", "discretization_error", "tracking_error",
                "effort_ratio"):
        assert key in doc
    assert doc["pass"] is True and doc["target"] == "host" and doc["scenario"] == "nominal"
    missing = run_cli("verify", tmp_path, "--out", tmp_path / "w")
    assert missing.status == 2 and "manifest.json" in missing.err and not (tmp_path / "w").exists()
    unknown = run_cli("verify", GENERATED / "thesis_sec26" / "double", "--scenario", "nope", "--out", tmp_path / "u")
    assert unknown.status == 2 and "nope" in unknown.err and len(unknown.err.strip().splitlines()) == 1


def _human_csv(path: Path) -> Path:
    m, d = 2.0, 10.0
    mh, dh, alpha, beta = 2.38, 10.10, 8.52, -1.02  # paper Table I, mixed model, m = 2, d = 10
    a, w = math.pi / 3, 2 * math.pi / 9  # eq. (22)

    def v(t, z, zdot):
        zd, zdd, zddd = a * np.sin(w * t), a * w * np.cos(w * t), -a * w**2 * np.sin(w * t)
        return mh * zddd + dh * zdd + alpha * (zdot - zdd) + beta * (z - zd)

    t = np.linspace(0.0, 30.0, 3001)
    sol = solve_ivp(lambda tt, x: [x[1], (v(tt, x[0], x[1]) - d * x[1]) / m], (0, 30), [math.pi / 4, 0.0],
                    t_eval=t, rtol=1e-10, atol=1e-12)
    z, zdot = sol.y
    np.savetxt(path, np.column_stack([t, z, a * np.sin(w * t), v(t, z, zdot)]), delimiter=",",
               header="t,z,z_d,v", comments="", fmt="%.17g")
    return path


def test_cli_identify_human_routes(run_cli, tmp_path):
    csv = _human_csv(tmp_path / "rec.csv")
    res = run_cli("identify", "human", csv, "--fix", "k_hat=0", "--plant", "m=2,d=10,k=0", "--out", tmp_path / "i")
    assert res.status == 0, res.out + res.err
    doc = json.loads((tmp_path / "i" / "identified.json").read_text())
    assert set(doc["mixed"]) >= {"m_hat", "d_hat", "k_hat", "alpha", "beta"}
    assert doc["mixed"]["k_hat"] == 0.0
    assert abs(doc["mixed"]["alpha"] - 8.52) < 0.05 and abs(doc["mixed"]["beta"] + 1.02) < 0.05  # noise-free data
    assert (tmp_path / "i" / "human.toml").exists()
    bad = run_cli("identify", "human", csv, "--fix", "gamma=1", "--out", tmp_path / "j")
    assert bad.status == 2 and "--fix" in bad.err and not (tmp_path / "j").exists()


def test_cli_identify_plant_routes(run_cli, tmp_path):
    m, d, k = 2.0, 5.0, 16.0
    t = np.arange(0.0, 40.0, 0.001)
    w0, w1, T = 2 * math.pi / 50, 50.0, 40.0  # paper Appendix C chirp band
    L = T / math.log(w1 / w0)
    u = 10 * np.sin(w0 * L * (np.exp(t / L) - 1))
    sol = solve_ivp(lambda tt, x: [x[1], (np.interp(tt, t, u) - d * x[1] - k * x[0]) / m], (0, t[-1]), [0, 0],
                    t_eval=t, rtol=1e-10, atol=1e-12, max_step=0.001)
    csv = tmp_path / "plant.csv"
    np.savetxt(csv, np.column_stack([t, u, sol.y[0]]), delimiter=",", header="t,u_total,z", comments="",
               fmt="%.17g")
    res = run_cli("identify", "plant", csv, "--order", "2", "--out", tmp_path / "p")
    assert res.status == 0, res.out + res.err
    doc = json.loads((tmp_path / "p" / "identified.json").read_text())
    assert abs(doc["m"] - m) < 0.05 * m and abs(doc["d"] - d) < 0.05 * d and abs(doc["k"] - k) < 0.05 * k
    bad = run_cli("identify", "plant", csv, "--order", "0")
    assert bad.status == 2 and "--order" in bad.err


def test_cli_rio_grid_routes(run_cli, tmp_path):
    res = run_cli("rio", "grid", EXAMPLES / "thesis_sec26.toml", "--h", "0.1", "--n", "6", "--out", tmp_path / "g")
    assert res.status == 0, res.err
    head = (tmp_path / "g" / "floquet_region.csv").read_text().splitlines()[0]
    assert head.startswith("varpi,r,h,zeta,floquet_max")
    assert (tmp_path / "g" / "floquet_region.png").exists()
    bad = run_cli("rio", "grid", EXAMPLES / "thesis_sec26.toml", "--h", "0,1")
    assert bad.status == 2 and "--h" in bad.err


def test_cli_aho_routes(run_cli, tmp_path):
    spec = EXAMPLES / "thesis_fig31.toml"
    res = run_cli("aho", "simulate", spec, "--out", tmp_path / "s")
    assert res.status == 0, res.err
    head = (tmp_path / "s" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert head == ["t", "x1", "x2", "y1", "y2"]  # oscillator mode: no z columns, no y3 (docs/commands.md)
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert abs(summary["final_estimates"]["y1"] - 30.0) < 1e-3  # thesis Fig 3.1: y1 -> 30
    res = run_cli("aho", "design", EXAMPLES / "thesis_fig33.toml", "--out", tmp_path / "d")
    assert res.status == 0, res.err
    doc = json.loads((tmp_path / "d" / "design.json").read_text())
    assert doc["controller"] == "aho" and doc["verified"] is True

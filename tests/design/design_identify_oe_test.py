"""Output-error identification of the human (18): bias, coverage of the standard errors, identifiability, the files.

Ground truth comes from independent simulations in this file (scipy ``solve_ivp``,
DOP853 at rtol 1e-11) of plant (1) driven by the mixed law (18) with parameters
drawn here (:func:`random_truth`: loads around the paper's Table I, k = 0 and
k_hat = 0, a stable loop with d - alpha > 0 and k - beta > 0) along
``z_d = (pi/3) sin(omega_d t)`` (the shape of (22), its period drawn in 4..9 s), for
20 s (30 s by default) at non-uniform steps of 5..15 ms, from z(0) = 0 or the paper's Table III
z(0) = pi/4 (z'(0) = 0), with white measurement noise of 0.5 % of each signal's
standard deviation on z and v.  z_d is the computed reference (noise-free, as in
the paper's experiments).
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cpgdesign.cli.commands.identify import run_identify_human
from cpgdesign.design.identify.human import identify_human, load_human_data

NOISE = 5e-3
FIX = {"k_hat": 0.0}


def random_truth(rng) -> tuple[dict, dict]:
    """A plant (1) (m, d, k = 0) and a mixed law (18) (k_hat = 0) around Table I's (m = 2, d = 10; 2.38, 10.10, 0, 8.52, -1.02)."""
    m, d = rng.uniform(1.5, 3.0), rng.uniform(6.0, 14.0)
    human = {"m_hat": m * rng.uniform(0.9, 1.3), "d_hat": d * rng.uniform(0.9, 1.1), "k_hat": 0.0,
             "alpha": d * rng.uniform(0.4, 0.9), "beta": -rng.uniform(0.8, 2.0)}
    return {"m": m, "d": d, "k": 0.0}, human


def human_record(path, plant, human, rng, T=30.0, z0=0.0, period=None, amplitude=math.pi / 3, noise=NOISE,
                 zdot=False):
    """Write the record (module notes) to ``path``: columns t, z, z_d, v (and a measured zdot, same noise)."""
    period = period or rng.uniform(4.0, 9.0)
    w = 2 * math.pi / period

    def zd(t, order=0):
        return [amplitude * np.sin(w * t), amplitude * w * np.cos(w * t), -amplitude * w * w * np.sin(w * t)][order]

    def v(t, z, zdot):
        p = human
        return (p["m_hat"] * zd(t, 2) + p["d_hat"] * zd(t, 1) + p["k_hat"] * zd(t)
                + p["alpha"] * (zdot - zd(t, 1)) + p["beta"] * (z - zd(t)))

    t = np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.015, int(T / 0.005) + 10)])
    t = t[t <= T]
    m, d, k = plant["m"], plant["d"], plant["k"]
    sol = solve_ivp(lambda tt, x: [x[1], (v(tt, x[0], x[1]) - d * x[1] - k * x[0]) / m], (0.0, t[-1]), [z0, 0.0],
                    t_eval=t, method="DOP853", rtol=1e-11, atol=1e-12)
    z, zdot_ = sol.y
    vv = v(t, z, zdot_)
    zn = z + noise * np.std(z) * rng.standard_normal(t.size)
    vn = vv + noise * np.std(vv) * rng.standard_normal(t.size)
    cols, header = [t, zn, zd(t), vn], "t,z,z_d,v"
    if zdot:
        cols.append(zdot_ + noise * np.std(zdot_) * rng.standard_normal(t.size))
        header += ",zdot"
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="", fmt="%.17g")
    return path


@pytest.fixture(scope="module")
def twenty(tmp_path_factory):
    """The 20 records of the issue's done-when: truth, path, and the identification with --fix k_hat=0 --plant."""
    rng = np.random.default_rng(11)
    base = tmp_path_factory.mktemp("oe20")
    out = []
    for i in range(20):
        plant, human = random_truth(rng)
        path = human_record(base / f"h{i}.csv", plant, human, rng, T=20.0, z0=math.pi / 4 if i % 2 else 0.0)
        out.append((plant, human, path, identify_human(load_human_data(path), fix=FIX, plant=plant)))
    return out


def test_twenty_records_unbiased_and_two_se_covers(twenty):
    """alpha and beta within 5 % of the truth on every record; 2-SE coverage 85..100 % over the 80 free estimates.

    Measured (seed 11, benchmarks/identify_human_oe.py): the largest errors 0.59 %
    (alpha) and 0.42 % (beta), 2-SE coverage 0.988 (RMS error / SE 0.76); the least
    squares (19) on the same records (the start) is off by up to 9.2 % (alpha) and
    40 % (beta), with a 2-SE coverage of 0.40.
    """
    zs, ls_worst = [], 0.0
    for plant, human, path, ident in twenty:
        assert ident.estimator["name"] == "output error", ident.estimator
        vals, se = ident.model("mixed"), ident.stderr()
        assert vals["k_hat"] == 0.0 and se["k_hat"] is None
        for k in ("alpha", "beta"):
            assert abs(vals[k] / human[k] - 1) < 0.05, (path.name, k, vals[k], human[k])
        ls = ident.fits["mixed"].values()
        ls_worst = max(ls_worst, max(abs(ls[k] / human[k] - 1) for k in ("alpha", "beta")))
        zs += [(vals[k] - human[k]) / se[k] for k in ("m_hat", "d_hat", "alpha", "beta")]
    zs = np.abs(np.array(zs))
    coverage = float(np.mean(zs <= 2))
    assert 0.85 <= coverage <= 1.0, (coverage, np.sort(zs)[-8:])
    # the standard errors are not inflated into meaninglessness either: the errors fill them
    assert np.sqrt(np.mean(zs**2)) > 0.5
    # the data this is tested on do bias the least squares (19): the test is not vacuous
    assert ls_worst > 0.05


def test_twenty_records_accepted_and_validated(twenty):
    """Every record is accepted (exit 0 of identify human): the held-out blocks predict z - z_d, residuals white."""
    for plant, human, path, ident in twenty:
        assert ident.accepted, (path.name, ident.failed)
        h = ident.oe.holdout
        assert h["r2_e"] >= 0.9 and 0.2 < h["fraction"] < 0.3
        # the reported intervals are the estimate +- 2 SE
        box, vals, se = ident.intervals(), ident.model("mixed"), ident.stderr()
        assert box["alpha"] == [vals["alpha"] - 2 * se["alpha"], vals["alpha"] + 2 * se["alpha"]]


def test_without_fix_is_exit_3_never_1(twenty, tmp_path, capsys):
    """Without --fix every record is exit 3 naming m_hat and k_hat (z_d'' = -omega^2 z_d) and the --fix to use."""
    for plant, human, path, _ in twenty:
        status = run_identify_human(path, tmp_path / path.stem, fix={})
        out = capsys.readouterr().out
        assert status == 3, out
        assert "m_hat and k_hat are collinear" in out and "--fix k_hat=0" in out
        doc = json.loads((tmp_path / path.stem / "identified.json").read_text())
        assert doc["estimator"]["name"] == "least squares (19)" and doc["uncertainty"] is None


def test_a_wrong_model_is_refused(tmp_path):
    """A record whose v lags the law (18) by 0.1 s (a delay the model has not) is not accepted."""
    rng = np.random.default_rng(5)
    plant, human = random_truth(rng)
    path = human_record(tmp_path / "h.csv", plant, human, rng, T=20.0, z0=math.pi / 4)
    a = np.loadtxt(path, delimiter=",", skiprows=1)
    a[:, 3] = np.interp(a[:, 0] - 0.1, a[:, 0], a[:, 3])
    np.savetxt(path, a, delimiter=",", header="t,z,z_d,v", comments="", fmt="%.17g")
    ident = identify_human(load_human_data(path), fix=FIX, plant=plant)
    assert not ident.accepted
    assert any("not white" in f or "held-out" in f for f in ident.failed), ident.failed


def test_identified_intervals_reach_rio_robust(tmp_path, capsys):
    """identify human -> human.toml pasted into physical_load.toml -> load_spec's box -> rio robust --box from it."""
    from pathlib import Path

    from cpgdesign.cli.main import main
    from cpgdesign.design.spec.parse import load_spec

    example = Path(__file__).resolve().parents[2] / "design" / "spec" / "examples" / "physical_load.toml"
    spec_text = example.read_text()
    plant = {"m": 1.18, "d": 25.8, "k": 0.0}
    human = {"m_hat": 1.3, "d_hat": 26.0, "k_hat": 0.0, "alpha": 0.8, "beta": -1.5}
    assert f"m = {plant['m']}" in spec_text and f"d = {plant['d']}" in spec_text
    rng = np.random.default_rng(23)
    csv = human_record(tmp_path / "person.csv", plant, human, rng, T=20.0, z0=math.pi / 8, period=4.0,
                       amplitude=math.pi / 8)
    assert main(["identify", "human", str(csv), "--fix", "k_hat=0", "--plant", "m=1.18,d=25.8,k=0",
                 "--out", str(tmp_path / "ident")]) == 0
    human_toml = (tmp_path / "ident" / "human.toml").read_text()
    box = tomllib.loads(human_toml)["uncertainty"]
    doc = json.loads((tmp_path / "ident" / "identified.json").read_text())
    assert box["alpha"] == doc["uncertainty"]["alpha"] and box["beta"] == doc["uncertainty"]["beta"]
    # the truth is inside the identified set
    assert box["alpha"][0] < human["alpha"] < box["alpha"][1] and box["beta"][0] < human["beta"] < box["beta"][1]
    start = spec_text.index("[human]")
    end = spec_text.index("[rio]")
    merged = spec_text[:start] + human_toml + "\n" + spec_text[end:]
    (tmp_path / "spec.toml").write_text(merged)
    spec = load_spec(tmp_path / "spec.toml")
    assert spec.human.alpha == doc["mixed"]["alpha"] and spec.human.beta == doc["mixed"]["beta"]
    assert spec.uncertainty.box == {"alpha": tuple(box["alpha"]), "beta": tuple(box["beta"])}
    # a design for the identified person (its point gains), then its certificate over the identified set
    point = merged[:merged.index("[uncertainty]")] + "\n" + spec_text[end:]
    (tmp_path / "point.toml").write_text(point)
    assert main(["rio", "design", str(tmp_path / "point.toml"), "--out", str(tmp_path / "design")]) == 0
    arg = ",".join(f"{k}={lo!r}:{hi!r}" for k, (lo, hi) in box.items())
    status = main(["rio", "robust", str(tmp_path / "design" / "design.json"), "--box", arg,
                   "--out", str(tmp_path / "robust")])
    assert status in (0, 3)
    robust = json.loads((tmp_path / "robust" / "robust.json").read_text())
    text = json.dumps(robust)
    for lo, hi in box.values():
        assert repr(lo) in text or str(lo) in text, "the identified interval is the box rio robust checked"
    capsys.readouterr()


def test_without_plant_the_plant_is_estimated_with_the_law(twenty):
    """No --plant: m, d, k are estimated with (18); alpha, beta within 5 %, errors (with the plant's) within 3 SE.

    Measured (the first 4 records): alpha, beta within 0.09 %, m and d within 0.35 %; errors up to 1.2 SE.
    (All 20: alpha, beta within 1 %, m, d within 0.4 %, 2-SE coverage 0.98 over the 7 free parameters;
    benchmarks/identify_human_oe.py --no-plant.)  Two of them here (one from z(0) = pi/4).
    """
    for plant, human, path, _ in twenty[:2]:
        ident = identify_human(load_human_data(path), fix=FIX)
        assert ident.estimator["name"] == "output error" and "no --plant" in ident.estimator["why"]
        assert ident.accepted, ident.failed
        vals, se = ident.model("mixed"), ident.stderr()
        for k in ("alpha", "beta"):
            assert abs(vals[k] / human[k] - 1) < 0.05 and abs(vals[k] - human[k]) <= 3 * se[k], (k, vals, human)
        est = ident.oe.plant
        for k in ("m", "d", "k"):
            assert abs(est[k] - plant[k]) <= 3 * est["stderr"][k], (k, est, plant)
        assert ident.eq16["plant_source"] == "plant (1) estimated with the law by output error"
        assert ident.eq16["d"] == est["d"]
        assert set(ident.intervals()) == {"alpha", "beta"}

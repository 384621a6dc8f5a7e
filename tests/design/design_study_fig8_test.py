"""``study paper_fig8``: the paper's Fig. 8 study in the fixed-human model (design/studies/fig8.py).

Sources of the asserted numbers:

* the paper's Table I (mixed model, alpha and beta per load), Sec. III-C2 (the loads, z_d (22),
  the RIO's delta = 10, varpi = 10, mu = 1.001, h = 0.1, the definitions of average effort and
  error: 60-s episodes at 0.1 s without the first and last second) and its Fig. 8 findings (the
  effort lower with the RIO, the reduction larger with larger d and about the same for m = 2 and
  5; the error larger with the heavier mass and lower with the RIO when d > delta);
* conditions (16) and (17) written out in this test;
* one independent :func:`~cpgdesign.design.analysis.floquet.closed_loop_floquet` call per row
  (one orbit, one monodromy per call; the study batches them through ``floquet_batch``);
* the loop without the RIO in closed form (the error ``e = z - z_d`` obeys
  ``m e'' + (d - alpha) e' - beta e = 0``, solved by the matrix exponential), and the loop with the
  RIO written out in this test from (1), (2.4) and (7) and integrated by CVODES (not the study's
  RK4), on every stable row.

The whole study (16 rows, 20 episodes) runs once per module, in about 5 s.
"""

from __future__ import annotations

import csv
import math

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from cpgdesign.cli.main import main
from cpgdesign.design.analysis.floquet import closed_loop_floquet
from cpgdesign.design.analysis.orbit import rio_orbit
from cpgdesign.design.models.feedforward import rio_feedforward
from cpgdesign.design.studies.fig8 import ALPHA_STAR_TOL, COLUMNS, paper_fig8

#: The columns of fig8.csv as the issue's contract gives them.
CONTRACT_COLUMNS = "m,d,human,alpha,beta,eq16,eq17,floquet_max,alpha_star,effort_on,effort_off,error_on,error_off"

#: Paper Table I, "Mixed Model" rows alpha and beta: {(m, d): (alpha, beta)}.
PAPER_TABLE_I = {(2, 5): (4.72, -4.02), (2, 10): (8.52, -1.02), (2, 15): (14.72, -4.84), (2, 18): (17.89, -3.87),
                 (5, 5): (3.95, -7.81), (5, 10): (7.20, -7.58), (5, 15): (14.19, -7.21), (5, 18): (16.69, -6.54)}

#: Paper Sec. III-C2: the RIO and z_d (22).
DELTA, VARPI, MU, H = 10.0, 10.0, 1.001, 0.1
A, OMEGA = math.pi / 3, 2 * math.pi / 9


@pytest.fixture(scope="module")
def study():
    return paper_fig8()


@pytest.fixture(scope="module")
def rows(study):
    return {(r.m, r.d, r.human): r for r in study.rows}


@pytest.fixture(scope="module")
def orbit():
    return rio_orbit(H, MU, VARPI, A, OMEGA)


def _eq16(m, d, k, alpha, beta):
    return (d - alpha) / m > 0 and (k - beta) / m > 0


def _ratio17(m, k, beta):
    wn2 = (k - beta) / m
    return (OMEGA**2 - VARPI**2) / (wn2 - VARPI**2)


def _eq17(m, d, k, alpha, beta):
    return 0 < _ratio17(m, k, beta) < (d - alpha) / DELTA


def _samples():
    """The paper's sample times: every 0.1 s of a 60-s episode without its first and last second."""
    return np.round(np.arange(10, 591) * 0.1, 12)


def test_sixteen_rows_with_the_contract_columns(study):
    assert ",".join(COLUMNS) == CONTRACT_COLUMNS
    keys = sorted((r.m, r.d, r.human) for r in study.rows)
    assert keys == sorted((float(m), float(d), h) for (m, d) in PAPER_TABLE_I for h in ("tableI", "alpha0"))
    for r in study.rows:
        alpha, beta = PAPER_TABLE_I[(int(r.m), int(r.d))]
        assert r.beta == beta
        assert r.alpha == (alpha if r.human == "tableI" else 0.0)
        assert r.k == 0.0
    assert study.samples == _samples().size == 581  # "slightly less than 600" (paper)


def test_g_is_11a_with_the_orbit_kappa(study, orbit):
    assert study.g == pytest.approx(DELTA * (VARPI**2 - OMEGA**2) / (4 * H * VARPI * orbit.kappa), rel=1e-12)


def test_verdicts_agree_with_16_17_and_independent_floquet(study, orbit):
    for r in study.rows:
        assert r.eq16 == _eq16(r.m, r.d, r.k, r.alpha, r.beta)
        assert r.eq17 == _eq17(r.m, r.d, r.k, r.alpha, r.beta)
        fl = closed_loop_floquet(orbit, r.m, r.d, r.k, r.alpha, r.beta, g=study.g)
        assert r.floquet_max == pytest.approx(fl.floquet_max, rel=1e-6)
        assert r.stable_on == (fl.floquet_max < 1) == (r.eq16 and r.eq17), (r.m, r.d, r.human)
        assert r.stable_off == r.eq16
        # where the loop with the RIO is unstable, there are no metrics with it
        assert (r.effort_on is None) == (r.error_on is None) == (not r.stable_on)
        assert (r.effort_off is None) == (r.error_off is None) == (not r.stable_off)


def test_only_alpha0_with_d_above_delta_is_stable(study):
    """The Table I humans (identified without the RIO, alpha close to d) fail (17) on every load; so
    does alpha = 0 unless d > delta (paper: "(17) would be met with alpha ~ 0" when d > delta)."""
    stable = sorted((r.m, r.d, r.human) for r in study.rows if r.stable_on)
    assert stable == [(m, d, "alpha0") for m in (2.0, 5.0) for d in (15.0, 18.0)]


def test_alpha_star_is_the_stability_boundary(study, orbit):
    for r in study.rows:
        if r.human != "tableI":
            continue
        a = r.alpha_star
        assert a is not None
        # (17) in alpha: d - alpha > delta ratio, so alpha < d - delta ratio (averaging, zeta = 0);
        # the orbit's zeta = 1 - mu kappa = -9e-4 moves the Floquet boundary by 2.4e-4 at most here
        assert a == pytest.approx(r.d - DELTA * _ratio17(r.m, r.k, r.beta), abs=1e-3)
        below = closed_loop_floquet(orbit, r.m, r.d, r.k, a - 1e-4, r.beta, g=study.g).floquet_max
        above = closed_loop_floquet(orbit, r.m, r.d, r.k, a + 1e-4, r.beta, g=study.g).floquet_max
        assert below < 1 < above, (r.m, r.d, below, above)
        # alpha_star depends on the load and beta only: both humans of a load share it
        assert {q.alpha_star for q in study.rows if (q.m, q.d) == (r.m, r.d)} == {a}
    assert ALPHA_STAR_TOL < 1e-4


def test_effort_off_is_the_paper_damping_force(study):
    t = _samples()
    for r in study.rows:
        assert r.effort_off == pytest.approx(np.mean((r.d * A * OMEGA * np.cos(OMEGA * t)) ** 2), rel=1e-12)


def test_error_off_matches_the_closed_form(study):
    """Without the RIO, e = z - z_d solves m e'' + (d - alpha) e' - beta e = 0 from e(0) = 0, e'(0) = -a omega."""
    t = _samples()
    for r in study.rows:
        F = np.array([[0.0, 1.0], [(r.beta - r.k) / r.m, -(r.d - r.alpha) / r.m]])
        e = np.array([(expm(F * tk) @ np.array([0.0, -A * OMEGA]))[0] for tk in t])
        zd = A * np.sin(OMEGA * t)
        assert r.error_off == pytest.approx(np.sum(e**2) / np.sum(zd**2), rel=1e-6), (r.m, r.d, r.human)


def _cvodes_episode(orbit, g, m, d, k, alpha, beta):
    """The loop with the RIO written out here: plant (1), human (2.4), RIO (7) (q = p'), from rest."""
    ff = rio_feedforward({"g": g, "h": H, "mu": MU, "varpi": VARPI}, m, d, k, alpha, beta, A, OMEGA,
                         steps=orbit.steps)  # the study's orbit resolution: the integrators alone differ
    x, t = ca.SX.sym("x", 6), ca.SX.sym("t")
    z, zdot, p, pdot = x[0], x[1], x[2:4], x[4:6]
    w = ca.tanh(pdot)
    v = ff(t)[2] + alpha * zdot + beta * z
    u = g * (w[0] - w[1])
    pddot = 2 * VARPI * (-MU * ca.vertcat(w[1], w[0]) + H * ca.vertcat(z, -z) - pdot) - VARPI**2 * p
    rhs = ca.vertcat(zdot, (v + u - d * zdot - k * z) / m, pdot, pddot)
    grid = np.round(np.arange(0, 601) * 0.1, 12)
    integ = ca.integrator("fig8_check", "cvodes", {"x": x, "t": t, "ode": rhs}, 0.0, grid[1:],
                          {"abstol": 1e-11, "reltol": 1e-11, "max_num_steps": 200000})
    X = np.hstack([np.zeros((6, 1)), integ(x0=np.zeros(6))["xf"].full()])
    vs = np.asarray(ca.Function("v", [x, t], [v]).map(grid.size)(X, grid[None, :])).ravel()
    sel = (grid >= 1 - 1e-9) & (grid <= 59 + 1e-9)
    zd = A * np.sin(OMEGA * grid[sel])
    return np.mean(vs[sel] ** 2), np.sum((X[0, sel] - zd) ** 2) / np.sum(zd**2)


def test_rio_episodes_match_cvodes(study, orbit):
    """Every stable row's episode with the RIO: the study's RK4 (0.01 s) against CVODES at 1e-11
    (measured: 1e-9 relative apart)."""
    stable = [r for r in study.rows if r.stable_on]
    assert stable
    for r in stable:
        effort, error = _cvodes_episode(orbit, study.g, r.m, r.d, r.k, r.alpha, r.beta)
        assert r.effort_on == pytest.approx(effort, rel=1e-7)
        assert r.error_on == pytest.approx(error, rel=1e-7)


def test_paper_effort_findings(rows):
    """Paper Fig. 8: "the average effort is clearly smaller with the RIO"; "the effort reduction is
    larger when the damping load is larger, but is roughly the same for m = 2 and 5"."""
    stable = [r for r in rows.values() if r.stable_on]
    assert stable
    for r in stable:
        assert r.effort_on < r.effort_off / 3
    red = {(m, d): rows[(m, d, "alpha0")].effort_off - rows[(m, d, "alpha0")].effort_on
           for m in (2.0, 5.0) for d in (15.0, 18.0)}
    for m in (2.0, 5.0):
        assert red[(m, 18.0)] > red[(m, 15.0)]
    for d in (15.0, 18.0):
        assert abs(red[(2.0, d)] - red[(5.0, d)]) < 0.1 * red[(2.0, d)]


def test_paper_error_findings(rows):
    """Paper Fig. 8: the error "is larger with heavier mass, but is consistently smaller with the RIO
    control than without it when d > delta".  The experiment compares the person without the RIO
    (whom Table I identifies) with the person using the RIO (who, by (17), must have alpha ~ 0): in
    the model that pairing gives the paper's finding.  The same fixed human with and without the RIO
    does not: the feedforward makes z_d exact in both loops, the error is the start-up transient
    alone, and the RIO takes delta of the damping that decays it (docs/commands.md#study)."""
    for d in (15.0, 18.0):
        assert rows[(5.0, d, "alpha0")].error_on > rows[(2.0, d, "alpha0")].error_on  # heavier mass
        for m in (2.0, 5.0):
            on, table = rows[(m, d, "alpha0")], rows[(m, d, "tableI")]
            assert on.error_on < table.error_off / 5  # the paper's pairing: lower with the RIO
            assert on.error_on > on.error_off  # the same fixed human: higher with the RIO


def test_cli_writes_the_csv_and_figure(tmp_path, study, capsys):
    out = tmp_path / "fig8"
    assert main(["study", "paper_fig8", "--out", str(out)]) == 0
    assert (out / "fig8.png").stat().st_size > 10000
    with open(out / "fig8.csv", newline="", encoding="utf-8") as f:
        lines = list(csv.reader(f))
    assert ",".join(lines[0]) == CONTRACT_COLUMNS
    assert len(lines) == 17
    by_key = {(float(x[0]), float(x[1]), x[2]): dict(zip(lines[0], x)) for x in lines[1:]}
    for r in study.rows:
        row = by_key[(r.m, r.d, r.human)]
        assert row["eq16"] == str(int(r.eq16)) and row["eq17"] == str(int(r.eq17))
        assert float(row["floquet_max"]) == r.floquet_max
        for c in ("effort_on", "error_on"):
            assert (row[c] == "") == (not r.stable_on)
            if r.stable_on:
                assert float(row[c]) == getattr(r, c)
    assert "wrote" in capsys.readouterr().err


def test_cli_unknown_study_is_bad_input(tmp_path, capsys):
    assert main(["study", "paper_fig9", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "paper_fig9" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_cli_default_out_is_out_paper_fig8(monkeypatch):
    """The contract's default: ``--out out/paper_fig8`` (the staging spied on, the study not run)."""
    import contextlib
    from pathlib import Path

    import cpgdesign.cli.staging

    seen = []

    class Stop(Exception):
        pass

    @contextlib.contextmanager
    def spy(out_dir):
        seen.append(Path(out_dir))
        raise Stop
        yield  # pragma: no cover

    monkeypatch.setattr(cpgdesign.cli.staging, "staged_output", spy)
    main(["study", "paper_fig8"])  # stopped by the spy before any work (main reports Stop as exit 1)
    assert seen == [Path("out") / "paper_fig8"]

"""``identify human`` at scale and on collinear data.

* The blocked routes equal the direct ones: the least squares from the chunked
  normal equations against numpy ``lstsq`` / SVD on the same n-row matrix, the
  O(n) local polynomial derivatives against the direct pseudo-inverses of
  :func:`~cpgdesign.design.identify.signals.local_poly_derivatives`.
* A 1e6-row recording of the synthetic human of tests/design/design_identify_test.py
  (Table I, 50 s at ~50 us steps: a 9001-sample derivative window) identifies the
  known parameters (time and memory are measured by benchmarks/identify_scale.py,
  not asserted).
* Collinear data without ``--fix`` is exit 3 with the dependent parameters named,
  never a numerical failure (exit 1).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cpgdesign.cli.main import main
from cpgdesign.design.identify import lsq
from cpgdesign.design.identify.human import (HUMAN_PARAMS, collinearity_text, identify_human, load_human_data,
                                             sliding_poly_derivatives)
from cpgdesign.design.identify.lsq import NormalEquations, constrained_lstsq, constrained_lstsq_normal
from cpgdesign.design.identify.signals import local_poly_derivatives
from cpgdesign.cli.commands.identify import run_identify_human
from design_identify_test import TRUE, _write_csv, _zd, write_human_csv


def _times(n, seed, T=50.0):
    """n non-uniform sampling times over T: steps uniform in 0.5..1.5 times T / n."""
    rng = np.random.default_rng(seed)
    h = T / n
    return np.cumsum(np.r_[0.0, rng.uniform(0.5 * h, 1.5 * h, n - 1)]), rng


@pytest.fixture(scope="module")
def regressors_1e4(tmp_path_factory):
    """A, b of (19) from the noisy Table I recording with 1e4 rows."""
    t, rng = _times(10_000, 7)
    data = load_human_data(write_human_csv(tmp_path_factory.mktemp("h1e4") / "h.csv", t, rng))
    return data.regressors(), data.v


# --------------------------------------------------------------------------- normal equations = dense route


def _dense_reference(A, b, free, x_fixed):
    """numpy lstsq of the free columns (fixed ones moved to the right-hand side), RSS and s^2 (A_f' A_f)^-1."""
    rhs = b - A[:, [j for j in range(A.shape[1]) if j not in free]] @ x_fixed
    xf, *_ = np.linalg.lstsq(A[:, free], rhs, rcond=None)
    r = rhs - A[:, free] @ xf
    rss = float(r @ r)
    Af = A[:, free] / np.linalg.norm(A[:, free], axis=0)
    cov = rss / (A.shape[0] - len(free)) * np.linalg.inv(A[:, free].T @ A[:, free])
    return xf, rss, np.sqrt(np.diag(cov)), np.linalg.cond(Af)


@pytest.mark.parametrize("fix", [{}, {"k_hat": 0.0}, {"k_hat": 0.3, "alpha": 8.0}])
def test_normal_equations_equal_dense_lstsq(regressors_1e4, fix):
    """Fits from the chunked factor (blocks of 997 rows) = numpy on the 1e4-row matrix, to 1e-10 relative.

    The regressors are those of (19) with k_hat's column replaced by an independent
    one when k_hat is free (the recorded z_d'' and z_d are collinear: the test
    above would compare minimum-norm noise).
    """
    A, b = regressors_1e4
    A = A.copy()
    if "k_hat" not in fix:
        A[:, 2] = np.random.default_rng(1).standard_normal(A.shape[0])
    eq = NormalEquations.from_arrays(A, b, chunk=997)
    assert_allclose(eq.gram, A.T @ A, rtol=1e-12)
    assert_allclose(eq.atb, A.T @ b, rtol=1e-12)
    assert eq.n == A.shape[0] and eq.tss == pytest.approx(float(np.sum((b - b.mean()) ** 2)), rel=1e-12)
    fit = constrained_lstsq_normal(eq, HUMAN_PARAMS, fix=fix)
    free = [j for j, k in enumerate(HUMAN_PARAMS) if k not in fix]
    xf, rss, se, cond = _dense_reference(A, b, free, np.array(list(fix.values())))
    assert fit.identifiable and fit.status == "PROXQP_SOLVED"
    assert_allclose(fit.x[free], xf, rtol=1e-10)
    assert [fit.x[HUMAN_PARAMS.index(k)] for k in fix] == list(fix.values())
    assert fit.rms**2 * A.shape[0] == pytest.approx(rss, rel=1e-10)
    assert fit.r2 == pytest.approx(1 - rss / float(np.sum((b - b.mean()) ** 2)), rel=1e-12)
    assert_allclose(fit.stderr[free], se, rtol=1e-10)
    assert fit.condition == pytest.approx(cond, rel=1e-10)
    assert fit.dof == A.shape[0] - len(free)
    # the array entry point (default blocks of 65536 rows) is the same computation
    assert_allclose(constrained_lstsq(A, b, HUMAN_PARAMS, fix=fix).x, fit.x, rtol=1e-10)


def test_rss_from_factor_has_no_cancellation():
    """Noise-free data: the residual from R [-x; 1] is the tiny true one, not the rounding of b'b - x'A'b."""
    rng = np.random.default_rng(2)
    A = rng.standard_normal((5000, 3))
    b = A @ [1.0, 2.0, 3.0] + 1e-9 * rng.standard_normal(5000)
    eq = NormalEquations.from_arrays(A, b, chunk=1024)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    r = b - A @ x
    assert eq.rss(x) == pytest.approx(float(r @ r), rel=1e-6)


def test_proxsuite_failure_falls_back_to_bvls(monkeypatch):
    """A QP proxsuite does not solve is solved by bounded-variable least squares on R, not raised."""
    rng = np.random.default_rng(5)
    A = rng.standard_normal((300, 3))
    b = A @ [-1.0, 2.0, 0.5] + 0.01 * rng.standard_normal(300)
    monkeypatch.setattr(lsq, "_solve_qp", lambda *a: (np.zeros(3), "PROXQP_MAX_ITER_REACHED", 1.0))
    fit = constrained_lstsq(A, b, ("a", "b", "c"), lower={"a": 0.0}, fix={"c": 0.5})
    assert fit.status == "bvls (scipy) on R: proxsuite PROXQP_MAX_ITER_REACHED"
    assert fit.x[0] == 0.0 and fit.x[2] == 0.5                 # a at its bound, c fixed
    ref, *_ = np.linalg.lstsq(A[:, 1:2], b - 0.5 * A[:, 2], rcond=None)
    assert fit.x[1] == pytest.approx(ref[0], rel=1e-10)


# --------------------------------------------------------------------------- derivatives


@pytest.mark.parametrize("n, half, degree", [(3000, 23, 3), (3000, 10, 2), (2000, 300, 3), (1500, 700, 4),
                                             (25, 3, 3)])
def test_sliding_poly_derivatives_equal_direct(n, half, degree):
    """Same estimator as the direct pseudo-inverses, on non-uniform samples with noise and an offset."""
    rng = np.random.default_rng(n + half)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.015, n - 1)])
    y = 3.0 + np.sin(t) + 1e-3 * rng.standard_normal(n)
    ref1, ref2 = local_poly_derivatives(t, y, half, degree)
    d1, d2 = sliding_poly_derivatives(t, y, half, degree, budget=4096)     # several groups of blocks
    assert_allclose(d1, ref1, rtol=0, atol=1e-9 * np.max(np.abs(ref1)))
    assert_allclose(d2, ref2, rtol=0, atol=1e-8 * np.max(np.abs(ref2)))


# --------------------------------------------------------------------------- 1e6 rows


@pytest.mark.slow
def test_identify_human_1e6_rows(tmp_path):
    """1e6 rows over 50 s (derivative window 9001 samples): Table I's parameters within 5 standard errors + 0.2 %.

    Measured (seed 2020): every parameter within 0.02 % of Table I (under one
    standard error), the residual RMS 0.0500.  Before the
    blocked routes this record asked for 67 GiB (the n x window index array of the
    derivatives).
    """
    t, rng = _times(1_000_000, 2020)
    csv = write_human_csv(tmp_path / "h1e6.csv", t, rng)
    status = run_identify_human(csv, tmp_path / "out", fix={"k_hat": 0.0})
    doc = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert status == 0, doc["failed"]
    assert doc["n_samples"] == 1_000_000
    mixed, se = doc["mixed"], doc["fit"]["mixed"]["stderr"]
    for name in ("m_hat", "d_hat", "alpha", "beta"):
        tol = 5 * se[name] + 0.002 * abs(TRUE[name])
        assert abs(mixed[name] - TRUE[name]) < tol, (name, mixed[name], TRUE[name], tol)
    assert doc["fit"]["mixed"]["rms"] == pytest.approx(0.05, rel=0.02)     # sigma_v: the derivative noise is tiny


# --------------------------------------------------------------------------- collinear data


def _z_equals_z_d_csv(path, n=5000):
    """Clean data with z == z_d (the human tracks exactly): v is the feedforward part of (18) alone."""
    t, _ = _times(n, 3)
    v = TRUE["m_hat"] * _zd(t, 2) + TRUE["d_hat"] * _zd(t, 1)
    return _write_csv(path, ["t", "z", "z_d", "v"], [t, _zd(t), _zd(t), v])


def test_collinear_z_equals_z_d_is_exit_3_through_the_cli(tmp_path, capsys):
    """z == z_d, no noise, no --fix: exit 3, one line naming the dependent parameters, and the same in identified.json."""
    csv = _z_equals_z_d_csv(tmp_path / "track.csv")
    status = main(["identify", "human", str(csv), "--out", str(tmp_path / "out")])
    out, err = capsys.readouterr()
    assert status == 3, err
    lines = [ln for ln in out.splitlines() if "NOT accepted: mixed model not identifiable" in ln]
    assert len(lines) == 1
    line = lines[0]
    assert "beta has a zero regressor: z = z_d" in line
    assert "m_hat and k_hat are collinear" in line and "--fix beta=0,k_hat=0" in line
    doc = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert doc["accepted"] is False and line.split("NOT accepted: ")[1] in doc["failed"]
    mixed = doc["fit"]["mixed"]
    assert not mixed["identifiable"] and mixed["condition"] is None        # infinite: a zero column
    assert {"beta": 1.0} in mixed["collinear"]
    assert all(s is None for s in mixed["stderr"].values())


def test_collinear_clean_table1_free_k_hat_is_exit_3(tmp_path, capsys):
    """The clean 1e5-row Table I record with k_hat free (proxsuite: PROXQP_DUAL_INFEASIBLE, exit 1, before)."""
    t, rng = _times(100_000, 11)
    csv = write_human_csv(tmp_path / "clean.csv", t, rng, sigma_z=0.0, sigma_v=0.0)
    assert main(["identify", "human", str(csv), "--out", str(tmp_path / "out")]) == 3
    out = capsys.readouterr().out
    assert "m_hat and k_hat are collinear: z_d'' + 0.4874 z_d ~ 0" in out
    # with the paper's fix the same data are identified exactly
    assert main(["identify", "human", str(csv), "--fix", "k_hat=0", "--out", str(tmp_path / "fixed")]) == 0
    mixed = json.loads((tmp_path / "fixed" / "identified.json").read_text())["mixed"]
    for name in ("m_hat", "d_hat", "alpha", "beta"):
        assert mixed[name] == pytest.approx(TRUE[name], rel=1e-4)


def test_collinear_z_proportional_to_z_d_names_k_hat_and_beta(tmp_path):
    """z = 0.9 z_d: z - z_d = -0.1 z_d, so k_hat and beta are collinear (and m_hat with beta, z_d being a sine)."""
    t, _ = _times(5000, 4)
    v = TRUE["m_hat"] * _zd(t, 2) + TRUE["d_hat"] * _zd(t, 1)
    csv = _write_csv(tmp_path / "prop.csv", ["t", "z", "z_d", "v"], [t, 0.9 * _zd(t), _zd(t), v])
    ident = identify_human(load_human_data(csv))
    fit = ident.fits["mixed"]
    assert not fit.identifiable and not ident.accepted
    text = collinearity_text(fit)
    assert "k_hat and beta are collinear: z_d + 10 (z - z_d) ~ 0 (z and z_d move together)" in text
    assert any(set(c) == {"m_hat", "beta"} for c in fit.collinear)

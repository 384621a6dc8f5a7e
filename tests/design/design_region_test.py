"""`cpgdesign region`: region.csv against condition (17) point by point, both cases of Fig. 3; the
drawn boundary against (17) with equality and against the region's own Routh verdict of (27)."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from cpgdesign.design import load_spec
from cpgdesign.design.analysis.region import boundary_17, ratio_17, stability_region
from cpgdesign.design.analysis.zeta import averaged_values, hurwitz_at
from conftest import EXAMPLES

# omega_d < omega_n: k_beta = 4 -> omega_n = 2 > omega_d = 1 (Fig. 3 right; the human sets omega_n a
# little above omega_d as in Sec. III-B2 of the paper).
SPEC_WD_LT_WN = """
name = "case_right"
[plant]
m = 2.0
d = 10.0
k = 0.0
[target]
amplitude = 1.0
omega = 1.0
[human]
alpha = 2.0
beta = -8.0
[rio]
delta = 4.0
varpi = 10.0
"""


def _read(path):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return rows


def _closed_form(spec, varpi, r):
    """(16) and (17) typed from the paper."""
    m, d, k = spec.plant.m, spec.plant.d, spec.plant.k
    alpha, beta = spec.human.alpha, spec.human.beta
    k_beta, d_alpha = (k - beta) / m, (d - alpha) / m
    if not (k_beta > 0 and d_alpha > 0):
        return False
    ratio = (spec.target.omega**2 - varpi**2) / (k_beta - varpi**2)
    return 0 < ratio < r


@pytest.mark.parametrize("case", ["wn_lt_wd", "wd_lt_wn"])
def test_region_csv_matches_17(case, run_cli, write_spec, tmp_path):
    path = EXAMPLES / "thesis_sec26.toml" if case == "wn_lt_wd" else write_spec(SPEC_WD_LT_WN)
    spec = load_spec(path)
    out = tmp_path / "out"
    res = run_cli("region", path, "--out", out)
    assert res.status == 0, res.err
    rows = _read(out / "region.csv")
    assert list(rows[0].keys()) == ["varpi", "r", "stable"]
    assert len(rows) >= 2500
    varpi = np.array([float(r["varpi"]) for r in rows])
    rr = np.array([float(r["r"]) for r in rows])
    stable = np.array([int(r["stable"]) for r in rows])
    assert set(stable) == {0, 1}
    expected = np.array([_closed_form(spec, w, r) for w, r in zip(varpi, rr)])
    assert np.array_equal(stable.astype(bool), expected)
    # log axes spanning both asymptotes: varpi = omega_n, omega_d and r = 1, (omega_d/omega_n)^2
    omega_n = math.sqrt((spec.plant.k - spec.human.beta) / spec.plant.m)
    wd = spec.target.omega
    assert (omega_n < wd) == (case == "wn_lt_wd")
    assert varpi.min() < min(omega_n, wd) / 5 and varpi.max() > max(omega_n, wd) * 5
    r2 = (wd / omega_n) ** 2
    assert rr.min() < min(1, r2) / 5 and rr.max() > max(1, r2) * 5
    u = np.unique(varpi)
    assert np.allclose(np.diff(np.log(u)), np.diff(np.log(u))[0])  # log-spaced
    for name in ("region.png", "region_zeta.png", "region_zeta.csv"):
        assert (out / name).stat().st_size > 1000
    assert "inside" in res.out


def test_region_zeta_slices_shrink_for_negative_zeta():
    """The zeta = 0 slice is the (17) region; with zeta < 0 (mu kappa > 1) the region shrinks."""
    spec = load_spec(EXAMPLES / "thesis_sec26.toml")
    region = stability_region(spec, n_varpi=60, n_r=60, zetas=(-0.1, -0.05, 0.0))
    counts = [int(region.stable_zeta[k].sum()) for k in range(region.zetas.size)]
    assert counts[0] < counts[1] < counts[2] == int(region.stable.sum())
    # shrinking means nested: every point stable at zeta = -0.1 is stable at -0.05 and at 0
    assert not np.any(region.stable_zeta[0] & ~region.stable_zeta[1])
    assert not np.any(region.stable_zeta[1] & ~region.stable_zeta[2])


def test_region_operating_point_outside_exit3(run_cli, write_spec, tmp_path):
    """delta = 25 in the thesis example: r = 0.4 < ratio 5/8, (17) fails -> exit 3, files still written."""
    text = (EXAMPLES / "thesis_sec26.toml").read_text().replace("delta = 10.0", "delta = 25.0")
    out = tmp_path / "o"
    res = run_cli("region", write_spec(text), "--out", out)
    assert res.status == 3 and "OUTSIDE" in res.out
    assert (out / "region.csv").exists()


def test_region_human_violating_16_is_empty(write_spec):
    text = (EXAMPLES / "thesis_sec26.toml").read_text().replace("beta = 0.0", "beta = 2.0")
    region = stability_region(load_spec(write_spec(text)), n_varpi=50, n_r=50)
    assert region.omega_n is None and not region.human_ok and not region.stable.any()


def test_region_replaces_existing_files(run_cli, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "region.csv").write_text("stale\n")
    (out / "keep.txt").write_text("mine\n")
    assert run_cli("region", EXAMPLES / "thesis_sec26.toml", "--out", out).status == 0
    assert (out / "region.csv").read_text().startswith("varpi,r,stable")
    assert (out / "keep.txt").read_text() == "mine\n"
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())  # no stage left behind


def _boundary_case(case, write_spec):
    return load_spec(EXAMPLES / f"{case}.toml" if case != "wd_lt_wn" else write_spec(SPEC_WD_LT_WN))


@pytest.mark.parametrize("case", ["thesis_sec26", "physical_load", "wd_lt_wn"])
def test_boundary_17_is_equality_of_17(case, write_spec):
    """Every point of the drawn curve has (17)'s ratio equal to r; just above it the region's Routh
    verdict of (27) at zeta = 0 is stable, just below unstable."""
    spec = _boundary_case(case, write_spec)
    region = stability_region(spec, n_varpi=50, n_r=50, zetas=(0.0,))
    branches = boundary_17(region)
    assert len(branches) == 2
    m, d, k = spec.plant.m, spec.plant.d, spec.plant.k
    alpha, beta, wd = spec.human.alpha, spec.human.beta, spec.target.omega
    wn2 = (k - beta) / m  # omega_n^2 of (16)
    vals = averaged_values(spec)
    base = {key: val for key, val in vals.items() if key not in ("delta", "varpi")}
    for w, r in branches:
        assert w.size > 500 and np.all(np.diff(w) > 0)
        # (17) with equality, typed from the paper: r = (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2)
        np.testing.assert_allclose(r, (wd**2 - w**2) / (wn2 - w**2), rtol=1e-9)
        np.testing.assert_allclose(ratio_17(w, region.omega_d, region.omega_n), r, rtol=1e-9)
        assert np.all(r > 0)
        for factor, inside in ((1 + 1e-6, True), (1 - 1e-6, False)):
            margin = r * factor - ratio_17(w, region.omega_d, region.omega_n)
            assert np.all((margin > 0) == inside)
            verdict = hurwitz_at(dict(base, delta=(d - alpha) / (r * factor), varpi=w), 0.0)
            assert np.all(verdict == inside), (factor, w[verdict != inside][:3])
    # the branches run from edge to edge of the plot (the steep part reaches the top or bottom)
    lo = np.array([region.varpi[0], region.r[0]])
    hi = np.array([region.varpi[-1], region.r[-1]])
    for w, r in branches:
        for end in (np.array([w[0], r[0]]), np.array([w[-1], r[-1]])):
            on_edge = np.isclose(end, lo, rtol=1e-9) | np.isclose(end, hi, rtol=1e-9)
            assert on_edge.any(), end


def test_boundary_17_empty_when_16_fails(write_spec):
    text = (EXAMPLES / "thesis_sec26.toml").read_text().replace("beta = 0.0", "beta = 2.0")
    region = stability_region(load_spec(write_spec(text)), n_varpi=50, n_r=50, zetas=(0.0,))
    assert boundary_17(region) == []


def test_plot_region_draws_boundary_17(monkeypatch, tmp_path):
    """region.png's boundary line is the closed-form curve, not a contour of the 0/1 grid."""
    import cpgdesign.design.figures.common as common

    figures = []
    monkeypatch.setattr(common, "save_figure", lambda fig, path, dpi=None: figures.append(fig) or path)
    region = stability_region(load_spec(EXAMPLES / "thesis_sec26.toml"), n_varpi=50, n_r=50, zetas=(0.0,))
    common.plot_region(region, tmp_path / "r.png")
    (ax,) = figures[0].axes
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]  # not the asymptotes, not the marker
    common.plt.close(figures[0])
    branches = boundary_17(region)
    assert len(lines) == len(branches) == 2
    for line, (w, r) in zip(lines, branches):
        np.testing.assert_allclose(line.get_xydata(), np.column_stack([w, r]))

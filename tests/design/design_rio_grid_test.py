"""Closed-loop Floquet stability on a (varpi, r, h) grid next to the region of (17).

Sources: (16) and (17) of Theorem 2, typed here as the closed form the region verdict must
match; one-point orbits and closed-loop multipliers (rio_orbit + closed_loop_floquet, the route
the SciPy tests of design_floquet_test.py check) for individual grid points; the thesis sec. 2.6
example.
"""

import numpy as np
import pytest

from conftest import EXAMPLES
from cpgdesign.design.analysis.floquet import closed_loop_floquet
from cpgdesign.design.analysis.orbit import rio_orbit
from cpgdesign.cli.commands.rio import run_grid
from cpgdesign.design.figures.rio import plot_floquet_region
from cpgdesign.design.rio.grid import floquet_region
from cpgdesign.design.spec.parse import load_spec

THESIS = load_spec(EXAMPLES / "thesis_sec26.toml")


@pytest.fixture(scope="module")
def grid():
    # 6 x 6 x 2 = 72 points: two batches, split over two processes
    return floquet_region(THESIS, h=(0.05, 0.2), n_varpi=6, n_r=6)


def test_grid_shape_and_region_is_eq16_eq17(grid):
    assert grid.floquet_max.shape == (2, 6, 6) and grid.failures == 0
    m, d, k, alpha, beta, wd = 1.0, 10.0, 1.0, 0.0, 0.0, 2.0
    wn2 = (k - beta) / m
    for j, r in enumerate(grid.r):
        for i, w in enumerate(grid.varpi):
            ratio = (wd**2 - w**2) / (wn2 - w**2)
            closed_form = (d - alpha) > 0 and wn2 > 0 and 0 < ratio < r
            if abs(ratio - r) > 1e-9:
                assert grid.region_stable[j, i] == closed_form, (w, r)


def test_grid_points_match_one_point_floquet(grid):
    for (ih, jr, iw) in [(0, 0, 0), (1, 3, 4), (0, 5, 2), (1, 2, 5)]:
        h, r, w = grid.h[ih], grid.r[jr], grid.varpi[iw]
        orbit = rio_orbit(h, 1.01, w, 1.0, 2.0)
        fl = closed_loop_floquet(orbit, 1.0, 10.0, 1.0, 0.0, 0.0, delta=10.0 / r)
        assert grid.floquet_max[ih, jr, iw] == pytest.approx(fl.floquet_max, rel=1e-9)
        assert grid.zeta[ih, jr, iw] == pytest.approx(orbit.zeta, abs=1e-12)
        assert grid.floquet_stable[ih, jr, iw] == (fl.floquet_max < 1 - grid.tol)


def test_agreement_codes_and_fractions(grid):
    code = grid.agreement
    reg = np.broadcast_to(grid.region_stable, code.shape)
    assert np.all((code == 1) == (reg & grid.floquet_stable))
    assert np.all((code == 2) == (reg & ~grid.floquet_stable))
    frac = grid.agreement_fraction()
    assert_frac = np.mean(reg == grid.floquet_stable, axis=(1, 2))
    np.testing.assert_allclose(frac, assert_frac)
    # both verdicts populated on this grid: the comparison is not vacuous
    assert grid.floquet_stable.any() and (~grid.floquet_stable).any()


def test_plot_and_run_grid_write_files(grid, tmp_path):
    assert plot_floquet_region(grid, tmp_path / "g.png", "t").stat().st_size > 0
    assert run_grid(THESIS, tmp_path / "out", h=[0.1], n=4) == 0
    lines = (tmp_path / "out" / "floquet_region.csv").read_text().splitlines()
    assert lines[0].startswith("varpi,r,h,") and len(lines) == 1 + 16


def test_grid_csv_cells_plain_numbers(run_cli, tmp_path):
    """`cpgdesign rio grid`: every cell of floquet_region.csv is a plain number (no ``np.float64(...)``)."""
    res = run_cli("rio", "grid", EXAMPLES / "thesis_sec26.toml", "--h", "0.1", "--n", "5", "--out", tmp_path / "g")
    assert res.status == 0, res.err
    lines = (tmp_path / "g" / "floquet_region.csv").read_text().splitlines()
    assert lines[0] == "varpi,r,h,zeta,floquet_max,floquet_stable,averaged_stable,region_stable"
    cells = [cell for line in lines[1:] for cell in line.split(",")]
    assert len(lines) == 1 + 25 and len(cells) == 25 * 8
    bad = [c for c in cells if not _parses_as_float(c)]
    assert not bad, bad[:3]


def _parses_as_float(cell):
    try:
        float(cell)
    except ValueError:
        return False
    return True

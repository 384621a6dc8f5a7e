"""Figures a newcomer reads without the source: verify.png, region_zeta.png, sampled.png, floquet_region.png.

The checks read the matplotlib figure objects (labels, legends, where a legend sits, what the
contours are), not pixels.  verify.png is drawn from a duck-typed run (the attributes
:func:`cpgdesign.verification.plots.verify_figure` reads) whose numbers are a textbook signal,
so the test needs no C build.
"""

from __future__ import annotations

import re
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from cpgdesign.design.figures.common import plt


def _fake_run(switch_on=20.0, windows=(("before switch-on", 0.0, 20.0), ("last 10 periods", 40.0, 60.0))):
    """A run of 60 s: z = 0.3 sin(2 t) and the forces of m z'' = v + u with m = 1."""
    from cpgdesign.verification.cosim import Window

    t = np.linspace(0.0, 60.0, 6001)
    z = 0.3 * np.sin(2 * t)[:, None]
    u = (0.6 * np.cos(2 * t))[:, None]
    tt = ca.SX.sym("t")
    loop = SimpleNamespace(t=t, z=z, u=u, v=-u, u_c=u * (1 + 1e-9))
    scenario = SimpleNamespace(
        name="switch_on", n=1, has_human=True, t_switch=switch_on,
        windows=tuple(Window(n, a, b) for n, a, b in windows),
        reference=lambda t: (0.3 * np.sin(2 * t)[:, None], None, None),
        v_without=ca.Function("v_o", [tt], [-1.2 * ca.sin(2 * tt)]))
    doc = SimpleNamespace(name="demo", target="host", passed=True, thresholds={"max_rel_error": 1e-5})
    return SimpleNamespace(loop=loop, scenario=scenario, document=doc, without=z * 1.1, u_python=u,
                           one_step=np.full(t.size, 1e-9), u_reference=u)


def _legend_outside(ax, fig) -> bool:
    """The axes' legend does not overlap the axes' data area."""
    leg = ax.get_legend()
    fig.canvas.draw()
    box, frame = leg.get_window_extent(), ax.get_window_extent()
    return box.x0 >= frame.x1 - 1 or box.y1 <= frame.y0 + 1 or box.y0 >= frame.y1 - 1


def test_verify_figure_has_units_windows_and_legends_off_the_data(tmp_path):
    from cpgdesign.design.figures.common import save_figure
    from cpgdesign.verification.plots import CAPTION, verify_figure

    fig = verify_figure(_fake_run())
    axes = fig.axes
    assert len(axes) == 4
    for ax in axes:
        assert re.search(r"\[[^\]]+\]", ax.get_ylabel()), f"no unit: {ax.get_ylabel()!r}"
        assert _legend_outside(ax, fig), ax.get_ylabel()
    assert axes[-1].get_xlabel() == "time t [s]"
    labels = [t.get_text() for t in axes[0].get_legend().get_texts()]
    assert "window: before switch-on" in labels and "window: last 10 periods" in labels
    assert any(lab.startswith("switch-on, t = 20") for lab in labels)
    # the caption explains the shading and the last panel
    texts = " ".join(t.get_text() for t in fig.texts).replace("\n", " ")
    assert "Shaded" in texts and "windows" in texts and texts == " ".join(CAPTION.split())
    path = save_figure(fig, tmp_path / "verify.png")
    assert path.stat().st_size > 0


def test_verify_figure_without_a_switch_on_draws_no_switch_on_line():
    from cpgdesign.verification.plots import verify_figure

    fig = verify_figure(_fake_run(switch_on=None, windows=(("last 10 periods", 40.0, 60.0),)))
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert not any("switch-on" in lab for lab in labels) and "window: last 10 periods" in labels
    plt.close(fig)


def test_sampled_figure_legend_names_every_marker():
    from cpgdesign.design.figures.sampled import sampled_figure

    world = SimpleNamespace(continuous_floquet_max=0.07)
    certs = [SimpleNamespace(dt=dt, floquet_max=f, tolerance=1e-9, certified=ok, world=world,
                             compensation={"error": e, "continuous_error": 3e-4, "tolerance": 0.05})
             for dt, f, ok, e in ((0.01, 0.12, False, 0.2), (0.005, 0.1, False, 0.1), (0.002, 0.08, True, 0.03))]
    fig = sampled_figure(certs, chosen_dt=0.002, generated=(0.001, 0.075, True))
    top = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "certificate fails at this dt" in top  # the red crosses
    assert any(t.startswith("generated C, dt = 0.001") for t in top)
    assert any(t.startswith("--dt auto's choice") for t in top) and any(t.startswith("generated C's dt") for t in top)
    for ax in fig.axes:
        assert _legend_outside(ax, fig)
    plt.close(fig)


@pytest.fixture(scope="module")
def region():
    from cpgdesign.design.analysis.region import stability_region
    from cpgdesign.design.spec.parse import load_spec
    from conftest import EXAMPLES

    return stability_region(load_spec(EXAMPLES / "physical_load.toml"), n_varpi=51, n_r=51)


def test_region_margin_is_negative_exactly_where_routh_says_hurwitz(region):
    # two independent computations of (27): the eigenvalues of its companion matrix and its Routh array
    assert region.max_re_zeta.shape == region.stable_zeta.shape
    np.testing.assert_array_equal(region.max_re_zeta < 0, region.stable_zeta)


def test_region_zeta_boundaries_are_smooth_and_mark_the_stable_side(region, tmp_path, monkeypatch):
    from matplotlib.contour import ContourSet

    from cpgdesign.design.figures import common

    figs = []
    save = common.save_figure
    monkeypatch.setattr(common, "save_figure", lambda fig, path, dpi=None: (figs.append(fig), save(fig, path, dpi))[1])
    common.plot_region_zeta(region, tmp_path / "region_zeta.png", "physical_load")
    (fig,) = figs
    ax = fig.axes[0]
    contours = [c for c in ax.collections if isinstance(c, ContourSet) and c.levels.size == 1]
    assert contours, "no boundary contours"
    lv, lr = np.log(region.varpi), np.log(region.r)
    for cs in contours:
        assert cs.get_path_effects(), "the boundary has no ticks marking its stable side"
        v = np.concatenate([p.vertices for p in cs.get_paths() if len(p.vertices)])
        # a contour of the 0/1 verdict runs through the middles of grid edges only (a staircase);
        # the margin's zero level falls anywhere between two grid points
        fx = np.interp(np.log(v[:, 0]), lv, np.arange(lv.size)) % 1
        fy = np.interp(np.log(v[:, 1]), lr, np.arange(lr.size)) % 1
        off_mid = (np.abs(fx - 0.5) > 0.05) & (np.abs(fy - 0.5) > 0.05) & (fx > 0.05) & (fx < 0.95)
        assert off_mid.mean() > 0.1
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("stable" in t and "shaded" in t for t in labels)
    assert any("ticks point into" in t and "stable side" in t for t in labels)
    assert _legend_outside(ax, fig)
    plt.close(fig)


@pytest.mark.parametrize("failures, too_fast, label", [
    (4, 4, "skipped: closed loop too fast for the RK4 steps (4)"),
    (3, 0, "no orbit found (3)"),
    (5, 2, "no orbit found (3) or skipped as too fast for the RK4 steps (2)"),
])
def test_floquet_region_names_points_skipped_as_too_fast(failures, too_fast, label):
    from cpgdesign.design.figures.rio import _grey_label

    assert _grey_label(SimpleNamespace(failures=failures, too_fast=too_fast)) == label


def test_rio_grid_names_points_skipped_as_too_fast(run_cli, write_spec, tmp_path):
    """A load 15 x the physical load's damping: every point's closed loop is faster than 256 RK4 steps resolve."""
    from conftest import EXAMPLES

    text = (EXAMPLES / "physical_load.toml").read_text().replace("d = 25.8", "d = 400.0").replace(
        "delta = 25.0", "delta = 399.0")
    res = run_cli("rio", "grid", write_spec(text), "--n", "5", "--h", "0.1", "--out", tmp_path / "g")
    assert res.status == 0, res.err
    assert "grey: 25 points skipped: closed loop too fast for the RK4 steps" in res.out
    assert "no orbit" not in res.out
    assert (tmp_path / "g" / "floquet_region.png").stat().st_size > 0

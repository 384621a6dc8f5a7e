"""``robust.png``: the closed loop's largest Floquet multiplier over a box of humans and loads.

One panel per pair of boxed parameters (the other boxed parameters at the grid value nearest
the design's): ``floquet_max`` on the regular grid, the stable set (``floquet_max < 1``)
outlined and shaded, the design's point, the worst evaluated point and any listed subjects
marked.  A box of one
parameter is drawn as ``floquet_max`` against it, with its stable interval shaded.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from cpgdesign.design.figures.common import plt

__all__ = ["robust_figure", "robust_design_figure"]


def _slice(res, i: int, j: int) -> np.ndarray:
    """The 2-D slice of the grid in parameters ``i, j``, the others nearest the design's values."""
    names = res.names
    index = []
    for k, name in enumerate(names):
        if k in (i, j):
            index.append(slice(None))
        else:
            ax = res.grid[name]
            index.append(int(np.argmin(np.abs(ax - res.design[name]))))
    sl = res.floquet_grid[tuple(index)]
    return sl if i < j else sl.T


def robust_figure(res, title: str | None = None):
    """Figure of a :class:`cpgdesign.design.rio.robust.RobustResult`.

    Parameters
    ----------
    res : RobustResult
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    names = res.names
    verdict = "certified" if res.certified else "NOT certified"
    head = title or f"robust check: {verdict}; worst floquet_max {res.worst['floquet_max']}"
    if len(names) == 1:
        name = names[0]
        fig, ax = plt.subplots(figsize=(6.5, 4.0))
        x = res.grid[name]
        ax.semilogy(x, np.clip(res.floquet_grid, 1e-6, 1e6), "o-", ms=3, color="#3182bd")
        lo, hi = res.intervals[name]
        ax.axvspan(max(lo, x[0]), min(hi, x[-1]), color="#a1d99b", alpha=0.4, label="stable interval")
        ax.axhline(1.0, color="#de2d26", lw=0.8)
        ax.axvline(res.design[name], color="k", ls="--", label="design")
        ax.set_xlabel(name)
        ax.set_ylabel("floquet_max")
        ax.legend(fontsize=8)
        ax.set_title(head, fontsize=10)
        fig.tight_layout()
        return fig
    pairs = list(combinations(range(len(names)), 2))
    cols = min(3, len(pairs))
    rows = int(np.ceil(len(pairs) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 4.0 * rows), squeeze=False)
    for ax, (i, j) in zip(axes.ravel(), pairs):
        xi, xj = res.grid[names[i]], res.grid[names[j]]
        F = _slice(res, i, j)  # (len(xi), len(xj))
        Z = np.log10(np.clip(np.where(np.isfinite(F), F, 1e6), 1e-6, 1e6))
        mesh = ax.pcolormesh(xi, xj, Z.T, shading="auto", cmap="viridis", vmin=min(Z.min(), -2), vmax=max(Z.max(), 0.5))
        ax.contourf(xi, xj, (F.T < 1).astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
        if np.any(F < 1) and np.any(F >= 1):
            ax.contour(xi, xj, F.T, levels=[1.0], colors="#de2d26", linewidths=1.5)
        ax.plot([res.design[names[i]]], [res.design[names[j]]], "w*", ms=14, mec="k", label="design")
        wp = res.worst["point"]
        ax.plot([wp[names[i]]], [wp[names[j]]], "rx", ms=10, mew=2, label="worst")
        for k, sub in enumerate(getattr(res, "subjects", []) or []):
            pt = sub["point"]
            ax.plot([pt[names[i]]], [pt[names[j]]], "o", ms=6, mfc="#fdae6b" if sub["stable"] else "#de2d26",
                    mec="k", label="subjects (orange: stable, red: not)" if k == 0 else None)
            ax.annotate(sub["name"], (pt[names[i]], pt[names[j]]), fontsize=6, xytext=(3, 3),
                        textcoords="offset points")
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
        ax.set_xlim(xi[0], xi[-1])
        ax.set_ylim(xj[0], xj[-1])
        fig.colorbar(mesh, ax=ax, label="log10 floquet_max (hatched: < 1)")
        ax.legend(fontsize=7, loc="best")
    for ax in axes.ravel()[len(pairs):]:
        ax.set_visible(False)
    fig.suptitle(head, fontsize=10)
    fig.tight_layout()
    return fig


def robust_design_figure(rd, title: str | None = None):
    """The robust design's trade-off: ``delta`` against the worst ``floquet_max`` over the set.

    One curve per ``varpi`` candidate (the scan and its bisections, sorted by ``delta``); filled
    markers passed the search, open ones did not; the chosen design starred; the stability limit
    (``max_floquet`` or 1) dashed.  Right: the smallest ratio of the human's mean power with the
    RIO to without it over the set (below 0: over-compensation), with the bound when one is set.

    Parameters
    ----------
    rd : cpgdesign.design.rio.robust_design.RobustDesign
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    unc = rd.uncertainty
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11.0, 4.2))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    varpis = list(dict.fromkeys(c.varpi for c in rd.candidates))
    limit = 1.0 if unc.max_floquet is None else unc.max_floquet
    top = 1.5  # larger (or not finite) values are drawn as open triangles at the top
    for k, w in enumerate(varpis):
        cs = sorted((c for c in rd.candidates if c.varpi == w), key=lambda c: c.delta)
        col = colors[k % len(colors)]
        d = np.array([c.delta for c in cs])
        f = np.array([np.nan if c.worst_floquet_max is None else c.worst_floquet_max for c in cs])
        p = np.array([np.nan if c.min_power_ratio is None else c.min_power_ratio for c in cs])
        ok = np.array([c.passed for c in cs])
        fc = np.minimum(f, top)
        ax.plot(d, fc, "-", color=col, lw=1, label=f"varpi = {w:g}")
        ax.plot(d[ok], fc[ok], "o", color=col, ms=5)
        ax.plot(d[~ok & (f <= top)], fc[~ok & (f <= top)], "o", mfc="none", color=col, ms=5)
        ax.plot(d[~(f <= top)], np.full(int(np.sum(~(f <= top))), top), "^", mfc="none", color=col, ms=6)
        bx.plot(d, p, "-o", color=col, ms=4, lw=1, label=f"varpi = {w:g}")
    ax.axhline(limit, color="#de2d26", ls="--", lw=0.9, label="limit" if unc.max_floquet is not None else "1")
    if rd.chosen is not None and rd.chosen.worst_floquet_max is not None:
        ax.plot([rd.chosen.delta], [rd.chosen.worst_floquet_max], "*", color="gold", mec="k", ms=16,
                    label=f"chosen: delta = {rd.chosen.delta:.4g}")
        bx.axvline(rd.chosen.delta, color="k", ls=":", lw=0.9)
    ax.set_xlabel("delta (damping the RIO takes over)")
    ax.set_ylabel("worst floquet_max over the set")
    ax.legend(fontsize=7, loc="best")
    ax.set_ylim(0, top * 1.04)
    ax.set_title("filled: passed over the search set; triangles: above 1.5 or not finite", fontsize=9)
    bx.axhline(0.0, color="#de2d26", lw=0.8)
    if unc.min_human_power is not None:
        bx.axhline(unc.min_human_power, color="#de2d26", ls="--", lw=0.9, label="min_human_power")
    bx.set_xlabel("delta")
    bx.set_ylabel("human power ratio, with / without RIO")
    bx.set_title("smallest over the set (below 0: over-compensation)", fontsize=9)
    bx.legend(fontsize=7, loc="best")
    verdict = "certified over the whole set" if rd.certified else "NOT certified over the set"
    fig.suptitle(title or f"robust design: {verdict}", fontsize=10)
    fig.tight_layout()
    return fig

"""Matplotlib figures of the RIO design layer (stability region, zeta scan).

All functions draw on the non-interactive Agg backend and write a PNG; they
return the path written.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cpgdesign.design.analysis.region import Region, boundary_17  # noqa: E402
from cpgdesign.design.analysis.zeta import ZetaScan  # noqa: E402

__all__ = ["plot_region", "plot_region_zeta", "plot_zeta_scan", "draw_asymptotes", "draw_boundary_17", "region_axes",
           "save_figure"]


def save_figure(fig, path, dpi: float | None = None) -> Path:
    """``tight_layout`` (unless the figure has a layout engine of its own), write the PNG (at ``dpi``,
    default the figure's own) and close the figure."""
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)


def region_axes(ax, region: Region) -> None:
    """Log axes over the region's grid with the asymptotes of Fig. 3 drawn."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(region.varpi[0], region.varpi[-1])
    ax.set_ylim(region.r[0], region.r[-1])
    draw_asymptotes(ax, region)


def draw_asymptotes(ax, region: Region) -> None:
    """Draw the asymptotes of Fig. 3 (varpi = omega_n, omega_d; r = 1, (omega_d/omega_n)^2) on log axes."""
    kw = dict(color="0.25", lw=0.9, ls="--")
    ax.axvline(region.omega_d, **kw)
    ax.text(region.omega_d, ax.get_ylim()[1], r" $\omega_d$", va="top", ha="left", fontsize=9)
    ax.axhline(1.0, **kw)
    ax.text(ax.get_xlim()[0], 1.0, " $r=1$", va="bottom", fontsize=9)
    if region.omega_n is not None:
        ax.axvline(region.omega_n, **dict(kw, ls=":"))
        ax.text(region.omega_n, ax.get_ylim()[1], r" $\omega_n$", va="top", ha="left", fontsize=9)
        rr = (region.omega_d / region.omega_n) ** 2
        ax.axhline(rr, **dict(kw, ls=":"))
        ax.text(ax.get_xlim()[0], rr, r" $(\omega_d/\omega_n)^2$", va="bottom", fontsize=9)


def draw_boundary_17(ax, region: Region, color="#3182bd", lw: float = 1.2, label: str | None = None) -> None:
    """Draw the closed-form curve on which (17) holds with equality (:func:`boundary_17`), each branch a line."""
    for i, (w, r) in enumerate(boundary_17(region)):
        ax.plot(w, r, color=color, lw=lw, label=label if i == 0 else None)


def _case(region: Region) -> str:
    if region.omega_n is None:
        return r"$k_\beta \leq 0$: (16) fails"
    if abs(region.omega_n - region.omega_d) < 1e-12:
        return r"$\omega_n = \omega_d$"
    return r"case $\omega_n < \omega_d$" if region.omega_n < region.omega_d else r"case $\omega_d < \omega_n$"


def _mark_point(ax, region: Region, stable: bool) -> None:
    w, r = region.point
    ax.plot([w], [r], marker="*", ms=14, mec="k", mfc="gold" if stable else "red", ls="none", zorder=5,
            label=f"spec: varpi={w:g}, r={r:.3g} ({'inside' if stable else 'outside'})")


def plot_region(region: Region, path: Path, title: str = "") -> Path:
    """Fig. 3 style: shaded (17) region, its closed-form boundary, asymptotes, and the spec's operating point.

    The shading is the grid's Routh verdict of (27) at zeta = 0; the line is the exact
    curve ``r = (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2)`` of (17).

    Parameters
    ----------
    region : Region
    path : Path
        PNG to write.
    title : str
        Prefix of the title (e.g. the spec name).
    """
    fig, ax = plt.subplots(figsize=(6.4, 5.0), dpi=120)
    W, R = np.meshgrid(region.varpi, region.r)
    ax.contourf(W, R, region.stable.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"])
    draw_boundary_17(ax, region, label="(17) with equality")
    region_axes(ax, region)
    _mark_point(ax, region, region.point_stable)
    ax.set_xlabel(r"RIO intrinsic frequency $\varpi$ [rad/s]")
    ax.set_ylabel(r"$r = (d - \alpha)/\delta$")
    ax.set_title(f"{title}: stability region (17), {_case(region)}".strip(": "), fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, frameon=False)
    ax.grid(True, which="major", alpha=0.3)
    return save_figure(fig, path)


def plot_region_zeta(region: Region, path: Path, title: str = "") -> Path:
    """Boundaries of the Hurwitz region of (27) for each zeta slice over the zeta = 0 region.

    The zeta = 0 region is shaded (its boundary is the closed-form curve of (17)); each
    other slice's boundary is the zero contour of the continuous margin ``-max Re`` of the
    roots of (27) (:attr:`Region.max_re_zeta`), so it is a smooth curve and not the
    staircase of the grid's 0/1 verdict.  Ticks on every boundary point into its stable
    side, and the legend says so.
    """
    from matplotlib import patheffects
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=(8.4, 5.0), dpi=120)
    W, R = np.meshgrid(region.varpi, region.r)
    ax.contourf(W, R, region.stable.astype(float), levels=[0.5, 1.5], colors=["#deebf7"])
    cmap = plt.get_cmap("coolwarm")
    zmax = max(float(np.max(np.abs(region.zetas))), 1e-12)
    ticks = [patheffects.withTickedStroke(angle=135, spacing=9, length=0.6)]
    drawn = []
    for k, z in enumerate(region.zetas):
        st = region.stable_zeta[k].astype(float)
        if st.min() == st.max():
            continue
        color = "k" if z == 0 else cmap(0.5 + 0.5 * z / zmax)
        if z == 0:  # (17): the closed-form curve, not the grid's staircase
            draw_boundary_17(ax, region, color=color, lw=1.6)
        elif region.max_re_zeta is not None:
            # -max Re: positive (stable) on the left of matplotlib's contour paths, where the ticks go
            cs = ax.contour(W, R, -region.max_re_zeta[k], levels=[0.0], colors=[color], linewidths=1.0)
            cs.set(path_effects=ticks)
        else:
            ax.contour(W, R, st, levels=[0.5], colors=[color], linewidths=1.0)
        drawn.append(z)
    region_axes(ax, region)
    _mark_point(ax, region, region.point_stable)
    proxies = [Line2D([], [], color="k" if z == 0 else cmap(0.5 + 0.5 * z / zmax)) for z in drawn]
    labels = [rf"$\zeta = {z:g}$" + (" ((17), closed form)" if z == 0 else "") for z in drawn]
    proxies += [Patch(color="#deebf7", label="stable at zeta = 0"),
                Line2D([], [], color="0.3", path_effects=ticks)]
    labels += [r"shaded: (27) Hurwitz (stable) at $\zeta = 0$", "ticks point into each slice's stable side"]
    handles, point = ax.get_legend_handles_labels()
    ax.legend(proxies + handles, labels + point, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7,
              frameon=False, borderaxespad=0.0)
    ax.set_xlabel(r"RIO intrinsic frequency $\varpi$ [rad/s]")
    ax.set_ylabel(r"$r = (d - \alpha)/\delta$ [-]")
    ax.set_title(f"{title}: Hurwitz boundary of (27) by $\\zeta = 1 - \\mu\\kappa$".strip(": "), fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    return save_figure(fig, path)


def plot_zeta_scan(scan: ZetaScan, path: Path, title: str = "", zeta_design: float | None = None) -> Path:
    """Thesis Fig. 2.4 (top): ``max Re`` of the roots of (27) against zeta, Hurwitz interval shaded."""
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    ax.plot(scan.zeta, scan.max_re, color="#08519c", lw=1.4)
    ax.axhline(0.0, color="0.3", lw=0.8)
    if scan.interval is not None:
        lo, hi = scan.interval
        ax.axvspan(lo, hi, color="#c7e9c0", alpha=0.6, label=f"Hurwitz: ({lo:.4g}, {hi:.4g})")
        ax.axvline(lo, color="#238b45", lw=0.8, ls="--")
    if zeta_design is not None:
        ax.axvline(zeta_design, color="#d94801", lw=1.2, label=f"design zeta = {zeta_design:.3g}")
    ax.set_xlabel(r"$\zeta = 1 - \mu\kappa(x_d)$")
    ax.set_ylabel(r"max Re $\lambda(\bar A)$")
    ax.set_title(f"{title}: averaged polynomial (27) against zeta".strip(": "), fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return save_figure(fig, path)

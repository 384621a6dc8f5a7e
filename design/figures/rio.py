"""Figures of the RIO design procedure: the h sweep (thesis Fig. 2.4 middle/bottom) and the orbit.

Agg backend; every function writes a PNG and returns its path (:func:`design_figures`: those of
``rio design``, into a directory).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cpgdesign.design.analysis.orbit import RIOOrbit  # noqa: E402
from cpgdesign.design.figures.common import save_figure  # noqa: E402
from cpgdesign.design.rio.grid import FloquetRegion  # noqa: E402
from cpgdesign.design.rio.sweep import RIOSweep  # noqa: E402

__all__ = ["plot_h_sweep", "plot_orbit", "plot_floquet_region", "design_figures"]


def _h_axis(ax, h: np.ndarray) -> None:
    h = h[np.isfinite(h)]
    if h.size and (np.all(h > 0) or np.all(h < 0)) and np.max(np.abs(h)) / np.min(np.abs(h)) > 20:
        ax.set_xscale("log" if np.all(h > 0) else "symlog")


def plot_h_sweep(sweep: RIOSweep, path: Path, title: str = "", *, interval=None, theorem1=None,
                 chosen: tuple | None = None) -> Path:
    """``tau(h)`` and the forced multiplier of ``x_d`` (top), ``zeta(h)`` (middle), Theorem 1 error (bottom).

    Parameters
    ----------
    sweep : RIOSweep
    path : Path
    title : str
    interval : tuple, optional
        Hurwitz interval of (27), shaded on the zeta panel.
    theorem1 : ndarray, optional
        Theorem 1 error at each point (adds the bottom panel).
    chosen : tuple, optional
        ``(h, tau, zeta, theorem1_error)`` of the design, marked on every panel.
    """
    n = 3 if theorem1 is not None else 2
    fig, axes = plt.subplots(n, 1, figsize=(6.4, 2.4 * n + 0.6), dpi=120, sharex=True)
    h = sweep.h
    ax = axes[0]
    ax.plot(h, sweep.floquet_max, "o-", ms=3, color="#08519c", label=r"closed loop (14): $\tau(h)$")
    ax.plot(h, sweep.forced_floquet_max, "s--", ms=2.5, color="#fd8d3c", lw=1,
            label=r"$x_d$ in (10) alone (not required)")
    ax.axhline(1.0, color="0.2", lw=0.9)
    ax.set_ylabel("max |multiplier|")
    ax.legend(fontsize=7, loc="best")
    ax = axes[1]
    ax.plot(h, sweep.zeta, "o-", ms=3, color="#238b45")
    ax.axhline(0.0, color="0.2", lw=0.9)
    if interval is not None:
        z = sweep.zeta[np.isfinite(sweep.zeta)]
        lo = max(interval[0], float(np.min(z, initial=0.0)) - 0.05)
        hi = min(interval[1], float(np.max(z, initial=0.0)) + 0.05)
        ax.axhspan(lo, hi, color="#c7e9c0", alpha=0.5, label=f"(27) Hurwitz: ({interval[0]:.3g}, {interval[1]:.3g})")
        ax.legend(fontsize=7, loc="best")
    ax.set_ylabel(r"$\zeta = 1 - \mu\kappa(x_d)$")
    if theorem1 is not None:
        ax = axes[2]
        ax.plot(h, theorem1, "o-", ms=3, color="#6a51a3")
        ax.set_yscale("log")
        ax.set_ylabel("Theorem 1 error\n" + r"$|U_1/(\delta a \omega) - 1|$", fontsize=8)
    if chosen is not None:
        hc, tau, zeta, err = chosen
        for ax, y in zip(axes, (tau, zeta, err)):
            ax.axvline(hc, color="#d94801", lw=1.0, ls=":")
            ax.plot([hc], [y], marker="*", ms=11, color="#d94801", mec="k", ls="none", zorder=5)
        axes[0].text(hc, axes[0].get_ylim()[1], f" design h = {hc:g}", va="top", fontsize=8, color="#d94801")
    for ax in axes:
        ax.grid(True, alpha=0.3, which="both")
    _h_axis(axes[-1], h)
    axes[-1].set_xlabel("$h$")
    axes[0].set_title(f"{title}: Floquet multipliers and zeta against h".strip(": "), fontsize=10)
    return save_figure(fig, path)


def plot_orbit(orbit: RIOOrbit, g: float, delta: float, path: Path, title: str = "", periods: int = 2) -> Path:
    """``z_d`` and ``x_d`` (top), ``u_d = 2 g psi(x_d)`` against ``delta z_d'`` (bottom), over ``periods`` periods."""
    t1 = orbit.t[:-1]
    reps = np.arange(periods)
    t = (t1[None, :] + orbit.period * reps[:, None]).ravel()
    tile = lambda v: np.tile(np.asarray(v)[:-1], periods)  # noqa: E731
    z_d, x_d = tile(orbit.z_d), tile(orbit.x_d)
    u_d = tile(orbit.u_d(g))
    dz = delta * orbit.a * orbit.omega * np.cos(orbit.omega * t)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 5.0), dpi=120, sharex=True)
    ax1.plot(t, z_d, color="0.2", lw=1.2, label="$z_d$")
    ax1.set_ylabel("$z_d$")
    axr = ax1.twinx()
    axr.plot(t, x_d, color="#08519c", lw=1.2, label="$x_d$ (RIO)")
    axr.set_ylabel("$x_d$", color="#08519c")
    lines = ax1.get_lines() + axr.get_lines()
    ax1.legend(lines, [ln.get_label() for ln in lines], fontsize=8, loc="upper right")
    ax2.plot(t, dz, color="0.2", lw=1.2, label=r"$\delta \dot z_d$")
    ax2.plot(t, u_d, color="#d94801", lw=1.2, ls="--", label=r"$u_d = 2 g \psi(x_d)$")
    ax2.set_ylabel("force")
    ax2.set_xlabel("t [s]")
    ax2.legend(fontsize=8, loc="upper right")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    ax1.set_title(f"{title}: periodic orbit, h = {orbit.h:g}, mu = {orbit.mu:g}, g = {g:.4g}".strip(": "),
                  fontsize=10)
    return save_figure(fig, path)


def plot_floquet_region(grid: FloquetRegion, path: Path, title: str = "") -> Path:
    """``floquet_region.png``: the (17) region, then one panel per ``h`` coloured by agreement.

    Each ``h`` panel colours a point by (17)-region verdict and Floquet verdict
    (:data:`AGREEMENT_CLASSES`) and overlays the closed-form (17) boundary; the spec's
    ``(varpi, r)`` is marked everywhere.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    from cpgdesign.design.figures.common import draw_boundary_17, region_axes
    from cpgdesign.design.rio.grid import AGREEMENT_CLASSES

    n = grid.h.size + 1
    ncol = min(n, 4)
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.4 * nrow + 0.6), dpi=110, squeeze=False)
    axes = axes.ravel()
    reg = grid.region
    Wf, Rf = np.meshgrid(reg.varpi, reg.r)
    codes = sorted(_COLORS)
    cmap = ListedColormap([_COLORS[c] for c in codes])
    norm = BoundaryNorm(np.arange(codes[0] - 0.5, codes[-1] + 1.0), cmap.N)
    agreement = grid.agreement

    def frame(ax):
        draw_boundary_17(ax, reg, color="#08519c", lw=1.3)
        region_axes(ax, reg)
        w, r = reg.point
        ax.plot([w], [r], marker="*", ms=11, mec="k", mfc="gold", ls="none", zorder=5)
        ax.set_xlabel(r"$\varpi$", fontsize=9)
        ax.set_ylabel(r"$r = (d-\alpha)/\delta$", fontsize=9)

    ax = axes[0]
    ax.contourf(Wf, Rf, reg.stable.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"])
    frame(ax)
    ax.set_title("Theorem 2: (16)-(17) region", fontsize=9)
    frac = grid.agreement_fraction()
    for i, hv in enumerate(grid.h):
        ax = axes[i + 1]
        ax.pcolormesh(grid.varpi, grid.r, agreement[i], cmap=cmap, norm=norm, shading="nearest")
        frame(ax)
        found = int(np.isfinite(grid.floquet_max[i]).sum())
        ax.set_title(f"Floquet, h = {hv:g}: " + (f"agree {100 * frac[i]:.0f}%" if found else "no point computed"),
                     fontsize=9)
    for ax in axes[n:]:
        ax.set_visible(False)
    handles = [Patch(color=_COLORS[c], label=AGREEMENT_CLASSES[c] if c != -1 else _grey_label(grid))
               for c in (1, 0, 2, 3, -1)]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.suptitle(f"{title}: closed-loop Floquet stability vs the averaged region (17), mu = {grid.mu:g}".strip(": "),
                 fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


_COLORS = {-1: "#bdbdbd", 0: "#f7f7f7", 1: "#9ecae1", 2: "#de2d26", 3: "#31a354"}


def _grey_label(grid: FloquetRegion) -> str:
    """The legend of the grey points: those skipped because their closed loop is faster than the RK4
    steps resolve (``grid.too_fast``) are named as such, not as points without an orbit."""
    fast, missing = grid.too_fast, grid.failures - grid.too_fast
    if fast and not missing:
        return f"skipped: closed loop too fast for the RK4 steps ({fast})"
    if fast:
        return f"no orbit found ({missing}) or skipped as too fast for the RK4 steps ({fast})"
    return "no orbit found" + (f" ({missing})" if missing else "")


def design_figures(procedure, spec, out: Path, robust=None) -> None:
    """The figures ``rio design`` writes into ``out`` for a 1-DOF RIO design.

    Parameters
    ----------
    procedure : RIODesign
        The design (its own ``spec``, with the values it chose, titles the figures).
    spec : Spec
        Unused: the design's spec is drawn.
    out : Path
        Directory: ``choice.png`` (when the design chose ``delta`` and ``varpi``), ``zeta_scan.png``,
        ``floquet.png``, ``orbit.png`` and, with ``robust``, ``robust_design.png``.
    robust : RobustDesign, optional
        The robust design with ``[uncertainty]``.
    """
    from cpgdesign.design.figures.common import plot_zeta_scan

    des, spec = procedure, procedure.spec
    if des.choice is not None:
        from cpgdesign.design.figures.choice import choice_figure

        choice_figure(des.choice, out / "choice.png", spec.name)
    plot_zeta_scan(des.scan, out / "zeta_scan.png", spec.name, zeta_design=des.orbit.zeta)
    hc = des.h_choice
    plot_h_sweep(hc.sweep, out / "floquet.png", spec.name, interval=des.scan.interval, theorem1=hc.theorem1,
                 chosen=(des.h, des.floquet.floquet_max, des.orbit.zeta, des.damping[2]))
    plot_orbit(des.orbit, des.g, spec.rio.delta, out / "orbit.png", spec.name)
    if robust is not None:
        from cpgdesign.design.figures.robust import robust_design_figure

        save_figure(robust_design_figure(robust, title=f"{spec.name}: robust design, "
                                         + ("certified over the whole set" if robust.certified
                                            else "NOT certified")), out / "robust_design.png")

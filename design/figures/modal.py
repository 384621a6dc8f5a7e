"""Figures of the multi-DOF RIO design (Theorem 3): per-mode Floquet, zeta scans, orbits, human power.

Agg backend; every ``plot_*`` function takes the design (a
:class:`~cpgdesign.design.rio.modal.procedure.RIOMultiDesign`) and the PNG's path, writes the PNG and
returns its path.  :func:`plot_design_multi` (and :func:`design_figures`, as ``rio design`` calls it)
writes all four for a :class:`~cpgdesign.design.rio.modal.procedure.RIOMultiDesign`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cpgdesign.design.figures.common import save_figure  # noqa: E402

if TYPE_CHECKING:
    from cpgdesign.design.rio.modal.procedure import RIOMultiDesign

__all__ = ["plot_mode_floquet", "plot_mode_zeta_scans", "plot_mode_orbits", "plot_power", "plot_design_multi",
           "design_figures"]


def _finish(fig, ax, path: Path, xlabel: str, ylabel: str, title: str, zero: float | None = None) -> Path:
    """Reference line at ``zero``, labels, title, legend; save at 110 dpi."""
    if zero is not None:
        ax.axhline(zero, color="0.3", ls="--", lw=0.9)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7)
    return save_figure(fig, path, dpi=110)


def plot_mode_floquet(des: "RIOMultiDesign", path: Path) -> Path:
    """``tau(h)`` of each mode's h sweep, with each mode's chosen ``h`` and the full loop's multiplier.
    """
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for m in des.modes:
        col = "k"
        if m.rio_design is not None:
            sw = m.rio_design.h_choice.sweep
            (line,) = ax.semilogx(sw.h, sw.floquet_max, label=f"mode {m.index} ($\\omega_n$={m.omega_n:.3g})")
            col = line.get_color()
        ax.plot([m.h], [m.floquet.floquet_max], marker="o", color=col, ls="none",
                label=f"mode {m.index}: h={m.h:.3g}, $\\tau$={m.floquet.floquet_max:.3f}"
                + ("" if m.excited else " (not excited)"))
    full = "" if des.full is None else f"; full {des.n}-DOF loop: {des.full.floquet_max:.3f}"
    return _finish(fig, ax, path, "h", r"$\tau(h)$ = max |closed-loop multiplier|",
                   f"{des.name}: per-mode Floquet{full}", zero=1.0)


def plot_mode_zeta_scans(des: "RIOMultiDesign", path: Path) -> Path:
    """Max real part of the roots of (27) against ``zeta`` near 0, one curve per mode, its design ``zeta`` dotted.
    """
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for m in des.modes:
        near = np.abs(m.scan.zeta) <= 0.25  # the design's neighbourhood of zeta = 0
        (line,) = ax.plot(m.scan.zeta[near], m.scan.max_re[near], label=f"mode {m.index}")
        ax.axvline(m.zeta, color=line.get_color(), ls=":", lw=0.9)
    return _finish(fig, ax, path, r"$\zeta$ (dotted: each mode's design $\zeta = 1 - \mu\kappa$)",
                   "max Re of the roots of (27)", f"{des.name}: averaged polynomial per mode", zero=0.0)


def plot_mode_orbits(des: "RIOMultiDesign", path: Path) -> Path:
    """Each mode's RIO output on ``x_d`` against the damping compensation ``delta z_d'``.
    """
    fig, axes = plt.subplots(des.n, 1, figsize=(6.5, 2.2 * des.n), sharex=True, squeeze=False)
    for ax, m in zip(axes[:, 0], des.modes):
        o = m.orbit
        ax.plot(o.t, o.u_d(m.g), label=r"$u_d = 2 g \psi(x_d)$")
        ax.plot(o.t, m.delta * o.a * o.omega * np.cos(o.omega * o.t), "--", label=r"$\delta \dot z_d$")
        ax.set_ylabel(f"mode {m.index}")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("t (phase 0 of each modal target)")
    axes[0, 0].set_title(f"{des.name}: modal RIO output on x_d against damping compensation", fontsize=10)
    return save_figure(fig, path, dpi=110)


def plot_power(des: "RIOMultiDesign", path: Path) -> Path:
    """Human power over one period: no assistance, the linear limit, the RIO, and ``z_d'^T Delta z_d'``.

    Parameters
    ----------
    des : RIOMultiDesign
        With its :class:`~cpgdesign.design.rio.modal.power.PowerCheck` (``des.power``).
    path : Path

    Returns
    -------
    Path
    """
    pw = des.power
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(pw.t, pw.p_open, label=r"$\dot z_d^T v_o$ (no assistance)")
    ax.plot(pw.t, pw.p_linear, label=r"$\dot z_d^T v_\Delta$ (linear limit)")
    ax.plot(pw.t, pw.p_open - pw.p_rio, label=r"$\dot z_d^T (v_o - u_d)$ (RIO)")
    ax.plot(pw.t, pw.identity, ":", label=r"$\dot z_d^T \Delta \dot z_d$")
    return _finish(fig, ax, path, "t", "human power",
                   f"{des.name}: mean human power {pw.mean_open:.3g} -> {np.mean(pw.p_open - pw.p_rio):.3g} "
                   "with the RIO")


def plot_design_multi(des: "RIOMultiDesign", out: Path) -> list:
    """``floquet.png``, ``zeta_scan.png``, ``orbit.png`` and (with a power check) ``power.png`` in ``out``.

    Parameters
    ----------
    des : RIOMultiDesign
    out : Path
        Directory.

    Returns
    -------
    list of Path
    """
    out = Path(out)
    paths = [plot_mode_floquet(des, out / "floquet.png"), plot_mode_zeta_scans(des, out / "zeta_scan.png"),
             plot_mode_orbits(des, out / "orbit.png")]
    if des.power is not None:
        paths.append(plot_power(des, out / "power.png"))
    return paths


def design_figures(procedure: "RIOMultiDesign", spec, out: Path, robust=None) -> None:
    """The figures ``rio design`` writes into ``out`` for an n-DOF plant (:func:`plot_design_multi`; ``spec`` and
    ``robust`` unused: the modal design has no ``[uncertainty]`` design)."""
    plot_design_multi(procedure, out)

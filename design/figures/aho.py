"""Plots of AHO simulations and designs, in the layout of thesis Figs 3.1-3.4 (matplotlib, Agg).

* :func:`plot_simulation` -- Fig 3.1 (oscillator: ``z`` and ``x1``, ``y1``, ``y2``),
  Fig 3.3 (1-DOF entrainment: ``z`` blue and ``x1`` red, ``y1``, ``y2``) and Fig 3.4
  (n-DOF: ``z1`` and ``x1``, the other modes ``z2``, ``y1``, ``y2``, ``y3``); dashed lines
  are the true values of each segment.
* :func:`plot_hebbian` -- Fig 3.2: frequency estimates of (3.34) for large and small
  ``epsilon`` next to the AHO's ``y1``.
* :func:`plot_multipliers`, :func:`plot_gain_sweep` -- the design's Floquet multipliers
  and its gain sweep (both written by :func:`design_figures`, as ``aho design`` does).
"""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cpgdesign.design.figures.common import save_figure  # noqa: E402

__all__ = ["plot_simulation", "plot_hebbian", "plot_multipliers", "plot_gain_sweep", "design_figures"]


def _truth_steps(ax, res, index: int, label: str) -> None:
    for seg in res.segments:
        if seg.truth is not None and index < seg.truth.size:
            ax.plot([seg.t_start, seg.t_end], [seg.truth[index]] * 2, "k--", lw=0.8,
                    label=label if seg is res.segments[0] else None)


def plot_simulation(res, path, title: str = "") -> pathlib.Path:
    """Time courses of an AHO simulation in the layout of Fig 3.1, 3.3 or 3.4."""
    t = res.t
    if res.mode == "oscillator":
        rows = 3
    else:
        rows = 3 if res.n == 1 else 5
    fig, axes = plt.subplots(rows, 1, figsize=(8, 2.0 * rows), sharex=True)
    ax = axes[0]
    if res.mode == "oscillator":
        ax.plot(t, res.signal(t), "b", lw=0.8, label="z")
        fig_name = "Fig 3.1 layout"
    else:
        ax.plot(t, res.z_modal, "b", lw=0.8, label="z" if res.n == 1 else "z1 (modal)")
        fig_name = "Fig 3.3 layout" if res.n == 1 else "Fig 3.4 layout"
    ax.plot(t, res.column("x1"), "r", lw=0.8, label="x1")
    ax.legend(loc="upper right", fontsize=8)
    k = 1
    if res.mode == "entrainment" and res.n > 1:
        ax = axes[k]
        zm = res.states[:, : res.n] @ _modal_rows(res)
        for i in range(1, res.n):
            ax.plot(t, zm[:, i], lw=0.8, label=f"z{i + 1} (modal)")
        ax.legend(loc="upper right", fontsize=8)
        k += 1
    labels = {"y1": "y1 (frequency)", "y2": "y2 (amplitude)" if res.mode == "oscillator" else "y2 (damping d)"}
    for i, name in enumerate(("y1", "y2")):
        ax = axes[k]
        ax.plot(t, res.column(name), "r", lw=1.0, label=labels[name])
        _truth_steps(ax, res, i, "true value")
        ax.legend(loc="upper right", fontsize=8)
        k += 1
    if res.mode == "entrainment" and res.n > 1:
        ax = axes[k]
        for i in range(res.n - 1):
            ax.plot(t, res.column(f"y3_{i + 1}"), lw=1.0, label=f"y3_{i + 1} (delta)")
            _truth_steps(ax, res, 2 + i, "true value" if i == 0 else None)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{title} ({fig_name})" if title else fig_name)
    return save_figure(fig, path, dpi=110)


def _modal_rows(res) -> np.ndarray:
    """``t_in'`` so that ``q @ t_in' = z_modal`` (stored by the simulation)."""
    t_in = res.extra.get("t_in")
    return np.eye(res.n) if t_in is None else np.asarray(t_in).T


def plot_hebbian(comparison, path) -> pathlib.Path:
    """Fig 3.2: Hebbian frequency estimates, large ``epsilon`` (left) and small (right)."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.8))
    for row in comparison.rows:
        res = row.result
        ax = left if row.kind == "aho" or row.epsilon >= 10 else right
        est = res.column("y1") if row.kind == "aho" else res.column("omega_est")
        ax.plot(res.t, est, lw=0.9, label=row.label)
    for ax, name in ((left, "large epsilon (fast, biased)"), (right, "small epsilon (slow, accurate)")):
        ax.axhline(comparison.omega, color="k", ls="--", lw=0.8, label="input frequency")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("frequency estimate [rad/s]")
        ax.set_title(name)
        ax.legend(fontsize=8)
    left.set_xlim(0, comparison.short_horizon)
    fig.suptitle("Fig 3.2 layout: Hebbian learning (3.34) vs adaptive AHO (3.17)")
    return save_figure(fig, path, dpi=110)


def plot_multipliers(multipliers, path, title: str = "") -> pathlib.Path:
    """Floquet multipliers against the unit circle."""
    mult = np.asarray(multipliers, dtype=complex)
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), "k", lw=0.8)
    ax.plot(mult.real, mult.imag, "rx")
    ax.set_aspect("equal")
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.set_title(title or "Floquet multipliers")
    return save_figure(fig, path, dpi=110)


def plot_gain_sweep(sweep, path, title: str = "") -> pathlib.Path:
    """Largest nontrivial Floquet multiplier against the common gain scale."""
    fig, ax = plt.subplots(figsize=(6, 3.8))
    ax.loglog(sweep.scales, sweep.floquet_max, "o-", ms=3)
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.axvline(1.0, color="g", ls=":", lw=0.8, label="design gains")
    if sweep.lost_at is not None:
        ax.axvline(sweep.lost_at, color="r", ls=":", lw=0.8, label=f"stability lost at x{sweep.lost_at:.3g}")
    ax.set_xlabel(f"scale of {', '.join(sweep.gains)}")
    ax.set_ylabel("max |nontrivial multiplier|")
    ax.set_title(title or "Gain sweep")
    ax.legend(fontsize=8)
    return save_figure(fig, path, dpi=110)


def design_figures(procedure, spec, out, robust=None) -> None:
    """The figures ``aho design`` writes into the directory ``out``: ``floquet.png`` (the multipliers) and, after
    a gain sweep, ``gain_sweep.png`` (``robust`` unused: the AHO has no ``[uncertainty]`` design)."""
    plot_multipliers(procedure.floquet.multipliers, out / "floquet.png", f"{spec.name}: Floquet multipliers")
    if procedure.sweep is not None:
        plot_gain_sweep(procedure.sweep, out / "gain_sweep.png", f"{spec.name}: gain sweep")

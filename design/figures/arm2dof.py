"""Figures of ``cpgdesign study thesis_arm2dof`` (:mod:`cpgdesign.design.studies.arm2dof`).

``arm2dof_multipliers.png``
    The Floquet multipliers of the nonlinear orbit in the complex plane with the unit circle:
    the per-joint design (both units, each alone) and the coupled design (search, modal).
``arm2dof_tip.png``
    The end-tip path in the workspace: the target circle, the orbit of each design, the long run
    from a perturbed start, and the co-simulated C's paths (with the soft start's transient and,
    for a thesis-pattern design, its shaking); the links at the centre drawn for scale.
``arm2dof_cosim.png`` (:func:`cosim_figure`)
    The co-simulation of the generated C (:mod:`cpgdesign.verification.studies.arm2dof`): end-tip error,
    joint efforts with and without the units, and the perturbation's growth.
"""

from __future__ import annotations

import numpy as np

from cpgdesign.design.figures.common import plt

__all__ = ["multipliers_figure", "tip_figure", "cosim_figure"]

_STYLE = {"both": ("#d62728", "o", "per-joint, both units"),
          "joint1_alone": ("#ff9896", "^", "per-joint, unit 1 alone"),
          "joint2_alone": ("#ffbb78", "v", "per-joint, unit 2 alone"),
          "coupled": ("#2ca02c", "s", "coupled (search)"),
          "modal": ("#1f77b4", "D", "modal RIO (Theorem 3)")}


def multipliers_figure(study):
    """Multipliers of each computed design in the complex plane (module notes)."""
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.4", lw=1, label="unit circle")
    for key, (col, mk, lab) in _STYLE.items():
        r = study.results.get(key)
        if r is None:
            continue
        z = np.asarray(r.multipliers)
        ax.scatter(z.real, z.imag, color=col, marker=mk, s=36, alpha=0.85,
                   label=f"{lab}: max |lambda| = {r.floquet_max:.3g}")
    lim = max(1.2, min(3.0, max(float(np.abs(study.results[k].multipliers).max()) for k in study.results
                                if k in _STYLE) * 1.1))
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.85", lw=0.6)
    ax.axvline(0, color="0.85", lw=0.6)
    ax.set_xlabel("Re lambda")
    ax.set_ylabel("Im lambda")
    ax.set_title(f"Floquet multipliers on the nonlinear orbit (mu = {study.setup.mu:g})")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def tip_figure(study):
    """End-tip path in the workspace (module notes)."""
    s = study.setup
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(s.centre[0] + s.radius * np.cos(th), s.centre[1] + s.radius * np.sin(th), "k--", lw=1.2,
            label="target circle (r = 0.1 m, T = 10 s)")
    for key in ("both", "coupled", "modal"):
        r = study.results.get(key)
        if r is None:
            continue
        col, _, lab = _STYLE[key]
        tip = s.tip(r.orbit.x[:, :2])
        ax.plot(tip[:, 0], tip[:, 1], color=col, lw=1.5, label=f"orbit, {lab} (rms {r.tracking_rms:.2g} m)")
    for key, lr in study.long_runs.items():
        if lr is None:
            continue
        tip = s.tip(lr["x"][:, :2])
        ok = np.all(np.isfinite(tip), axis=1) & (np.abs(tip).max(axis=1) < 3)
        col = _STYLE["both" if key == "per_joint" else key][0]
        ax.plot(tip[ok, 0], tip[ok, 1], color=col, lw=0.5, alpha=0.5, label=f"long run from a perturbation ({key})")
    for lab, run in getattr(study, "cosims", {}).items():
        if lab == "person alone" or (lab == "coupled" and run is study.cosims.get("per-joint")):
            continue
        tip = s.tip(np.nan_to_num(run.theta, nan=0.0))
        tip[~np.all(np.isfinite(run.theta), axis=1)] = np.nan
        ax.plot(tip[:, 0], tip[:, 1], lw=0.6, alpha=0.8, label=f"co-simulated C: {lab}")
    # the arm at the centre, for scale
    l1 = 2 * s.par[0]
    e = np.array([l1 * np.cos(s.theta_c[0]), l1 * np.sin(s.theta_c[0])])
    ax.plot([0, e[0], s.centre[0]], [0, e[1], s.centre[1]], color="0.6", lw=3, solid_capstyle="round",
            label="arm at the centre")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("End-tip path in the workspace")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def cosim_figure(runs: dict):
    """Co-simulation figure: ``runs`` maps a label to a :class:`cpgdesign.verification.studies.arm2dof.ArmCosim`.

    Top: the end-tip error; middle: the person's joint force (log scale) with the units and,
    dashed black, without them; bottom: the kicked run minus the same run without the kick.
    """
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 8.4), sharex=True)
    for lab, run in runs.items():
        ls = "--" if lab == "coupled" else "-"
        axes[0].plot(run.t, run.tip_error * 1e3, ls, lw=0.8, label=lab)
        axes[1].semilogy(run.t[:-1], np.linalg.norm(run.v, axis=1), ls, lw=0.8, label=f"{lab}: |Bc f|")
        axes[2].semilogy(run.t, np.maximum(run.deviation, 1e-16), ls, lw=0.8, label=lab)
    if runs:
        first = next(iter(runs.values()))
        axes[1].plot(first.t[:-1], np.linalg.norm(first.v_off, axis=1), "k--", lw=0.8,
                     label="|Bc f| without units (feedforward along the target)")
    axes[0].set_ylabel("tip error (mm)")
    axes[1].set_ylabel("joint effort (N m)")
    axes[2].set_ylabel("|theta_kicked - theta| (rad)")
    axes[2].set_xlabel("t (s)")
    for a in axes:
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    axes[0].set_title("Generated C in closed loop with the nonlinear arm and the person")
    fig.tight_layout()
    return fig

"""``verify.png``: the figure of a verification run (matplotlib, Agg backend; loaded only to plot).

:func:`verify_figure` draws a :class:`~cpgdesign.verification.run.VerifyResult` and
returns the figure; the command adapter saves it
(:func:`cpgdesign.design.figures.common.save_figure`).

The figure is meant to be read without the source: every axis names its quantity and unit
(the spec's units: :data:`POSITION_UNIT`, :data:`FORCE_UNIT`, time in s; the bottom panel's
errors are relative, unitless), every legend sits to the right of its panel (off the
data), the scenario's windows are shaded and named in the legend, and a caption under the
panels says what the shading and the last panel mean.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["verify_figure", "DPI"]

#: Resolution ``verify.png`` is written at.
DPI = 110

#: Below double rounding: an exact match is drawn at this floor on the log axis.
_FLOOR = 1e-17

#: The unit of ``z`` on the axes: the spec's (the toolkit has no unit system; docs/spec.md, Units).
POSITION_UNIT = "m or rad"
#: The unit of the forces ``u`` and ``v``: the spec's.
FORCE_UNIT = "N or N m"

#: Colours of the shaded windows, in the scenario's order.
_WINDOW_COLORS = ("C2", "C4", "C8", "C9")

#: The caption under the panels.
CAPTION = ("Shaded: the scenario's windows (named in the top legend), over which verify.json's per-window metrics "
           "are taken; tracking_error and effort_ratio are those of the first one named. Units are the spec's (docs/spec.md: SI in the bundled examples, z in m or rad, forces in N "
           "or N m). Bottom: |u_C - u_toolkit| / max |u_toolkit|, unitless; the C passes while the blue curve "
           "stays under the dashed limit.")


def _legend(ax) -> None:
    """The panel's legend, to the right of the panel (never on the data)."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False, borderaxespad=0.0)


def _motion(ax, vr, t) -> None:
    """``z`` of the C loop, ``z_d`` and ``z`` without the controller."""
    res, sc = vr.loop, vr.scenario
    zd, _, _ = sc.reference(t)
    for i in range(sc.n):
        ax.plot(t, res.z[:, i], lw=1, label=f"z{i + 1} (generated C)" if sc.n > 1 else "z (generated C)")
    if sc.has_human:
        ax.plot(t, zd[:, 0], "k--", lw=0.8, label="z_d")
    if vr.without is not None:
        ax.plot(t, vr.without[:, 0], color="0.6", lw=0.8, label="z without controller")
    for k, w in enumerate(sc.windows):
        ax.axvspan(w.t0, w.t1, color=_WINDOW_COLORS[k % len(_WINDOW_COLORS)], alpha=0.08,
                   label=f"window: {w.name}")
    if sc.t_switch is not None:
        ax.axvline(sc.t_switch, color="C3", lw=0.9, ls=":", label=f"switch-on, t = {sc.t_switch:g} s")
    _legend(ax)
    ax.set_ylabel(f"position z [{POSITION_UNIT}]")
    doc = vr.document
    ax.set_title(f"{doc.name}: scenario {sc.name}, target {doc.target}, {'PASS' if doc.passed else 'FAIL'}")


def _human(ax, vr, t) -> None:
    """``v`` with the controller and ``v_o`` without it."""
    res, sc = vr.loop, vr.scenario
    if sc.has_human:
        v_o = np.asarray(sc.v_without.map(t.size)(t[None, :]), dtype=float).reshape(-1, t.size)[0]  # DOF 1, as v
        ax.plot(t, res.v[:, 0], lw=1, label="v with controller")
        ax.plot(t, v_o, color="0.5", lw=0.8, label="v_o without (eq. 3)")
        _legend(ax)
    else:
        ax.text(0.5, 0.5, "no human (v = 0)", transform=ax.transAxes, ha="center")
    ax.set_ylabel(f"human force v [{FORCE_UNIT}]")


def _step_errors(ax, vr, t) -> None:
    """The C against the toolkit's step: open-loop replay and one step from the C's state, with the limit."""
    res = vr.loop
    scale = max(float(np.max(np.abs(vr.u_python[:, 0]))), 1e-300)
    replay = np.abs(res.u_c[:, 0] - vr.u_python[:, 0]) / scale
    ax.semilogy(t, np.maximum(replay, _FLOOR), lw=0.6, color="0.6", label="open-loop replay (u, relative)")
    if vr.one_step is not None:
        ax.semilogy(t, np.maximum(vr.one_step, _FLOOR), lw=0.8, label="one step from the C's state (max_rel_error)")
    limit = (vr.document.thresholds or {}).get("max_rel_error")
    if limit is not None:
        ax.axhline(limit, color="C3", lw=0.8, ls="--", label=f"limit {limit:g}")
    ax.set_ylim(bottom=_FLOOR / 2)
    _legend(ax)
    ax.set_ylabel("C vs toolkit step\n[relative, unitless]")
    ax.set_xlabel("time t [s]")


def verify_figure(vr):
    """The ``verify.png`` figure of a run whose C built (``vr.loop`` is not None).

    Panels: ``z`` against ``z_d`` (and without the controller); ``u`` of the C and of the
    continuous design; ``v`` with and without the controller; the C against the
    toolkit's step.  The scenario's windows are shaded (named in the top legend) and the
    switch-on time, when the scenario has one, is a dotted line; :data:`CAPTION` is written
    under the panels.

    Parameters
    ----------
    vr : VerifyResult

    Returns
    -------
    matplotlib.figure.Figure
    """
    import textwrap

    t = vr.loop.t
    fig, ax = plt.subplots(4, 1, figsize=(12, 10.5), sharex=True)
    _motion(ax[0], vr, t)
    ax[1].plot(t, vr.loop.u[:, 0], lw=1, label="u applied (generated C)")
    ax[1].plot(t, vr.u_reference[:, 0], "k--", lw=0.7, label="u (continuous design)")
    _legend(ax[1])
    ax[1].set_ylabel(f"controller force u [{FORCE_UNIT}]")
    _human(ax[2], vr, t)
    _step_errors(ax[3], vr, t)
    for k, w in enumerate(vr.scenario.windows):
        for a in ax[1:3]:
            a.axvspan(w.t0, w.t1, color=_WINDOW_COLORS[k % len(_WINDOW_COLORS)], alpha=0.08)
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.set_layout_engine("tight", rect=(0, 0.06, 1, 1))  # kept by save_figure: room for the caption
    fig.text(0.01, 0.01, "\n".join(textwrap.wrap(CAPTION, 150)), fontsize=8, va="bottom", ha="left")
    return fig

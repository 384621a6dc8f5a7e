"""``verify.png``: the figure of a verification run (matplotlib, Agg backend; loaded only to plot).

:func:`verify_figure` draws a :class:`~cpgdesign.verification.run.VerifyResult` and
returns the figure; the command adapter saves it
(:func:`cpgdesign.design.figures.common.save_figure`).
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


def _legend(ax) -> None:
    ax.legend(loc="upper right", fontsize=8)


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
    _legend(ax)
    ax.set_ylabel("z")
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
    ax.set_ylabel("v")


def _step_errors(ax, vr, t) -> None:
    """The C against the toolkit's step: open-loop replay and one step from the C's state, with the limit."""
    res = vr.loop
    scale = max(float(np.max(np.abs(vr.u_python[:, 0]))), 1e-300)
    replay = np.abs(res.u_c[:, 0] - vr.u_python[:, 0]) / scale
    ax.semilogy(t, np.maximum(replay, _FLOOR), lw=0.6, color="0.6", label="open-loop replay (u, relative)")
    if vr.one_step is not None:
        ax.semilogy(t, np.maximum(vr.one_step, _FLOOR), lw=0.8, label="one step from the C's state (max_rel_error)")
    ax.axhline(vr.document.thresholds["max_rel_error"], color="C3", lw=0.8, ls="--", label="limit")
    ax.set_ylim(bottom=_FLOOR / 2)
    _legend(ax)
    ax.set_ylabel("C vs toolkit step")
    ax.set_xlabel("t (s)")


def verify_figure(vr):
    """The ``verify.png`` figure of a run whose C built (``vr.loop`` is not None).

    Panels: ``z`` against ``z_d`` (and without the controller); ``u`` of the C and of the
    continuous design; ``v`` with and without the controller; the C against the
    toolkit's step.  The scenario's windows are shaded.

    Parameters
    ----------
    vr : VerifyResult

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = vr.loop.t
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    _motion(ax[0], vr, t)
    ax[1].plot(t, vr.loop.u[:, 0], lw=1, label="u applied (generated C)")
    ax[1].plot(t, vr.u_reference[:, 0], "k--", lw=0.7, label="u (continuous design)")
    _legend(ax[1])
    ax[1].set_ylabel("u")
    _human(ax[2], vr, t)
    _step_errors(ax[3], vr, t)
    for w in vr.scenario.windows:
        for a in ax[:3]:
            a.axvspan(w.t0, w.t1, color="C2", alpha=0.06)
    return fig

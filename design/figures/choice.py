"""The trade-off of the RIO choice (:mod:`cpgdesign.design.rio.choose`): ``delta`` against the closed-loop margin."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["choice_figure"]


def choice_figure(choice: dict, path, name: str) -> Path:
    """``choice.png``: per ``varpi``, the best ``floquet_max`` over ``h`` against ``delta``; the margin and the choice.

    Parameters
    ----------
    choice : dict
        design.json ``choice`` (:meth:`cpgdesign.design.rio.choose.RIOChoice.record`).
    path : path
    name : str
        The design's name (title).

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cpgdesign.design.figures.common import save_figure

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    cmap = plt.get_cmap("viridis")
    curves = choice["curves"]
    for i, c in enumerate(curves):
        d = np.array(c["delta"], dtype=float)
        f = np.array([np.nan if v is None else v for v in c["floquet_max"]], dtype=float)
        ok = np.array(c["feasible"], dtype=bool)
        col = cmap(i / max(1, len(curves) - 1))
        ax.plot(d, f, "-", color=col, lw=1, label=f"varpi = {c['varpi']:.3g} rad/s")
        ax.plot(d[ok], f[ok], "o", color=col, ms=3)
    lim = 1 - choice["floquet_margin"]
    ax.axhline(lim, color="r", ls="--", lw=1, label=f"1 - floquet_margin = {lim:g}")
    ax.axhline(1.0, color="k", ls=":", lw=1, label="stability limit |multiplier| = 1")
    ax.plot([choice["delta"]], [next((f for c in curves if c["varpi"] == choice["varpi"]
                                      for dd, f in zip(c["delta"], c["floquet_max"]) if dd == choice["delta"]), lim)],
            "r*", ms=14, label=f"chosen: delta = {choice['delta']:.4g}, varpi = {choice['varpi']:.3g}")
    ax.set_xlabel("delta, damping the RIO compensates (N s/m or N m s/rad)")
    ax.set_ylabel("closed-loop floquet_max (best h), per period")
    ax.set_ylim(0, 1.5)
    ax.set_title(f"{name}: the choice of delta and varpi (dots: all conditions met; binding: {choice['binding']})",
                 fontsize=9)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    return save_figure(fig, path)

"""``fig8.png``: the paper's Fig. 8 layout for the fixed-human study (:mod:`cpgdesign.design.studies.fig8`).

Paper Fig. 8 ("Comparisons of human effort and tracking error") shows, per virtual load, the
average effort and the average error with and without the RIO.  Here: the average effort (top
row) and the average error (bottom row, log scale) for ``m = 2`` (left) and ``m = 5`` (right)
against ``d``; per load four bars, each human (Table I's mixed model, ``alpha = 0``) without and
with the RIO.  Where the loop with the RIO is unstable (``floquet_max >= 1``) there is no bar but a
red cross at the foot of the axis; the ``floquet_max`` of each row is written under its bars.
"""

from __future__ import annotations

import numpy as np

from cpgdesign.design.figures.common import plt

__all__ = ["fig8_figure"]

#: Bars per load: (human, rio on, colour, hatch, label).
_BARS = (("tableI", False, "#bdbdbd", "", "Table I human, RIO off"),
         ("tableI", True, "#3182bd", "", "Table I human, RIO on"),
         ("alpha0", False, "#bdbdbd", "//", "alpha = 0 human, RIO off"),
         ("alpha0", True, "#3182bd", "//", "alpha = 0 human, RIO on"))


def fig8_figure(study, title: str | None = None):
    """Figure of a :class:`cpgdesign.design.studies.fig8.Fig8Study` (module notes).

    Parameters
    ----------
    study : Fig8Study
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    masses = sorted({r.m for r in study.rows})
    dampings = sorted({r.d for r in study.rows})
    rows = {(r.m, r.d, r.human): r for r in study.rows}
    fig, axes = plt.subplots(2, len(masses), figsize=(5.6 * len(masses), 7.6), squeeze=False)
    width = 0.2
    x = np.arange(len(dampings))
    for j, m in enumerate(masses):
        for i, (metric, ylabel) in enumerate((("effort", "average effort  sum v^2 / n"),
                                              ("error", "average error  sum (z - z_d)^2 / sum z_d^2"))):
            ax = axes[i, j]
            values, labelled = [], set()
            for b, (human, on, colour, hatch, label) in enumerate(_BARS):
                xs = x + (b - 1.5) * width
                for xk, d in zip(xs, dampings):
                    r = rows[(m, d, human)]
                    v = getattr(r, f"{metric}_{'on' if on else 'off'}")
                    if v is None:
                        if on:  # the loop with the RIO is unstable
                            ax.plot([xk], [0], "x", color="#de2d26", ms=8, mew=2, clip_on=False,
                                    transform=ax.get_xaxis_transform(),
                                    label=None if "unstable" in labelled else "RIO on: unstable")
                            labelled.add("unstable")
                        continue
                    values.append(v)
                    ax.bar([xk], [v], width, color=colour, hatch=hatch, edgecolor="k", lw=0.5,
                           label=None if label in labelled else label)
                    labelled.add(label)
            if metric == "error":
                ax.set_yscale("log")
                if values:
                    ax.set_ylim(min(values) / 3, max(values) * 3)
            ax.set_xticks(x)
            labels = []
            for d in dampings:
                fm = [rows[(m, d, h)].floquet_max for h in ("tableI", "alpha0")]
                labels.append(f"d = {d:g}\n" + "\n".join(f"{v:.3g}" for v in fm))
            ax.set_xticklabels(labels, fontsize=8)
            ax.set_ylabel(ylabel, fontsize=9)
            ax.set_title(f"m = {m:g}: average {metric}", fontsize=10)
            ax.grid(axis="y", alpha=0.3)
            if i == 0 and j == 0:
                ax.legend(fontsize=7, loc="upper left")
    fig.text(0.5, 0.005, "under each load: floquet_max with the RIO, Table I human (upper) and alpha = 0 human (lower); "
             ">= 1: unstable, no bar", ha="center", fontsize=8)
    fig.suptitle(title or f"paper Fig. 8 in the fixed-human model (delta = {study.rio['delta']:g}, "
                 f"g = {study.g:.5g} from (11a))", fontsize=11)
    return fig

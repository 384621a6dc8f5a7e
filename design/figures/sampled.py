"""The sampled-data certificate against the sample time (``codegen --dt auto`` writes ``sampled.png``).

Two panels over ``dt`` (log axis): the sampled loop's largest Floquet multiplier with its
tolerance, and (RIO) the damping-compensation error against Theorem 1's ``delta z_d'``;
the continuous design's values dashed, the allowed compensation error dotted, the chosen
``dt`` and the generated C's ``dt`` marked.  Every marker and line is in the legend (a red
cross: the certificate fails at that ``dt``), placed outside the panels so it hides no data.  The certificates are duck-typed (``dt``, ``floquet_max``, ``tolerance``,
``compensation``, ``certified``, ``world.continuous_floquet_max``), so this module needs
nothing from codegen.
"""

from __future__ import annotations

from cpgdesign.design.figures.common import plt

__all__ = ["sampled_figure"]


def sampled_figure(certificates, chosen_dt: float | None = None, title: str | None = None, generated=None):
    """Figure of sampled certificates at several sample times.

    Parameters
    ----------
    certificates : sequence of SampledCertificate
        :class:`cpgdesign.codegen.sampled.SampledCertificate` at different ``dt``.
    chosen_dt : float, optional
        The ``dt`` ``--dt auto`` chose: a vertical line.
    title : str, optional
    generated : tuple, optional
        ``(dt, floquet_max, certified)`` of the generated C (its manifest.json): a vertical
        line and a diamond at its multiplier.

    Returns
    -------
    matplotlib.figure.Figure
    """
    certs = sorted(certificates, key=lambda c: c.dt)
    dts = [c.dt for c in certs]
    fig, axes = plt.subplots(2, 1, figsize=(10.0, 6.0), sharex=True)
    ax = axes[0]
    fm = [c.floquet_max if c.floquet_max is not None else float("nan") for c in certs]
    tol = [c.tolerance if c.floquet_max is not None else 0.0 for c in certs]
    ax.errorbar(dts, fm, yerr=tol, marker="o", color="#3182bd", capsize=3,
                label="sampled loop (generated step), bar: tolerance")
    failed = [(c.dt, f) for c, f in zip(certs, fm) if not c.certified]
    if failed:
        ax.plot(*zip(*failed), "x", color="#de2d26", ms=10, ls="none", label="certificate fails at this dt")
    if generated is not None and generated[0] and generated[1] is not None:
        ax.plot([generated[0]], [generated[1]], "D", color="#756bb1", ms=7, ls="none",
                label=f"generated C, dt = {generated[0]:g} s" + ("" if generated[2] else " (NOT certified)"))
    cont = certs[0].world.continuous_floquet_max if certs else None
    if cont is not None:
        ax.axhline(cont, ls="--", color="0.4", label=f"continuous design {cont:.4g}")
    ax.axhline(1.0, color="#de2d26", lw=0.8, label="1: stability limit")
    ax.set_ylabel("largest |Floquet multiplier|")
    ax.set_xscale("log")
    ax = axes[1]
    comps = [c.compensation for c in certs]
    if any(x is not None for x in comps):
        err = [x["error"] if x is not None else float("nan") for x in comps]
        ax.plot(dts, err, "o-", color="#31a354", label="sampled: |U1 - delta a omega| / (delta a omega)")
        c0 = next(x for x in comps if x is not None)
        if c0["continuous_error"] is not None:
            ax.axhline(c0["continuous_error"], ls="--", color="0.4", label=f"continuous {c0['continuous_error']:.3g}")
            ax.axhline(c0["continuous_error"] + c0["tolerance"], ls=":", color="#de2d26",
                       label=f"allowed (+ {c0['tolerance']:g})")
        ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "no damping-compensation target (AHO)", ha="center", va="center", transform=ax.transAxes)
    ax.set_ylabel("compensation error")
    ax.set_xlabel("sample time dt (s)")
    for a in axes:
        if chosen_dt is not None:
            a.axvline(chosen_dt, color="#31a354", lw=1.2, ls="-.", label=f"--dt auto's choice, {chosen_dt:g} s")
        if generated is not None and generated[0] and generated[0] != chosen_dt:
            a.axvline(generated[0], color="#756bb1", lw=1.0, ls=":", label=f"generated C's dt, {generated[0]:g} s")
        a.grid(True, which="both", alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    default = f"sampled-data certificate; chosen dt = {chosen_dt:g} s" if chosen_dt else "sampled-data certificate"
    if generated is not None and generated[0] and generated[0] != chosen_dt:
        default = ("sampled-data certificate; " + (f"--dt auto would choose {chosen_dt:g} s, " if chosen_dt else "")
                   + f"the generated C runs at {generated[0]:g} s")
    axes[0].set_title(title or default)
    fig.tight_layout()
    return fig

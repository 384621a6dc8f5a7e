"""Figures of the ``(varpi, r, h, mu)`` atlas (``cpgdesign rio atlas``).

``atlas_slices.png``
    ``log10 floquet_max`` on the ``(varpi, r)`` plane (log axes, as ``region``) at up to four
    ``(h, mu)`` of the atlas (its corners), the Floquet-stable set outlined and the boundary of
    Theorem 2's region (16)-(17) (``region_stable``) dashed.
``atlas_summary.png``
    Per ``(h, mu)``: the fraction of the computed points that are Floquet-stable, and the fraction
    on which the (17) verdict agrees with Floquet's.
"""

from __future__ import annotations

import numpy as np

from cpgdesign.design.figures.common import plt

__all__ = ["atlas_slices_figure", "atlas_summary_figure", "slice_indices"]


def slice_indices(n_h: int, n_mu: int) -> list:
    """The ``(h, mu)`` index pairs drawn: the corners of the ``(h, mu)`` grid, without repeats."""
    out = []
    for i in (0, n_h - 1):
        for j in (0, n_mu - 1):
            if (i, j) not in out:
                out.append((i, j))
    return out


def atlas_slices_figure(ds, spec=None):
    """``atlas_slices.png`` of an atlas Dataset (module notes).

    Parameters
    ----------
    ds : xarray.Dataset
        From ``atlas.zarr``.
    spec : Spec, optional
        For the title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    varpi, r, h, mu = (ds[k].values for k in ("varpi", "r", "h", "mu"))
    pairs = slice_indices(h.size, mu.size)
    cols = min(2, len(pairs))
    rows = int(np.ceil(len(pairs) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(5.4 * cols, 4.3 * rows), squeeze=False)
    fm_all = ds["floquet_max"].values
    for ax, (i, j) in zip(axes.ravel(), pairs):
        F = fm_all[:, :, i, j]  # (varpi, r)
        Z = np.log10(np.clip(np.where(np.isfinite(F), F, np.nan), 1e-6, 1e6))
        mesh = ax.pcolormesh(varpi, r, Z.T, shading="auto", cmap="viridis", vmin=-2, vmax=1)
        if varpi.size > 1 and r.size > 1:
            stable = np.where(np.isfinite(F), (F < 1).astype(float), np.nan)
            if np.nanmin(stable) < 0.5 < np.nanmax(stable):
                ax.contour(varpi, r, stable.T, levels=[0.5], colors="w", linewidths=1.2)
            reg = ds["region_stable"].values[:, :, i, j].astype(float)
            if reg.min() < 0.5 < reg.max():
                ax.contour(varpi, r, reg.T, levels=[0.5], colors="#de2d26", linewidths=1.2, linestyles="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("varpi (rad/s)")
        ax.set_ylabel("r = |d - alpha| / delta")
        ax.set_title(f"h = {h[i]:.4g}, mu = {mu[j]:.4g} (white: floquet_max = 1; red dashed: (17))", fontsize=8)
        fig.colorbar(mesh, ax=ax, label="log10 floquet_max (grey: not computed)")
    for ax in axes.ravel()[len(pairs):]:
        ax.set_visible(False)
    name = getattr(spec, "name", ds.attrs.get("spec_name", ""))
    fig.suptitle(f"{name}: (varpi, r, h, mu) atlas, varpi-r slices", fontsize=10)
    fig.tight_layout()
    return fig


def atlas_summary_figure(ds, name: str = ""):
    """``atlas_summary.png``: stable fraction and (17)-Floquet agreement per ``(h, mu)`` (module notes)."""
    h, mu = ds["h"].values, ds["mu"].values
    fm = ds["floquet_max"].values
    st = ds["status"].values
    reg = ds["region_stable"].values
    computed = st == 1
    stable = computed & (fm < 1)
    n = np.maximum(computed.sum(axis=(0, 1)), 1)
    frac = stable.sum(axis=(0, 1)) / n
    agree = (computed & (reg == stable)).sum(axis=(0, 1)) / n
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.0))
    for ax, data, label in ((axes[0], frac, "Floquet-stable fraction"), (axes[1], agree, "(17) agrees with Floquet")):
        if h.size > 1 and mu.size > 1:
            mesh = ax.pcolormesh(mu, h, data, shading="auto", cmap="magma", vmin=0, vmax=1)
            fig.colorbar(mesh, ax=ax, label=label)
            ax.set_xlabel("mu")
            ax.set_ylabel("h")
        else:
            x, xl = (mu, "mu") if h.size == 1 else (h, "h")
            ax.plot(x, data.ravel(), "o-")
            ax.set_ylim(-0.02, 1.02)
            ax.set_xlabel(xl)
            ax.set_ylabel(label)
        ax.set_title(label + " of the computed points", fontsize=9)
    fig.suptitle(f"{name}: atlas summary per (h, mu)", fontsize=10)
    fig.tight_layout()
    return fig

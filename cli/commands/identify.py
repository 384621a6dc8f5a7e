"""``cpgdesign identify human|plant CSV``: write identified.json and the spec table, print the summary."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Mapping, TextIO

from cpgdesign.cli.status import ExitCode, verdict
from cpgdesign.design.documents.base import write_json
from cpgdesign.design.errors import SpecError
from cpgdesign.design.identify.human import (HumanIdentification, IdentifyOptions, collinearity_text, human_toml,
                                             identify_human, load_human_data)
from cpgdesign.design.identify.plant import PlantOptions, identify_plant, load_plant_data, plant_toml

__all__ = ["run_identify_human", "run_identify_plant"]


def _report(ident: HumanIdentification, log: TextIO) -> None:
    src = Path(ident.data.source).name
    for name, f in ident.fits.items():
        vals = ", ".join(f"{k} = {v:.4g}" + (f" ({s:.2g})" if math.isfinite(s) else " (fixed)" if k in f.fixed
                                              else " (no stderr)")
                         for (k, v), s in zip(f.values().items(), f.stderr))
        print(f"{src}: {name}: {vals}; R^2 = {f.r2:.4g}, rms = {f.rms:.3g}", file=log)
        if not f.identifiable and name != "mixed":          # the mixed model's reason is a NOT accepted line
            print(f"{src}: {name}: not identifiable: {collinearity_text(f)}", file=log)
    est = ident.estimator
    print(f"{src}: mixed model estimator: {est['name']} ({est['why']})", file=log)
    if ident.output_error:
        vals, se = ident.model("mixed"), ident.stderr()
        txt = ", ".join(f"{k} = {v:.4g}" + (f" ({se[k]:.2g})" if se[k] is not None else " (fixed)")
                        for k, v in vals.items())
        res = ident.oe.result
        print(f"{src}: mixed (output error): {txt}; {res.status}, autocorrelation inflation {res.inflation:.3g}",
              file=log)
        if ident.oe.plant is not None:
            pl = ident.oe.plant
            print(f"{src}: plant (1) estimated with the law: " + ", ".join(
                f"{k} = {pl[k]:.4g} ({pl['stderr'][k]:.2g})" for k in ("m", "d", "k")), file=log)
        h = ident.oe.holdout
        if h:
            print(f"{src}: held-out blocks ({100 * h['fraction']:.0f} % of the record): R^2 of z - z_d = "
                  f"{h['r2_e']:.4g}, of v = {h['r2_v']:.4g}", file=log)
    if ident.plant is not None:
        rr = ", ".join(f"{k} = {'n/a' if v is None else f'{v:.4f}'}" for k, v in ident.r.items())
        print(f"{src}: correlations: {rr}", file=log)
    e = ident.eq16
    wn = "undefined" if ident.omega_n is None else f"{ident.omega_n:.4g} rad/s"
    print(f"{src}: eq16 ({e['plant_source']}): d - alpha = {e['d_alpha']:.4g}, k - beta = {e['k_beta']:.4g}: "
          f"{'ok' if e['holds'] else 'FAILED'}; omega_n = {wn}", file=log)
    if ident.accepted:
        print(f"{src}: accepted", file=log)
    else:
        for why in ident.failed:
            print(f"{src}: NOT accepted: {why}", file=log)


def run_identify_human(csv_path: str | Path, out_dir: str | Path, fix: Mapping[str, float] | None = None,
                       plant: Mapping[str, float] | None = None, log: TextIO | None = None,
                       options: IdentifyOptions | None = None) -> ExitCode:
    """``cpgdesign identify human CSV [--fix k_hat=0] [--plant m=..,d=..,k=..]``: identified.json and human.toml.

    Parameters
    ----------
    csv_path : str or Path
    out_dir : str or Path
        Directory to write into (the CLI passes a stage directory).
    fix : mapping, optional
        From :func:`~cpgdesign.cli.values.parse_assignments` with ``allowed = HUMAN_PARAMS``.
    plant : mapping, optional
        From :func:`~cpgdesign.cli.values.parse_assignments` with ``allowed = PLANT_KEYS`` (all three required).
    log : text stream, optional
        Summary and reasons (stdout by default).

    Returns
    -------
    ExitCode
        OK accepted (R^2 of (18) >= r2_min, identifiable, (16) holds, r_m >= r_min
        when a plant is given); NOT_VERIFIED otherwise (the reasons are printed,
        one line each).  Collinear regressors (e.g. ``k_hat`` free with a
        sinusoidal ``z_d``, or ``z = z_d``) are NOT_VERIFIED with the dependent
        parameters named, never a numerical failure.

    Raises
    ------
    SpecError
        Bad CSV or options (exit 2 at the command line).
    """
    log = log or sys.stdout
    ident = identify_human(load_human_data(csv_path, options), fix=fix, plant=plant, options=options)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "identified.json", ident.to_dict())
    (out / "human.toml").write_text(human_toml(ident))
    _report(ident, log)
    return verdict(ident.accepted)


def run_identify_plant(csv_path: str | Path, out_dir: str | Path, order: int = 4, log: TextIO | None = None,
                       options: PlantOptions | None = None) -> ExitCode:
    """``cpgdesign identify plant CSV [--order N]``: identified.json and plant.toml.

    Returns
    -------
    ExitCode
        OK accepted (by default the output-error fit of (1): held-out simulation R^2 and the full
        record's >= r2_min, white residuals, m, d, k resolved; see
        :class:`~cpgdesign.design.identify.plant.PlantOptions`), NOT_VERIFIED otherwise, also for a
        record that resolves no second-order model (reasons printed to ``log``, stdout by default).
    """
    log = log or sys.stdout
    if order < 1:
        raise SpecError(f"--order: must be >= 1 (got {order})")
    ident = identify_plant(load_plant_data(csv_path, order), order, options)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "identified.json", ident.to_dict())
    (out / "plant.toml").write_text(plant_toml(ident))
    src = Path(csv_path).name
    mdk = ident.mdk
    print(f"{src}: ARX order {ident.arx.order} of <= {order} ({ident.estimator}; {ident.d2c}), "
          f"one-step R^2 = {ident.arx.r2:.6g}; "
          f"m = {mdk['m']:.4g}, d = {mdk['d']:.4g}, k = {mdk['k']:.4g}; simulation R^2 = {ident.sim_r2:.4g}, "
          f"frequency-response error {ident.fr_error:.3g} over {ident.band[0]:.3g}..{ident.band[1]:.3g} rad/s",
          file=log)
    oe = ident.oe
    if oe is not None and oe.mdk is not None:
        ci = ", ".join(f"{k} = {v:.5g} +- {2 * oe.stderr[k]:.2g}" for k, v in oe.mdk.items())
        h = oe.holdout.get("r2")
        print(f"{src}: output error of (1): {ci} (2 SE); held-out R^2 = "
              f"{'n/a' if h is None else f'{h:.4g}'}, residual Ljung-Box p = {oe.residual['ljung_box_p']:.2g}",
              file=log)
    if ident.accepted:
        print(f"{src}: accepted", file=log)
    for why in ident.failed:
        print(f"{src}: NOT accepted: {why}", file=log)
    return verdict(ident.accepted)

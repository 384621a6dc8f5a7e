"""The ``cpgdesign verify GENDIR`` command: run :func:`cpgdesign.verification.run.verify`, write, print, exit status."""

from __future__ import annotations

import sys
from pathlib import Path

from cpgdesign.cli.status import ExitCode, verdict

__all__ = ["run_verify", "summary_line", "rig_lines"]


def _number(value) -> str:
    return "null" if value is None else f"{value:.3g}"


def summary_line(doc) -> str:
    """One line: the run, pass or FAIL, the status bits, the four contract metrics and, on failure, what failed.

    The status bits come first (:func:`~cpgdesign.verification.report.status_phrase`: FAULT,
    SATURATED, INPUT_REJECTED, then the others, each with its count of steps), as
    docs/commands.md states.

    Parameters
    ----------
    doc : VerifyDocument

    Returns
    -------
    str
    """
    from cpgdesign.verification.report import status_phrase

    if doc.proof is not None:
        from cpgdesign.verification.proof_verify import proof_line

        return proof_line(doc)
    line = (f"verify {doc.name} [{doc.target}, {doc.scenario}]: {'pass' if doc.passed else 'FAIL'}; "
            f"status: {status_phrase(doc.status_counts)}; max_rel_error {_number(doc.max_rel_error)}, "
            f"discretization_error {_number(doc.discretization_error)}, "
            f"tracking_error {_number(doc.tracking_error)}, effort_ratio {_number(doc.effort_ratio)}")
    return line if doc.passed else f"{line}; failed: {'; '.join(doc.failed)}"


def rig_lines(doc) -> list[str]:
    """The rig scenario's prediction and margin report, a few lines (none for another scenario).

    Parameters
    ----------
    doc : VerifyDocument

    Returns
    -------
    list of str
    """
    rig = doc.rig
    if not rig:
        return []
    p, c, paper = rig["prediction"], rig["crude_model"], rig["paper"]
    lines = [f"rig: human force amplitude {p['force_amplitude']:.3g} N m of {p['force_amplitude_without']:.3g} "
             f"({100 * p['reduction']:.0f} % reduction); crude model (23) {c['force_amplitude']:.3g} N m "
             f"({100 * c['reduction']:.0f} %); paper Fig. 11 about {paper['remaining_force_amplitude']:g} N m "
             f"({100 * paper['reduction_vs_fluid_load']:.0f} % of the fluid load, "
             f"{100 * paper['reduction_vs_damping_torque']:.0f} % of the damping torque)"]
    anchor = rig.get("anchor") or {}
    if anchor.get("largest_effect"):
        need = anchor.get("friction_for_paper_amplitude")
        lines.append(f"rig: the largest effect is {anchor['largest_effect']} "
                     f"({anchor['effect_changes'][anchor['largest_effect']]:+.3g} N m)"
                     + ("" if need is None else f"; about {need:.2g} N m of friction would leave the paper's "
                                                f"{paper['remaining_force_amplitude']:g} N m"))
    mult = rig["multiplier"]["multiplier"]
    lines.append(f"rig: largest Floquet multiplier (perturbation decay) {_number(mult)}")
    m = rig.get("margins")
    if m:
        d, b, e = m["delay"], m["actuator_bandwidth"], m["encoder_counts"]

        def bracket(x, unit):
            lo, hi = x["holds"], x["fails"]
            if lo is None:
                return f"fails already at {_number(hi)} {unit}"
            return f"{lo:.4g} {unit}" + (" (search end, still holds)" if hi is None else f" (fails at {hi:.4g})")

        lines.append(f"rig margins: longest delay {bracket(d, 'samples')}; lowest actuator bandwidth "
                     f"{bracket(b, 'Hz')}; coarsest encoder {bracket(e, 'counts/motor rev')}")
    return lines


def run_verify(gendir, out_dir, target: str = "host", scenario: str | None = None, design=None,
               rig=None) -> ExitCode:
    """Verify ``gendir``, write ``verify.json`` and ``verify.png`` into ``out_dir``, print the summary.

    Parameters
    ----------
    gendir : path
        Output of ``cpgdesign codegen``.
    out_dir : path
        Directory to write into (created if missing; the CLI passes its stage directory).
        The build cache is ``out_dir/build``.
    target : {"host", "qemu-cortex-m4", "fmu", "frama-c"}
    scenario : str, optional
        Default :data:`cpgdesign.verification.settings.DEFAULT_SCENARIO`.
    design : path, optional
        The design.json, if not next to ``gendir``.
    rig : path, optional
        A TOML file whose ``[rig]`` table overrides the ``rig`` scenario's defaults.

    Returns
    -------
    ExitCode
        ``OK`` when every pass condition holds, ``NOT_VERIFIED`` otherwise (``verify.json``
        ``failed`` says which).

    Raises
    ------
    SpecError
        Bad input (exit 2 at the command line).
    """
    from cpgdesign.verification.run import verify
    from cpgdesign.verification.settings import VerifySettings

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    settings = VerifySettings(target=target, scenario=scenario, build_dir=out / "build", rig=rig)
    vr = verify(gendir, settings, design=design)
    if vr.loop is not None:
        from cpgdesign.design.figures.common import save_figure
        from cpgdesign.verification.plots import DPI, verify_figure

        save_figure(verify_figure(vr), out / "verify.png", dpi=DPI)
    vr.document.write(out / vr.document.FILE)
    print(summary_line(vr.document), file=sys.stderr)
    for line in rig_lines(vr.document):
        print(line, file=sys.stderr)
    return verdict(vr.document.passed)

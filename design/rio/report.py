"""report.md of a 1-DOF RIO design (:func:`format_report`): the conditions with their values, what
failed and what would pass, the choices and why, the orbit and its multipliers, Theorem 1, the
person's gains the design tolerates, the human's power and the robust design.

:func:`format_report` is importable from :mod:`cpgdesign.design.rio.design` as well.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from cpgdesign.design.analysis.zeta import ZetaScan

if TYPE_CHECKING:
    from cpgdesign.design.rio.design import RIODesign

__all__ = ["format_report"]


def _fmt_bool(flag: bool) -> str:
    return "holds" if flag else "**FAILS**"


def format_report(des: RIODesign) -> str:
    """report.md: the conditions with their values, what failed, the choices and why, Theorem 1.

    Parameters
    ----------
    des : RIODesign
        The result of :func:`~cpgdesign.design.rio.design.design_rio`.

    Returns
    -------
    str
        The Markdown text, one section after the other.
    """
    lines = _problem_section(des) + _conditions_section(des)
    if des.hints:
        lines += ["## What would pass", ""] + [f"- {c}: {h['what_would_pass']}" for c, h in des.hints.items()] + [""]
    if des.choice is not None:
        lines += _choice_report(des.choice, des.choices)
    lines += _choices_section(des) + _orbit_section(des) + _limits_section(des) + _power_section(des)
    if des.robust is not None:
        lines += _robust_report(des.robust)
    return "\n".join(lines)


def _problem_section(des: RIODesign) -> list:
    """The title, the verdict and the problem: plant, target, human and the RIO's values."""
    s, v = des.spec, des.evaluation.values
    verdict = (f"**{'VERIFIED' if des.verified else 'NOT VERIFIED'}**"
               + ("" if des.verified else f": failed {', '.join(des.failed)}"))
    return [f"# RIO design `{s.name}`", "", verdict, "", "## Problem", "",
            f"- plant (1): m = {v['m']:g}, d = {v['d']:g}, k = {v['k']:g}",
            f"- target (2): z_d = {s.target.a:g} sin({s.target.omega:g} t)",
            f"- human (6): alpha = {v['alpha']:g}, beta = {v['beta']:g}",
            f"- RIO (7): delta = {v['delta']:g}, varpi = {v['varpi']:g}, mu = {des.mu:g}, h = {des.h:g}, "
            f"g = {des.g:.6g} (11a with the computed kappa)", ""]


def _conditions_section(des: RIODesign) -> list:
    """The table of the four conditions with their values, and whether averaging and Floquet agree."""
    ev, fl, orb = des.evaluation, des.floquet, des.orbit
    lines = ["## Conditions", "", "| condition | value | verdict |", "|---|---|---|"]
    wn = "undefined" if ev.omega_n is None else f"{ev.omega_n:.6g}"
    ratio17 = "undefined" if ev.ratio is None else f"{ev.ratio:.6g}"
    lines.append(f"| eq16: d_alpha > 0, k_beta > 0 | d_alpha = {ev.d_alpha:.6g}, k_beta = {ev.k_beta:.6g} "
                 f"| {_fmt_bool(des.conditions['eq16'])} |")
    lines.append(f"| eq17: 0 < (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2) < r | ratio = {ratio17}, r = {ev.r:.6g}, "
                 f"omega_n = {wn} | {_fmt_bool(des.conditions['eq17'])} |")
    interval = (f"Hurwitz interval {_interval_text(des.scan)}" if des.scan.interval is not None else
                "no Hurwitz interval around zeta = 0 (not Hurwitz there: (16)/(17)); checked at this zeta alone")
    lines.append(f"| routh: (27) Hurwitz at the design's zeta | zeta = {orb.zeta:.6g}, {interval} "
                 f"| {_fmt_bool(des.conditions['routh'])} |")
    margin = des.choices.get("floquet_margin", 0.0)
    lines.append(f"| floquet: floquet_max + tol < 1 - floquet_margin | floquet_max = {fl.floquet_max:.10g}, "
                 f"tol = {des.floquet_tol:.3g}, floquet_margin = {margin:g} | {_fmt_bool(des.conditions['floquet'])} |")
    averaged = bool(des.conditions["routh"])
    floquet_stable = bool(fl.floquet_max < 1)
    lines += ["", f"Routh at zeta = 0: {'Hurwitz' if ev.routh_ok else 'NOT Hurwitz'} "
              f"(Theorem 2: equivalent to (16) and (17)).",
              f"Averaging (Routh at the design's zeta: {'Hurwitz' if averaged else 'not Hurwitz'}) and Floquet "
              f"(largest multiplier {fl.floquet_max:.4g}: {'stable' if floquet_stable else 'unstable'}) "
              + ("agree." if averaged == floquet_stable else "DISAGREE (the averaging is an approximation: "
                 "Floquet is the certificate).")
              + ("" if des.verified or not floquet_stable else
                 " The loop is Floquet-stable at these values, but the design is NOT verified: "
                 + ", ".join(des.failed) + " fails, and Theorem 2's conditions are what certify the design "
                 "(see What would pass)."), ""]
    return lines


def _choices_section(des: RIODesign) -> list:
    """Each value the toolkit chose or took from the spec, and why."""
    return ["## Choices", "",
            *(f"- {k} = {des.choices[k]['value']:.6g} ({des.choices[k]['source']}): {des.choices[k]['why']}"
              + (f"; binding: {des.choices[k]['binding']}" if "binding" in des.choices[k] else "")
              for k in ("delta", "varpi") if k in des.choices),
            f"- mu = {des.mu:g} ({des.choices['mu']['source']}): {des.choices['mu']['why']}",
            f"- h = {des.h:g} ({des.choices['h']['source']}): {des.choices['h']['why']}",
            f"- Floquet condition: {des.choices['floquet_condition']}", ""]


def _orbit_section(des: RIODesign) -> list:
    """The orbit's kappa and zeta, the multipliers, the drift outside the loop and Theorem 1's error."""
    s, fl, orb = des.spec, des.floquet, des.orbit
    ratio, phase, err = des.damping
    return ["## Orbit and multipliers", "",
            f"- kappa = {orb.kappa:.8g}, zeta = 1 - mu kappa = {orb.zeta:.6g}, "
            + (f"epsilon = {des.epsilon:.6g}" if des.scan.interval is not None else
               "epsilon: none ((27) is not Hurwitz at zeta = 0, so there is no interval around it)"),
            "- closed-loop multipliers (14): " + ", ".join(f"{abs(z):.6g}" for z in fl.multipliers)
            + " (moduli)",
            "- forced multipliers of x_d in (10) alone: " + ", ".join(f"{abs(z):.6g}" for z in orb.forced_multipliers)
            + (" (x_d alone is unstable; reported, not a verification condition)"
               if orb.forced_floquet_max >= 1 else " (x_d alone is stable)"),
            _drift_line(orb.forced_floquet_max, 2 * math.pi / s.target.omega), "",
            "## Theorem 1: u_d against delta z_d'", "",
            f"First harmonic of the steady output u_d = 2 g psi(x_d) against delta z_d': amplitude ratio "
            f"{ratio:.6g}, phase {phase:+.4g} rad ({math.degrees(phase):+.3g} deg), relative error {err:.3g}.", ""]


def _limits_section(des: RIODesign) -> list:
    """The person's ``alpha`` and ``beta`` intervals the loop tolerates (none when not computed)."""
    hl, v = des.human_limits, des.evaluation.values
    if hl is None:
        return []
    return ["## The person's gains this design tolerates", "",
            f"With the plant and the other gain at the design's values, the loop stays Floquet-stable for "
            f"alpha in [{hl['alpha'][0]:.6g}, {hl['alpha'][1]:.6g}] and beta in [{hl['beta'][0]:.6g}, "
            f"{hl['beta'][1]:.6g}]" + (f" (search limit at: {hl['open_ends']})" if hl["open_ends"] else "")
            + f". The largest rate feedback a person may use: alpha = {hl['alpha_max']:.6g} (the design "
            f"assumes {v['alpha']:g}). `cpgdesign rio robust` checks a whole box of people.", ""]


def _power_section(des: RIODesign) -> list:
    """The human's mean power on the design orbit with and without the RIO, and over-compensation."""
    from cpgdesign.design.rio.design import human_power  # design.py re-exports this module's format_report

    s, orb = des.spec, des.orbit
    hp = human_power(orb, des.g, s.plant.m, s.plant.d, s.plant.k)
    lines = ["## The human's power on the design orbit", "",
             f"Mean power of the human's force along z = z_d: {hp['mean_without']:.6g} W without the RIO, "
             f"{hp['mean_with']:.6g} W with it"
             + ("" if hp["ratio"] is None else f" ({100 * hp['ratio']:.3g} % of it)") + ".", ""]
    if hp["over_compensation"]:
        lines += ["**Over-compensation**: the mean human power with the RIO is negative, so the robot does net "
                  "work on the person's hand (delta exceeds the damping the person feels). Lower delta.", ""]
    return lines


def _drift_line(forced: float, period: float) -> str:
    """report.md: what the forced multiplier means for the controller run outside the closed loop."""
    if not (forced > 0 and math.isfinite(forced)) or abs(math.log(forced)) < 1e-12:
        return "- the controller driven by z alone (before switch-on, on a bench): marginal"
    n = 1.0 / abs(math.log(forced))
    if forced > 1:
        return (f"- driven by z_d alone (before switch-on, on a bench) the RIO leaves x_d: a deviation grows e-fold "
                f"every {n:.3g} periods ({n * period:.3g} s) until the sigmoid saturates; its state stays inside the "
                "generated C's proven bound, and the firmware initialises it at switch-on")
    return (f"- driven by z_d alone (before switch-on, on a bench) the RIO converges to x_d: a deviation decays "
            f"e-fold every {n:.3g} periods ({n * period:.3g} s)")


def _choice_report(ch: dict, choices: dict) -> list:
    """report.md: how the toolkit chose delta and varpi (design.json ``choice``)."""
    out = ["## How delta and varpi were chosen", "",
           f"Chosen: delta = {ch['delta']:.6g}, varpi = {ch['varpi']:.6g} "
           f"({'forced-stable' if ch['forced_stable'] else 'forced-unstable'}); binding constraint: {ch['binding']}; "
           f"floquet_margin {ch['floquet_margin']:g}. Search {ch['timings']['search']:.1f} s, design "
           f"{ch['timings']['design']:.1f} s ({ch['timings']['tried']} candidate(s) designed). Trade-off: "
           "[choice.png](choice.png).", "", f"Method: {ch['method']}.", "",
           "| varpi | bound on delta | largest feasible delta | its floquet_max | forced-stable delta | what stops a larger delta |",
           "|---|---|---|---|---|---|"]

    def num(v, f=".4g"):
        return "-" if v is None else format(v, f)

    for c in ch["candidates"]:
        out.append(f"| {c['varpi']:.4g} | {num(c.get('delta_bound'))} ({c.get('bound', '-')}) | {num(c.get('delta'))} | "
                   f"{num(c.get('floquet_max'), '.3g')} | {num(c.get('delta_forced_stable'))} | {c['reason']} |")
    return out + [""]


def _robust_report(rd: dict) -> list:
    """report.md's section on the robust design (design.json ``robust_design``)."""
    st = rd["set"]
    parts = [f"{k} in [{a:g}, {b:g}]" for k, (a, b) in st["box"].items()]
    if st["subjects"]:
        parts.append(f"{len(st['subjects'])} listed subjects")
    lines = ["## Robust design over the [uncertainty] set", "",
             f"**{'CERTIFIED over the whole set' if rd['certified'] else 'NOT certified over the set'}**: "
             + "; ".join(parts) + ".", ""]
    ch = rd["chosen"]
    if ch is not None:
        lines.append(f"Chosen: delta = {ch['delta']:.6g}, varpi = {ch['varpi']:g}, mu = {ch['mu']:g}, h = {ch['h']:g} "
                     "(the largest delta that held).")
    else:
        lines.append("No candidate held over the set; the design shown is the least unstable candidate.")
    bc = rd["box_certificate"]
    if bc is not None:
        w = bc["worst"]
        lines.append(f"Box certificate: {'holds' if bc['certified'] else 'FAILS'}; worst floquet_max "
                     f"{w['floquet_max']} at " + ", ".join(f"{k} = {v:.6g}" for k, v in w["point"].items())
                     + f" ({bc['evaluated_points']} points); averaged Routh conditions "
                     + ("proved by interval arithmetic" if bc["routh"].get("proved") else "not proved") + ".")
    for sub in rd["subjects"]:
        fm = sub["floquet_max"]
        lines.append(f"- subject {sub['name']}: floquet_max {'not finite' if fm is None else format(fm, '.6g')} "
                     f"({'stable' if sub['stable'] else 'NOT stable'})")
    p = rd["power"]
    if p["min_ratio"] is not None:
        lines.append(f"Human power with / without the RIO, smallest over the set: {p['min_ratio']:.4g}"
                     + ("" if p["bound"] is None else f" (bound {p['bound']:g})")
                     + ("; OVER-COMPENSATION for some member" if p["over_compensation"] else "") + ".")
    lines += ["", f"Method: {rd['method']}", "", "| varpi | delta | stage | mu | h | worst floquet_max | "
              "power ratio | passed | reason |", "|---|---|---|---|---|---|---|---|---|"]

    def fmt(v, spec=".4g"):
        return "" if v is None else format(v, spec)

    for c in sorted(rd["candidates"], key=lambda c: (c["varpi"], c["delta"])):
        lines.append(f"| {c['varpi']:g} | {c['delta']:.5g} | {c['stage']} | {fmt(c['mu'], 'g')} | {fmt(c['h'], 'g')} | "
                     f"{fmt(c['worst_floquet_max'])} | {fmt(c['min_power_ratio'])} | "
                     f"{'yes' if c['passed'] else 'no'} | {c['reason']} |")
    lines += ["", "The trade-off (delta against the worst floquet_max over the set): `robust_design.png`."
              + (" The box certificate of the chosen design: `robust.json`, `robust.png`." if bc is not None else ""),
              ""]
    return lines


def _interval_text(scan: ZetaScan) -> str:
    if scan.interval is None:
        return "none"
    return f"({scan.interval[0]:.4g}, {scan.interval[1]:.4g})"


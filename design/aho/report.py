"""The records ``aho simulate`` adds to ``summary.json``: the choices, the 1 % entrainment check and the basin.

No printing here (the command line prints): :func:`run_record` and :func:`failed_summary`
return the ``summary.json`` keys, :func:`choice_lines` the lines that say what was chosen.
"""

from __future__ import annotations

import numpy as np

from cpgdesign.design.aho.basin import CRITERION, CRITERION_TEXT, basin_estimate, entrainment_errors
from cpgdesign.design.aho.choose import AHOChoice, default_horizon
from cpgdesign.design.aho.design import CERTIFICATE_SCOPE
from cpgdesign.design.aho.simulate import ENTRAINED, MIRROR, SimResult, SimSummary, controller_from_spec
from cpgdesign.design.errors import NumericalError

__all__ = ["INTEGRATION_FAILED", "run_record", "failed_summary", "choice_lines", "basin_record"]

#: ``outcome`` of a run whose integration failed (CVODES error, non-finite state).
INTEGRATION_FAILED = "integration failed"


def basin_record(spec, choice: AHOChoice) -> dict | None:
    """``summary.json`` ``basin`` (entrainment mode; None in oscillator mode), with its one-line ``line``."""
    if spec.aho.mode != "entrainment":
        return None
    p = spec.plant
    try:
        est = basin_estimate(controller_from_spec(spec), p.M, p.D, p.K, default_horizon(choice))
    except NumericalError as exc:
        return {"grid": None, "fraction": None, "criterion": CRITERION_TEXT, "line": f"basin: not estimated ({exc})"}
    return {**est.to_dict(), "line": est.line()}


def _entrainment(res: SimResult, summ: SimSummary) -> dict | None:
    truth = res.segments[-1].truth if res.segments else None
    if res.mode == "hebbian" or truth is None:
        return None
    final = np.array([summ.final_estimates[k] for k in res.estimate_names])
    key = "z_modal" if res.z_modal is not None else "x1"
    amp = summ.amplitude.get(key)
    errors = entrainment_errors(final, truth, None if amp is None else amp / res.amplitude)
    ok = summ.outcome in (ENTRAINED, MIRROR) and errors["max"] <= CRITERION
    return {"within_1_percent": bool(ok), "errors": errors,
            "criterion": "final | |y1| - omega |, the other estimates and the amplitude of the last cycles, each "
                         "within 1 % of its scale"}


def run_record(spec, choice: AHOChoice, res: SimResult, summ: SimSummary) -> dict:
    """``choices``, ``entrainment`` (the 1 % check of this run), ``basin`` and ``certificate_scope``."""
    return {"choices": choice.choices, "entrainment": _entrainment(res, summ), "basin": basin_record(spec, choice),
            "certificate_scope": CERTIFICATE_SCOPE}


def failed_summary(spec, choice: AHOChoice, message: str) -> dict:
    """The ``summary.json`` of a run whose integration failed: outcome :data:`INTEGRATION_FAILED`, values None."""
    return {"mode": spec.aho.mode, "converged": False, "outcome": INTEGRATION_FAILED, "final_estimates": None,
            "true_values": None, "settling_time": None, "amplitude": None, "frequency": None, "segments": [],
            "diagnosis": {"failed": [{"condition": "integration", "message": message}], "reason": message},
            "choices": choice.choices, "entrainment": None, "basin": basin_record(spec, choice),
            "certificate_scope": CERTIFICATE_SCOPE}


def choice_lines(choice: AHOChoice) -> list[str]:
    """``chosen: name = value (why)`` for each picked value; empty when the spec gave everything."""
    return [f"chosen: {k} = {v['value']:.6g} ({v['why']})" for k, v in choice.choices.items()
            if v["source"] == "picked"]

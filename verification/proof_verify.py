"""``cpgdesign verify GENDIR --target frama-c``: the proof of :mod:`cpgdesign.verification.proof` as a verification run.

The generated C, its sha256 and header checked against the manifest as in every run, is analysed
twice by Frama-C's EVA with the harness of :func:`~cpgdesign.verification.proof.render_harness`
(the three functions with null pointers, ``<name>_init``, then :data:`~cpgdesign.verification.proof.STEPS`
steps, each after nothing, ``<name>_engage`` or ``<name>_init``, and after each the assertion
``output_bounded``: ``-U_MAX <= u[i] <= U_MAX``; EVA also checks the header's ACSL contracts at every call):

- ``finite``: every input any value of the real type in [-1e30, 1e30]. An alarm is an operation that
  could overflow to infinity, give NaN, divide by zero or any other runtime error EVA checks.
- ``nonfinite``: every input also NaN or either infinity (``-warn-special-float none``, so that those
  values flow through the step). The output must stay bounded all the same.

The run passes when both analyses finish with no alarm, the assertion valid and no other property
left unproved (:attr:`~cpgdesign.verification.proof.ProofResult.proved`). ``verify.json``'s
``proof`` holds both results (:meth:`~cpgdesign.verification.proof.ProofResult.to_json`: the
alarms, the properties by status, the assumptions, Frama-C's version and command line). Nothing is
simulated, so the four contract metrics are null and ``status_counts`` is absent.
"""

from __future__ import annotations

from cpgdesign.design.documents import VerifyDocument
from cpgdesign.design.errors import SpecError

from . import proof
from .build import read_manifest
from .settings import DEFAULT_SCENARIO, PROOF_TARGET
from .trust import check_generated
from .trust_envelope import check_records

__all__ = ["verify_proof", "PROOF_SCENARIO", "INPUT_MODELS", "proof_failures"]

#: The scenario name a proof run records: every input sequence, not one scenario.
PROOF_SCENARIO = "any_input"
#: The two analyses of a run: the input model's name -> ``nonfinite`` of :func:`~cpgdesign.verification.proof.prove`.
INPUT_MODELS = {"finite": False, "nonfinite": True}
_INPUTS = {"finite": "finite inputs", "nonfinite": "NaN and infinite inputs"}


def proof_failures(results: dict) -> list[str]:
    """What keeps each analysis of ``results`` (input model -> ProofResult) from being a proof, one entry each."""
    failed = []
    for model, r in results.items():
        where = f"proof ({_INPUTS[model]})"
        if r.reason:
            failed.append(f"{where}: {r.reason}")
            continue
        if r.alarms:
            kinds = sorted({a.kind for a in r.alarms})
            failed.append(f"{where}: {len(r.alarms)} alarm{'s' if len(r.alarms) != 1 else ''} ({', '.join(kinds)})")
        if r.assertion != "valid":
            failed.append(f"{where}: {proof.ASSERTION} {r.assertion}")
        rest = [p for p in r.unproved if p.kind != "user assertion"]  # the assertion is named above
        if rest:
            failed.append(f"{where}: {len(rest)} other propert{'ies' if len(rest) != 1 else 'y'} not proved")
    return failed


def verify_proof(gendir, settings, steps: int = proof.STEPS):
    """The ``frama-c`` target of :func:`~cpgdesign.verification.run.verify` (module notes).

    Parameters
    ----------
    gendir : path
        Output of ``cpgdesign codegen``.
    settings : VerifySettings
        Its ``target`` is :data:`~cpgdesign.verification.settings.PROOF_TARGET`; the scenario must be
        the default (a proof covers every input sequence).
    steps : int
        Steps of the harness after ``<name>_init``.

    Returns
    -------
    VerifyResult
        ``document`` only (nothing ran in closed loop).

    Raises
    ------
    SpecError
        Another scenario asked for, GENDIR not a checked generated directory, or no ``frama-c`` on ``PATH``
        (Debian ``frama-c-base``).
    """
    from .run import VerifyResult

    if settings.scenario != DEFAULT_SCENARIO:
        raise SpecError(f"--scenario: the {PROOF_TARGET} target analyses every input sequence, not a scenario "
                        f"(got {settings.scenario!r})")
    m = read_manifest(gendir)
    check_records(m, check_generated(m))
    if proof.frama_c() is None:
        raise SpecError(f"--target {PROOF_TARGET}: frama-c not found (install the Debian package frama-c-base; "
                        "tools/setup.sh does)")
    results = {model: proof.prove(m.gendir, steps=steps, nonfinite=nonfinite)
               for model, nonfinite in INPUT_MODELS.items()}
    failed = proof_failures(results)
    doc = {"pass": not failed, "target": PROOF_TARGET, "scenario": PROOF_SCENARIO, "max_rel_error": None,
           "discretization_error": None, "tracking_error": None, "effort_ratio": None, "name": m.name,
           "controller": m.controller, "real": m.real, "dt": m.dt, "samples": int(steps),
           "scenario_description": (f"Frama-C EVA (-eva-precision 2) on the generated C: {m.name}_init, then "
                                    f"{int(steps)} steps with every input any {m.real} ({_INPUTS['finite']}) and "
                                    f"again with NaN and both infinities; after each step -U_MAX <= u <= U_MAX"),
           "scenario_source": "issue 22 (proof of the shipped C); docs/c_api.md, section Proof",
           "proof": {"steps": int(steps), **{model: r.to_json() for model, r in results.items()}},
           "timings_s": {f"proof_{model}": r.wall_time for model, r in results.items()}, "failed": failed}
    return VerifyResult(document=VerifyDocument.parse(doc, VerifyDocument.FILE))


def proof_line(doc) -> str:
    """The one-line summary of a proof run's ``verify.json`` (``cpgdesign verify``'s stderr)."""
    parts = []
    for model in INPUT_MODELS:
        r = (doc.proof or {}).get(model) or {}
        what = r.get("reason") or (f"{r.get('alarm_count')} alarms, {proof.ASSERTION} {r.get('assertion')}")
        parts.append(f"{_INPUTS[model]}: {what}")
    line = f"verify {doc.name} [{doc.target}, {doc.scenario}]: {'pass' if doc.passed else 'FAIL'}; {'; '.join(parts)}"
    return line if doc.passed else f"{line}; failed: {'; '.join(doc.failed)}"

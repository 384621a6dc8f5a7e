"""Re-certification of an AHO design (``controller = "aho"``, Lemma 1): :func:`certify`.

:func:`~cpgdesign.design.aho.design.design_aho` (without the gain sweep) on the spec
the document states (``params`` and ``plant``, or the oscillator's input): the
controller, the Lemma 1 split, ``B`` of (3.8) and its Hurwitz test, the ``A1``
multipliers and the orbital Floquet multipliers with the bound on their CVODES error
(:func:`~cpgdesign.design.aho.lemma.floquet_bound`; ``floquet_tolerance`` and its method must
be the recomputed ones when the document records them); the recorded modal
transform ``modal.t_in``, ``t_out`` (what the C multiplies by), ``omega``, ``d``,
``delta`` must be the recomputed ones.
"""

from __future__ import annotations

import json
from collections import OrderedDict

import numpy as np

from cpgdesign.design.documents.precision import BOUND_RTOL
from cpgdesign.design.errors import NumericalError, SpecError

from .base import Certificate, Recorder, claim, tolerance_checks

__all__ = ["certify"]


def _aho_data(doc, label: str) -> dict:
    """The spec ``aho design`` would have read, as its TOML tables: ``[aho]`` and ``[plant]`` or ``[input]``."""
    par = doc.params
    aho = {"mode": doc.mode, "mu": par.mu, "gamma": par.gamma, "eta": par.eta, "kappa": par.kappa}
    if par.amplitude is not None:
        aho["amplitude"] = par.amplitude
    if par.zeta is not None:
        aho["zeta"] = par.zeta
    data = {"name": doc.name, "aho": aho}
    if doc.mode == "entrainment":
        if doc.plant is None:
            raise SpecError(f"{label}: plant: missing, so the certificate cannot be recomputed (a design.json "
                            "written before the plant was recorded: run 'aho design' again)")
        plant = {k: getattr(doc.plant, k) for k in ("M", "D", "K")}
        if doc.plant.mode_shape is not None:
            plant["mode_shape"] = doc.plant.mode_shape
        data["plant"] = plant
    else:
        inp = par.input or {}
        data["input"] = {k: inp[k] for k in ("amplitude", "omega", "phase") if k in inp}
    return data


#: The last recomputed designs by the tables of their spec (:func:`_recomputed`), at most :data:`_KEPT`.
_DESIGNS: OrderedDict = OrderedDict()
_KEPT = 4


def _recomputed(doc, label: str):
    """``design_aho`` (without the gain sweep) of the spec the document states.

    The computation is deterministic and reads nothing but the spec's tables (the file's name only
    in the messages of a spec that is refused, which is never kept), so the same tables, to the
    bit (every number written as its ``repr``), give the same design: the last :data:`_KEPT` are kept and
    shared, read only (the same design.json, or edits of keys the spec does not take,
    certified again in one process).
    """
    from cpgdesign.design.aho.design import design_aho
    from cpgdesign.design.spec.parse import parse_spec

    data = _aho_data(doc, label)
    try:
        key = json.dumps(data, sort_keys=True, allow_nan=False)  # every float to the bit (its repr)
    except (TypeError, ValueError):  # not plain JSON numbers: computed, never kept
        return design_aho(parse_spec(data, source=label), sweep=False)
    if key not in _DESIGNS:
        _DESIGNS[key] = design_aho(parse_spec(data, source=label), sweep=False)
        while len(_DESIGNS) > _KEPT:
            _DESIGNS.popitem(last=False)
    _DESIGNS.move_to_end(key)
    return _DESIGNS[key]


def certify(doc, label: str) -> Certificate:
    """The certificate of an AHO design (module notes)."""
    from cpgdesign.design.aho.lemma import TRIVIAL_TOL

    rec = Recorder()
    conds = dict(doc.conditions)
    try:
        with rec.timed("lemma1_floquet"):
            des = _recomputed(doc, label)  # Lemma 1 and the multipliers, without the gain sweep
    except (NumericalError, SpecError) as exc:
        why = str(exc).splitlines()[0]
        rec.condition("orbit", False, conds.get("orbit"), f"not recomputable: {why}")
        claim(rec, doc, ["orbit"])
        return Certificate("aho", label, dict(rec.conditions), tuple(rec.checks), rec.timings)
    sp, lm, fl, got = des.split, des.lemma, des.floquet, des.conditions
    why = {
        "orbit": f"orbit residual {sp.orbit_residual:.3g}, periodicity residual {des.periodicity_residual:.3g}",
        "a1_stable": (f"largest |A1 multiplier| {float(np.max(np.abs(lm.A1_multipliers))):.6g} plus its error bound "
                      f"tol = {des.a1_tol:.3g} against 1"),
        "b_hurwitz": f"largest Re eig B = {float(np.max(np.real(lm.B_eigenvalues))):.6g}",
        "floquet": f"floquet_max = {fl.floquet_max:.10g} plus its error bound tol = {des.floquet_tol:.3g} against 1",
        "trivial_multiplier": (f"|trivial multiplier - 1| = {fl.trivial_defect:.3g} (tolerance {TRIVIAL_TOL:g})"
                               if fl.trivial_defect is not None else ""),
    }
    for key, holds in got.items():
        rec.condition(key, holds, conds.get(key), why.get(key, ""))
    for key in conds:
        if key not in got:
            rec.claim(f"conditions.{key}", False, conds[key], None,
                      f"conditions.{key}: not a condition of this design (the recomputed ones: {', '.join(got)})")
    rec.value("averaged_matrix", doc.averaged_matrix, lm.B)
    rec.value("floquet_max", doc.floquet_max, fl.floquet_max)
    if des.floquet_bound is not None:
        recorded = {"floquet_tolerance_method": doc.floquet_tolerance_method}
        if doc.floquet_tolerance is not None or doc.floquet_tolerance_method is not None:
            recorded["floquet_tolerance"] = doc.floquet_tolerance  # an old file has neither
        tolerance_checks(rec, recorded, des.floquet_bound)
    if des.a1_bound is not None and isinstance(doc.lemma1, dict) and "A1_tolerance" in doc.lemma1:
        rec.value("lemma1.A1_tolerance", doc.lemma1["A1_tolerance"], des.a1_bound.bound,
                  "the recomputed error bound of the largest |A1 multiplier| is", rtol=BOUND_RTOL)
    if des.controller is not None and doc.modal is not None:
        c, tgt = des.controller, des.target
        rec.value("modal.t_in", doc.modal.t_in, c.t_in)
        rec.value("modal.t_out", doc.modal.t_out, c.t_out)
        rec.value("modal.omega", doc.modal.omega, tgt.omega)
        rec.value("modal.d", doc.modal.d, tgt.d)
        rec.value("modal.delta", doc.modal.delta, np.asarray(tgt.delta, float))
    claim(rec, doc, [k for k, v in rec.conditions.items() if not v])
    return Certificate("aho", label, dict(rec.conditions), tuple(rec.checks), rec.timings)

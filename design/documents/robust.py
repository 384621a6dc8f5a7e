"""``robust.json``: for which humans and loads a designed RIO loop stays stable (``cpgdesign rio robust``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from cpgdesign.design.documents.base import Document, Record, key
from cpgdesign.design.documents.design import NAME_SCHEMA
from cpgdesign.design.documents.precision import EXACT, by_key

__all__ = ["RobustDocument", "WorstPoint"]

_RANGE = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}


@dataclass(frozen=True, kw_only=True)
class WorstPoint(Record):
    """The evaluated point closest to losing stability."""

    point: dict[str, float] = key("boxed parameter -> value", precision=EXACT)
    floquet_max: float | None = key("largest |multiplier| there (null: not finite)", write_null=True, optional=True)


@dataclass(frozen=True, kw_only=True)
class RobustDocument(Document):
    """robust.json of ``cpgdesign rio robust DESIGN.json --box ...``."""

    FILE: ClassVar[str] = "robust.json"
    TITLE: ClassVar[str] = "robust.json"
    DESCRIPTION: ClassVar[str] = ("Written by cpgdesign rio robust: closed-loop stability of a designed RIO over a "
                                  "box of human gains and plant parameters.")

    name: str = key("the design's name", **NAME_SCHEMA)
    schema_version: int = key("robust.json schema version", const=1, default=1)
    certified: bool = key("the whole box: every evaluated point Floquet-stable with the design's tolerance and the "
                          "averaged Routh conditions proved (or, with omega boxed, holding on the grid)")
    method: str = key("what was checked and how; which part is a proof and which a refined grid")
    worst: WorstPoint = key("the worst evaluated point")
    intervals: dict[str, list[float]] = key("per boxed parameter, the others at the design's values: the interval "
                                            "around the design's value on which floquet_max < 1 (bisection to 1e-4 "
                                            "relative)", additionalProperties=_RANGE)
    open_ends: dict[str, list[str]] = key("interval ends that are the search limit, not a stability boundary "
                                          "(\"low\", \"high\")")
    box: dict[str, list[float]] = key("the box: name -> [lo, hi]", additionalProperties=_RANGE, precision=EXACT)
    design_point: dict[str, float] = key("the design's alpha, beta, m, d, k, omega", precision=EXACT)
    floquet_tolerance: float = key("tolerance of the Floquet condition (the design's)", minimum=0, precision=EXACT)
    grid_points: int = key("points of the regular grid", minimum=1)
    evaluated_points: int = key("points evaluated in all (grid, refinement, boundary bisection)", minimum=1)
    boundary_points: int = key("stability-boundary crossings located between grid neighbours", minimum=0)
    routh: dict = key("the averaged Routh conditions: proved, counterexample, boxes (sub-boxes of the interval "
                      "proof), undecided, grid_ok (omega boxed)")
    timings: dict[str, float] = key("seconds per stage")
    subjects: list[dict] | None = key("listed subjects (--subjects): name, point, floquet_max, stable, inside (the "
                                      "box); reported, not part of certified", optional=True,
                                      precision=by_key(point=EXACT))

"""The spec (TOML) a user writes: parsing and validation into :class:`Spec`, and the bundled examples.
"""

from cpgdesign.design.spec.parse import (
    Plant,
    Target,
    Human,
    RIOParams,
    AHOParams,
    InputSignal,
    Simulation,
    ScheduleEntry,
    Spec,
    Uncertainty,
    UNCERTAIN_NAMES,
    load_spec,
    parse_spec,
    NAME_PATTERN,
)

__all__ = [
    "Plant",
    "Target",
    "Human",
    "RIOParams",
    "AHOParams",
    "InputSignal",
    "Simulation",
    "ScheduleEntry",
    "Spec",
    "Uncertainty",
    "UNCERTAIN_NAMES",
    "load_spec",
    "parse_spec",
    "NAME_PATTERN",
]

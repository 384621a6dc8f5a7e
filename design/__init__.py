"""Design layer of cpgdesign: specs, CasADi models, averaging, Routh, orbits, Floquet.

Data flows one way: spec (TOML) -> design -> design.json -> codegen -> verification.
This package imports nothing from :mod:`cpgdesign.codegen` or
:mod:`cpgdesign.verification`.
"""

from .errors import NumericalError, SpecError
from .spec import Spec, load_spec, parse_spec

__all__ = ["SpecError", "NumericalError", "Spec", "load_spec", "parse_spec"]

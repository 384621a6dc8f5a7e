"""Design layer of cpgdesign: specs, CasADi models, averaging, Routh, orbits, Floquet.

Data flows one way: spec (TOML) -> design -> design.json -> codegen -> verification.
This package imports nothing from :mod:`cpgdesign.codegen` or
:mod:`cpgdesign.verification`.
"""

from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.spec.parse import Spec, load_spec, parse_spec

__all__ = ["SpecError", "NumericalError", "Spec", "load_spec", "parse_spec"]

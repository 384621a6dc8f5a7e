"""Design layer of cpgdesign: specs, CasADi models, averaging, Routh, orbits, Floquet, identification.

Data flows one way: spec (TOML) -> design -> design.json -> codegen -> verification.
This package imports nothing from :mod:`cpgdesign.codegen`, :mod:`cpgdesign.verification`
or :mod:`cpgdesign.cli`.  Subpackages, in the order of the flow: :mod:`.spec`,
:mod:`.models`, :mod:`.analysis`, :mod:`.rio`, :mod:`.aho`, :mod:`.identify`; plotting in
:mod:`.figures`; the hand-off documents in :mod:`.documents`; the certificate recomputed from a
design.json in :mod:`.certify`.  :mod:`.kinds` declares each controller kind once (the registry
the other layers ask instead of comparing ``controller`` with a kind's name).
"""

from cpgdesign.design.documents import load_design
from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.spec.parse import Spec, load_spec, parse_spec

__all__ = ["SpecError", "NumericalError", "Spec", "load_spec", "parse_spec", "load_design"]

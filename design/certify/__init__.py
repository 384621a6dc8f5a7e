"""Re-certification of a ``design.json`` from its own parameters (:func:`recertify`), one module per controller kind."""

from cpgdesign.design.certify.base import VALUE_ATOL, VALUE_RTOL, Certificate, Check, recertify
from cpgdesign.design.certify.rio_modal import MODAL_BASIS_TOL

__all__ = ["Check", "Certificate", "recertify", "VALUE_RTOL", "VALUE_ATOL", "MODAL_BASIS_TOL"]

"""C code generation from a verified design (see ROADMAP: not implemented yet).

This package will turn a :class:`cpgdesign.design.DesignResult` into C99 sources
from the Jinja2 templates in :mod:`cpgdesign.templates`.  It imports from
:mod:`cpgdesign.design` only.
"""

"""Jinja2 templates for generated C (package data; loaded by :mod:`cpgdesign.codegen`)."""

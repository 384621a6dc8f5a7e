"""The front door for Python users: design -> C -> verification in three calls (:mod:`.front`, docs/python.md).

``design(spec)`` -> :class:`DesignResult` (``.report()``, ``.plot(dir)``, ``.write(dir)``,
``.codegen(dir, ...)``) -> :class:`Generated` (``.nlsys()``, ``.verify(scenario)``); a GENDIR
already written: :func:`load_generated`.  This package imports the three layers and is
imported by the command line only.
"""

from .front import DesignResult, Generated, controller_kind, design, load_generated, write_design_figures

__all__ = ["design", "DesignResult", "Generated", "load_generated", "controller_kind", "write_design_figures"]

"""C code generation from a verified design.

A design (``design.json`` of ``rio design`` / ``aho design``) plus
:class:`CodegenSettings` -> one ``.h`` and one ``.c`` per controller with the API of
docs/c_api.md, a ``Makefile``, a copy of ``design.json`` and ``manifest.json``, from the Jinja2 templates of
:mod:`cpgdesign.templates`.  The math is the design's CasADi controller discretised
by :func:`discrete_controller` (RK4, input held), emitted as straight-line C by
:mod:`cpgdesign.codegen.emit`.  This package imports from :mod:`cpgdesign.design` only.

Modules: :mod:`.settings` (options and the sample-time rule), :mod:`.controllers`
(design.json -> continuous-time controller, initial state, default output limit),
:mod:`.discrete` (the discrete-time reference), :mod:`.emit` (SX -> C),
:mod:`.generate` (file contents), :mod:`.loaded` (a GENDIR back in Python: :func:`load_generated`), :mod:`.targets` (the host and Cortex-M4F targets: compilers,
flags, harness templates, Debian packages), :mod:`.regenerate` (the checked-in ``generated/``
tree).  The ``cpgdesign codegen`` command is :mod:`cpgdesign.cli.commands.codegen`.
"""

from .controllers import ContinuousController, continuous_controller
from .discrete import STATUS_BITS, DiscreteController, discrete_controller
from .generate import generate
from .loaded import GeneratedController, load_generated
from .settings import CodegenSettings
from .targets import CORTEX_M4F, HOST, TARGETS, Target

__all__ = [
    "CodegenSettings",
    "ContinuousController",
    "continuous_controller",
    "DiscreteController",
    "discrete_controller",
    "STATUS_BITS",
    "generate",
    "load_generated",
    "GeneratedController",
    "Target",
    "HOST",
    "CORTEX_M4F",
    "TARGETS",
]

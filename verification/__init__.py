"""Verification of generated controllers against the design.

:func:`verify` builds the generated C (:mod:`.build`: host shared library, an ASan/UBSan
harness, a Cortex-M4F ELF for QEMU's ``mps2-an386``), drives it (:mod:`.drivers`:
ctypes, the sanitizer harness, QEMU with semihosting), closes the loop with the design's
plant and human models in a scenario (:mod:`.cosim`; the scenarios' registry
:mod:`.scenarios`, with :mod:`.scenarios_rio`, :mod:`.scenarios_aho`, :mod:`.signals`),
compares it with the toolkit's discrete-time controller and the continuous-time design
(:mod:`.metrics`, :mod:`.references`) under the limits of :mod:`.settings`, and returns
``verify.json`` as a document (:mod:`.report`) with the arrays :mod:`.plots` draws
``verify.png`` from (:mod:`.run`).  This package writes no file but the build cache and
prints nothing; the ``cpgdesign verify`` command is :mod:`cpgdesign.cli.commands.verify`.
It imports from :mod:`cpgdesign.design` and :mod:`cpgdesign.codegen` only.
"""

from .build import BuildError, Manifest, read_manifest
from .drivers import HostController, QemuController, SanitizedHarness
from .run import VerifyResult, verify
from .scenarios import SCENARIOS, build_scenario, paper_fig2_design
from .settings import VerifySettings

__all__ = [
    "BuildError",
    "Manifest",
    "read_manifest",
    "verify",
    "VerifySettings",
    "VerifyResult",
    "HostController",
    "QemuController",
    "SanitizedHarness",
    "SCENARIOS",
    "build_scenario",
    "paper_fig2_design",
]

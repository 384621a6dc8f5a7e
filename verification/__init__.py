"""Verification of generated controllers against the design.

``cpgdesign verify GENDIR`` builds the generated C (:mod:`.build`: host shared library,
an ASan/UBSan harness, a Cortex-M4F ELF for QEMU's ``mps2-an386``), drives it
(:mod:`.drivers`: ctypes, the sanitizer harness, QEMU with semihosting), closes the loop
with the design's plant and human models in a scenario of the seeds (:mod:`.cosim`,
:mod:`.scenarios`), compares it with the toolkit's discrete-time controller and the
continuous-time design, and reports (:mod:`.commands`: ``verify.json``, ``verify.png``).
This package imports from :mod:`cpgdesign.design` and :mod:`cpgdesign.codegen` only.
"""

from .build import BuildError, Manifest, read_manifest
from .commands import run_verify, verify
from .drivers import HostController, QemuController, SanitizedHarness
from .scenarios import SCENARIOS, build_scenario, paper_fig2_design

__all__ = [
    "BuildError",
    "Manifest",
    "read_manifest",
    "run_verify",
    "verify",
    "HostController",
    "QemuController",
    "SanitizedHarness",
    "SCENARIOS",
    "build_scenario",
    "paper_fig2_design",
]

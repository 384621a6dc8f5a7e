"""Codegen targets (:mod:`cpgdesign.codegen.targets`): their harness templates, flags and names.

Every harness template renders under ``StrictUndefined`` for both ``real`` types and the
rendered C compiles warning-free (``-Werror``) with the target's own strict flags: the
host harness with ``gcc``, the Cortex-M4F harness, startup and input sequence with
``arm-none-eabi-gcc``.  The built harnesses run: the sanitizer harness and the QEMU ELF
give the outputs of the ctypes library on the same inputs.  The generated ``Makefile``
and ``manifest.json`` carry the targets' flags, and the registry's names are the
``--target`` names verification and the command line accept.
"""

from __future__ import annotations

import argparse
import importlib
import shutil
import subprocess
from importlib import resources
from pathlib import Path

import jinja2
import numpy as np
import pytest

from cpgdesign.codegen.regenerate import EXAMPLES, GENERATED
from cpgdesign.codegen.targets import CORTEX_M4F, HOST, TARGETS, CrossTarget, HostTarget
from cpgdesign.design.documents import ManifestDocument
from cpgdesign.design.errors import SpecError
from cpgdesign.verification import build
from cpgdesign.verification.drivers import HostController, QemuController, SanitizedHarness

REALS = ("double", "float")
#: A controller with nz = 2 (two DOF), so the per-sample indexing of the harnesses is exercised.
EXAMPLE = "two_dof_rayleigh"
needs_arm = pytest.mark.requires_tools("arm-none-eabi-gcc")
#: The module itself (the package's attribute ``cpgdesign.codegen.generate`` is the function).
generate_module = importlib.import_module("cpgdesign.codegen.generate")


def _manifest(real: str) -> build.Manifest:
    return build.read_manifest(GENERATED / EXAMPLE / real)


def _inputs(m: build.Manifest, n: int = 40) -> np.ndarray:
    """``n`` samples of a smooth two-tone input with one NaN (the non-finite literal of the M4 header).

    Its per-sample change (at most 0.0012) is within the envelope's jump limit (``dz_max`` of
    the manifest, 0.0045 and 0.003 for two_dof_rayleigh), so only the NaN is rejected.
    """
    t = np.arange(n)[:, None] * 0.005
    z = 0.1 * np.sin(t * (1.0 + np.arange(m.nz))) + 0.01 * np.cos(3.0 * t)
    z[n // 2, 0] = np.nan
    return z


def _rendered(target, real: str) -> dict[str, str]:
    """The target's harness files for the example, with the input-sequence header of a cross target."""
    m = _manifest(real)
    files = target.render_harness(m.name, m.real)
    if isinstance(target, CrossTarget):
        files[target.vectors.output] = build.vectors_header(m, _inputs(m), reinit=5)
    return files


def _build_tree(tmp_path: Path, target, real: str) -> Path:
    """A directory with the controller's sources and the rendered harness."""
    m = _manifest(real)
    d = tmp_path / f"{target.name}-{real}"
    d.mkdir()
    shutil.copy(m.source, d)
    shutil.copy(m.header, d)
    for fname, text in _rendered(target, real).items():
        (d / fname).write_text(text)
    return d


def _compile_strict(cc: str, flags: list[str], d: Path, source: str) -> None:
    proc = subprocess.run([cc, *flags, "-Werror", "-c", "-o", Path(source).stem + ".o", source], cwd=d,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


# ----------------------------------------------------------------------------- templates
@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("target", list(TARGETS.values()), ids=list(TARGETS))
def test_every_harness_template_renders_strict_with_its_header(target, real):
    files = _rendered(target, real)
    outputs = {h.output: h.template for h in target.harness}
    if isinstance(target, CrossTarget):
        outputs[target.vectors.output] = target.vectors.template
    assert set(files) == set(outputs)
    for fname, text in files.items():
        first = text.splitlines()[0]
        assert first.startswith(f"/* generated from {outputs[fname]} by cpgdesign ")
        assert first.endswith(", do not edit */")
        assert "{{" not in text and "{%" not in text
        assert f"({real})" in text.splitlines()[1]


@pytest.mark.parametrize("target", list(TARGETS.values()), ids=list(TARGETS))
def test_a_missing_template_variable_is_an_error(target):
    for template in target.templates:
        with pytest.raises(jinja2.UndefinedError):
            target.render(template)


def test_templates_are_package_data_of_the_one_environment():
    root = resources.files("cpgdesign.templates")
    env = generate_module.template_environment()
    assert env.undefined is jinja2.StrictUndefined and generate_module.template_environment() is env
    for target in TARGETS.values():
        for template in target.templates:
            assert template.endswith(".j2") and (root / template).is_file(), template  # pyproject: *.j2


def test_the_linker_script_and_sources_are_harness_outputs():
    outputs = [h.output for h in CORTEX_M4F.harness]
    assert CORTEX_M4F.linker_script in outputs
    assert len(set(outputs)) == len(outputs) and CORTEX_M4F.vectors.output not in outputs
    m = _manifest("float")
    link = CORTEX_M4F.render_harness(m.name, m.real)[CORTEX_M4F.linker_script]
    for region in CORTEX_M4F.memory:
        assert f"{region.name} ({region.access}) : ORIGIN = {region.origin_hex}, LENGTH = {region.length}" in link
    assert f"ENTRY({CORTEX_M4F.entry})" in link


# ----------------------------------------------------------------------------- strict compiles
@pytest.mark.parametrize("real", REALS)
def test_host_harness_compiles_warning_free_with_the_strict_flags(tmp_path, real):
    d = _build_tree(tmp_path, HOST, real)
    cc = build.toolchain("host")[HOST.compiler]
    for harness in HOST.harness:
        _compile_strict(cc, HOST.flags.split(), d, harness.output)
        _compile_strict(cc, HOST.flags.split() + HOST.sanitize_flags.split(), d, harness.output)


@needs_arm
@pytest.mark.parametrize("real", REALS)
def test_m4_harness_compiles_warning_free_with_the_strict_flags(tmp_path, real):
    d = _build_tree(tmp_path, CORTEX_M4F, real)
    flags = CORTEX_M4F.flags.split() + CORTEX_M4F.link_flags.split()
    sources = [h.output for h in CORTEX_M4F.harness if h.output.endswith(".c")]
    assert sorted(sources) == ["harness.c", "startup.c"]
    for source in sources:
        _compile_strict(CORTEX_M4F.compiler, flags, d, source)


@needs_arm
@pytest.mark.parametrize("real", REALS)
def test_m4_elf_links_warning_free(tmp_path, real):
    m = _manifest(real)
    built = build.build_m4_elf(m, tmp_path, _inputs(m), reinit=5)
    assert built.path.is_file() and built.warnings == ""
    assert built.path.read_bytes()[:4] == b"\x7fELF"
    again = build.build_m4_elf(m, tmp_path, _inputs(m), reinit=5)
    assert again.path == built.path  # cached on the content


# ----------------------------------------------------------------------------- the harnesses run
@pytest.mark.parametrize("real", REALS)
def test_sanitizer_harness_gives_the_ctypes_outputs(tmp_path, real):
    m = _manifest(real)
    z = _inputs(m)
    z[np.isnan(z)] = 0.0
    host = HostController(m, tmp_path)
    u_host, st_host = host.run(z, reinit=5)
    harness = SanitizedHarness(m, tmp_path)
    u, st = harness.run(z, reinit=5)
    assert harness.report.clean, harness.report.stderr
    assert harness.warnings == ""
    np.testing.assert_array_equal(u, u_host)
    np.testing.assert_array_equal(st, st_host)
    np.testing.assert_array_equal(harness.states, host.states)
    assert harness.report.null_status == m.status_bits["BAD_ARGUMENT"]
    assert harness.report.nan_status == m.status_bits["INPUT_REJECTED"]  # rejected, the last good value held


@pytest.mark.requires_tools("arm-none-eabi-gcc", "qemu-system-arm")
@pytest.mark.parametrize("real", REALS)
def test_qemu_run_gives_the_ctypes_outputs(tmp_path, real):
    m = _manifest(real)
    z = _inputs(m)
    u_host, st_host = HostController(m, tmp_path).run(z, reinit=5)
    u, st = QemuController(m, tmp_path).run(z, reinit=5)
    np.testing.assert_array_equal(st, st_host)  # the NaN sample included
    # the same IEEE code; newlib's libm against glibc's may differ by an ulp
    scale = np.nanmax(np.abs(u_host))
    np.testing.assert_allclose(u, u_host, rtol=0, atol=scale * (1e-12 if real == "double" else 1e-5))


def test_emulator_command_is_the_qemu_drivers(tmp_path):
    q = QemuController.__new__(QemuController)  # without looking the emulator up
    q.qemu = "/usr/bin/qemu-system-arm"
    elf = tmp_path / "harness.elf"
    assert q.command(elf) == CORTEX_M4F.emulator_command(q.qemu, elf)
    assert build.QEMU_MACHINE == CORTEX_M4F.machine == "mps2-an386"


# ----------------------------------------------------------------------------- flags and names
def _makefile_variables(text: str) -> dict[str, str]:
    return dict(line.split(" ?= ", 1) for line in text.splitlines() if " ?= " in line)


@pytest.mark.parametrize("example", EXAMPLES)
@pytest.mark.parametrize("real", REALS)
def test_makefile_and_manifest_flags_are_the_targets(example, real):
    gd = GENERATED / example / real
    text = (gd / "Makefile").read_text()
    assert _makefile_variables(text) == {"CFLAGS": HOST.flags, "ARM_CC": CORTEX_M4F.compiler,
                                         "M4_FLAGS": CORTEX_M4F.flags}
    assert f"$(CC) $(CFLAGS) {HOST.shared_flags} -o $@ $(NAME).c {HOST.libraries}" in text
    doc = ManifestDocument.read(gd / "manifest.json")
    assert doc.build.host == HOST.flags and doc.build.cortex_m4 == CORTEX_M4F.flags


def test_flag_constants_stay_importable_from_generate_and_build():
    assert generate_module.HOST_FLAGS == HOST.flags and generate_module.M4_FLAGS == CORTEX_M4F.flags
    assert generate_module.WARNING_FLAGS in HOST.flags and generate_module.WARNING_FLAGS in CORTEX_M4F.flags
    assert build.SANITIZE_FLAGS == HOST.sanitize_flags
    assert build.HOST_HARNESS in HOST.templates and build.M4_HARNESS in CORTEX_M4F.templates


def _verify_target_choices() -> tuple:
    from cpgdesign.cli.main import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    verify = sub.choices["verify"]
    return tuple(next(a for a in verify._actions if a.dest == "target").choices)


def test_target_names_are_verifications_target_names():
    from cpgdesign.design.documents.verify import VerifyDocument
    from cpgdesign.codegen.targets import PROOF_TARGET
    from cpgdesign.verification.commands import TARGETS as VERIFY_TARGETS

    # every build target, and the proof (no build: Frama-C on the C), which verify.json's schema names too
    assert (*TARGETS, PROOF_TARGET) == VERIFY_TARGETS == _verify_target_choices()
    assert str(VerifyDocument.schema()).count(PROOF_TARGET) >= 1
    assert all(name == target.name for name, target in TARGETS.items())
    assert isinstance(TARGETS["host"], HostTarget) and isinstance(TARGETS["qemu-cortex-m4"], CrossTarget)
    assert str(VerifyDocument.schema()).count("qemu-cortex-m4") >= 1


@pytest.mark.parametrize("name", ["host", "sanitize", "qemu-cortex-m4"])
def test_toolchain_names_the_targets_debian_packages(name, monkeypatch):
    target = TARGETS.get(name, HOST)
    monkeypatch.setattr(build.shutil, "which", lambda tool: None)
    with pytest.raises(SpecError) as exc:
        build.toolchain(name)
    tool = target.tools[0]
    assert f"--target {name}: {tool} not found" in str(exc.value)
    assert target.debian_packages(tool) in str(exc.value)

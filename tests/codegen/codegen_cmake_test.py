"""The generated directory as a CMake package (templates/CMakeLists.txt.j2 and the cmake_* templates).

Sources of the asserted numbers: the same generated C built by the verification layer's own
route (:class:`cpgdesign.verification.drivers.HostController`, the Makefile's flags through ctypes)
driven with the same inputs; the status bits of the generated header (a glitch sample must be
rejected on the target); Debian's cmake, arm-none-eabi-gcc and qemu-system-arm.
"""

from __future__ import annotations

import shutil
import subprocess
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cpgdesign.codegen.generate import cmake_file_names
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.codegen.targets import CORTEX_M4F, WARNING_FLAGS
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController

pytestmark = pytest.mark.requires_tools("cmake", "gcc")

CONSUMER_MAIN = """\
#include <math.h>
#include <stdio.h>
#include "{name}.h"

int main(void)
{{
    {name}_state s;
    {name}_real z[{NAME}_NZ], u[{NAME}_NZ];
    int k, i, worst = 0;
    {name}_init(&s);
    for (k = 0; k < 200; ++k) {{
        for (i = 0; i < {NAME}_NZ; ++i) {{
            z[i] = ({name}_real)(0.1 * sin(0.02 * k + i));
        }}
        worst |= {name}_step(&s, z, u);
        for (i = 0; i < {NAME}_NZ; ++i) {{
            printf("%.17g\\n", (double)u[i]);
        }}
    }}
    return worst & ({NAME}_STATUS_INPUT_REJECTED | {NAME}_STATUS_FAULT);
}}
"""


def _run(cmd, cwd=None, timeout=240):
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, f"{' '.join(map(str, cmd))}\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


def _copy(design: str, real: str, tmp_path: Path) -> Path:
    src = GENERATED / design / real
    dst = tmp_path / f"{design}_{real}"
    shutil.copytree(src, dst)
    return dst


def test_the_generated_files_are_listed_in_the_manifest():
    m = read_manifest(GENERATED / "physical_load" / "double")
    for f in cmake_file_names("physical_load"):
        assert f in m.document.files and (m.gendir / f).is_file()


def test_host_build_install_and_a_consumer_project(tmp_path):
    gen = _copy("physical_load", "double", tmp_path)
    build, prefix = tmp_path / "build", tmp_path / "prefix"
    _run(["cmake", "-S", gen, "-B", build, "-DCMAKE_BUILD_TYPE=Release", "-DCMAKE_C_FLAGS=-Werror"])
    _run(["cmake", "--build", build])
    _run(["cmake", "--install", build, "--prefix", prefix])
    assert (prefix / "include" / "physical_load.h").is_file()
    assert list(prefix.rglob("physical_loadConfig.cmake")) and list(prefix.rglob("libphysical_load.a"))
    consumer = tmp_path / "consumer"
    consumer.mkdir()
    (consumer / "CMakeLists.txt").write_text(textwrap.dedent("""\
        cmake_minimum_required(VERSION 3.16)
        project(consumer LANGUAGES C)
        find_package(physical_load REQUIRED)
        add_executable(consumer main.c)
        target_link_libraries(consumer PRIVATE physical_load::physical_load)
        """))
    (consumer / "main.c").write_text(CONSUMER_MAIN.format(name="physical_load", NAME="PHYSICAL_LOAD"))
    cbuild = tmp_path / "cbuild"
    _run(["cmake", "-S", consumer, "-B", cbuild, f"-DCMAKE_PREFIX_PATH={prefix}"])
    _run(["cmake", "--build", cbuild])
    out = _run([cbuild / "consumer"]).stdout.split()
    u_pkg = np.array([float(v) for v in out])
    # The same controller through the verification layer's own build, with the same inputs.
    z = np.array([[float(np.float64(0.1) * np.sin(0.02 * k))] for k in range(200)])
    u_ref, status = HostController(read_manifest(gen), tmp_path / "ref").run(z)
    np.testing.assert_array_equal(u_pkg, u_ref.ravel())
    assert np.any(u_pkg != 0)


@pytest.mark.requires_tools("cmake", "arm-none-eabi-gcc", "qemu-system-arm")
@pytest.mark.parametrize("design, real", [("physical_load", "double"), ("two_dof_rayleigh", "float"),
                                          ("thesis_fig33", "float")])
def test_cortex_m4f_build_with_the_toolchain_file_and_the_example_on_qemu(tmp_path, design, real):
    gen = _copy(design, real, tmp_path)
    name = read_manifest(gen).document.name
    results = {}
    for label, flags in (("plain", "-Werror"), ("glitch", "-Werror -DEXAMPLE_GLITCH_AT=7")):
        build = tmp_path / f"build-{label}"
        _run(["cmake", "-S", gen, "-B", build, f"-DCMAKE_TOOLCHAIN_FILE={gen / 'arm-none-eabi-cortex-m4f.cmake'}",
              f"-DCMAKE_C_FLAGS={flags}"])
        _run(["cmake", "--build", build])
        elf = build / f"{name}_example.elf"
        assert elf.is_file()
        cmd = CORTEX_M4F.emulator_command(shutil.which("qemu-system-arm"), str(elf))
        results[label] = subprocess.run(cmd, capture_output=True, timeout=120).returncode
    assert results == {"plain": 0, "glitch": 1}  # a clean run; the glitch rejected (INPUT_REJECTED)


def test_the_toolchain_file_carries_the_makefile_m4_flags():
    text = (GENERATED / "physical_load" / "float" / "arm-none-eabi-cortex-m4f.cmake").read_text()
    for flag in ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"):
        assert flag in text and flag in CORTEX_M4F.flags
    lists = (GENERATED / "physical_load" / "float" / "CMakeLists.txt").read_text()
    assert all(w in lists for w in WARNING_FLAGS.split())

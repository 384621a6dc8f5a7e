"""Build a generated controller (``GENDIR``) for the host and for an emulated Cortex-M4F.

Three artifacts, each built once per content and cached under a build directory
(``<build_dir>/<kind>-<key>/``, the key a sha256 of the sources, the harness, the flags
and the compiler's version, so an edited ``.c`` or another compiler rebuilds):

* ``host``: ``lib<name>.so`` from ``<name>.c`` with the strict host flags of
  :data:`cpgdesign.codegen.generate.HOST_FLAGS` (``-std=c99 -O2`` and the warning set),
  loaded by :class:`cpgdesign.verification.drivers.HostController` through ctypes;
* ``sanitize``: a standalone harness executable (:data:`HOST_HARNESS`) linked with the
  controller, both compiled with ``-fsanitize=address,undefined -fno-omit-frame-pointer
  -fno-sanitize-recover=all``.  It reads the input sequence from a file, writes the
  outputs to a file (an optional third argument: the sample before whose step
  ``<name>_init`` is called again) and finally exercises the guard paths (null pointers,
  a NaN input).
  A standalone binary avoids loading the ASan runtime into Python;
* ``m4``: an ELF for QEMU's ``mps2-an386`` board (Cortex-M4 with FPU) built with
  :data:`cpgdesign.codegen.generate.M4_FLAGS` (``-mcpu=cortex-m4 -mthumb
  -mfpu=fpv4-sp-d16 -mfloat-abi=hard``), a minimal startup (vector table, ``.data``
  copy, ``.bss`` zeroing, FPU enable) and linker script (:data:`M4_STARTUP`,
  :data:`M4_LINKER_SCRIPT`), and a harness (:data:`M4_HARNESS`) whose input sequence is
  compiled in (a generated header of hex-float literals, exact).  It writes the outputs
  to a host file through ARM semihosting and exits with a status through
  ``SYS_EXIT_EXTENDED``.

Every subprocess has a timeout (:data:`TIMEOUT`); a failed compile raises
:class:`BuildError` carrying the compiler's message.

Output files of both harnesses (little-endian; "real" is ``double`` for the host harness
and ``<name>_real`` for the M4 one): first the state after ``<name>_init``, ``nx`` reals;
then per sample ``k`` the ``nz`` reals of ``u_k``, the ``int32`` status and the ``nx``
reals of the state after the step, ``x_{k+1}`` (the struct's documented member
``x[<NAME>_NX]``, read by the harness, which owns the struct).  With the states the
verification can feed the toolkit's step the C's own ``x_k`` (the one-step error of
:mod:`cpgdesign.verification.commands`).  The host harness appends two ``int32``: the
status of ``step(NULL, z, u)`` and of a step with a NaN input.
"""

from __future__ import annotations

import hashlib
import math
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cpgdesign.codegen.generate import HOST_FLAGS, M4_FLAGS
from cpgdesign.design.documents import ManifestDocument
from cpgdesign.design.errors import SpecError

__all__ = [
    "Manifest",
    "BuildError",
    "read_manifest",
    "build_host_library",
    "build_sanitizer_harness",
    "build_m4_elf",
    "run_tool",
    "toolchain",
    "SANITIZE_FLAGS",
    "TIMEOUT",
    "QEMU_MACHINE",
    "HOST_HARNESS",
    "M4_HARNESS",
    "M4_STARTUP",
    "M4_LINKER_SCRIPT",
]

#: Seconds any compiler, linker or emulator run may take.
TIMEOUT = 120.0

#: Flags added to the host flags for the instrumented harness.
SANITIZE_FLAGS = "-O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all"

#: QEMU machine with a Cortex-M4F (``qemu-system-arm -M help``).
QEMU_MACHINE = "mps2-an386"


class BuildError(RuntimeError):
    """The generated C did not build (or a build tool failed); the message has the tool's output."""


@dataclass(frozen=True)
class Manifest:
    """What ``manifest.json`` of a ``GENDIR`` says about the generated controller.

    Attributes
    ----------
    gendir : Path
    name, controller, real : str
    dt : float
    substeps, nx, nz : int
    u_max : float
    x0 : ndarray (nx,)
    status_bits : dict
    design_sha256 : str or None
    design_file : str or None
    document : ManifestDocument
        The whole manifest.
    """

    gendir: Path
    name: str
    controller: str
    real: str
    dt: float
    substeps: int
    nx: int
    nz: int
    u_max: float
    x0: np.ndarray
    status_bits: dict
    design_sha256: str | None
    design_file: str | None
    document: ManifestDocument

    @property
    def source(self) -> Path:
        """``<name>.c``."""
        return self.gendir / f"{self.name}.c"

    @property
    def header(self) -> Path:
        """``<name>.h``."""
        return self.gendir / f"{self.name}.h"


def read_manifest(gendir) -> Manifest:
    """Read and check ``GENDIR/manifest.json`` and the presence of the sources it names.

    Raises
    ------
    SpecError
        No such directory, no or bad manifest, missing ``.c``/``.h`` (one line).
    """
    gd = Path(gendir)
    if not gd.is_dir():
        raise SpecError(f"{gd}: no such directory (expected the output of 'cpgdesign codegen')")
    mp = gd / "manifest.json"
    if not mp.is_file():
        raise SpecError(f"{mp}: missing (is {gd} the output of 'cpgdesign codegen'?)")
    doc = ManifestDocument.read(mp)
    m = Manifest(gendir=gd, name=doc.name, controller=doc.controller, real=doc.real, dt=doc.dt,
                 substeps=doc.substeps, nx=doc.nx, nz=doc.nz, u_max=doc.u_max, x0=np.asarray(doc.x0, dtype=float),
                 status_bits=dict(doc.status_bits), design_sha256=doc.design.sha256, design_file=doc.design.file,
                 document=doc)
    for p in (m.source, m.header):
        if not p.is_file():
            raise SpecError(f"{p}: missing (named by {mp})")
    return m


# ----------------------------------------------------------------------------- tools
def toolchain(target: str) -> dict[str, str]:
    """Paths of the tools a target needs.

    Parameters
    ----------
    target : {"host", "sanitize", "qemu-cortex-m4"}

    Raises
    ------
    SpecError
        A tool is not installed (names it and how to install it).
    """
    need = {"host": ["gcc"], "sanitize": ["gcc"], "qemu-cortex-m4": ["arm-none-eabi-gcc", "qemu-system-arm"]}[target]
    out = {}
    for tool in need:
        path = shutil.which(tool)
        if path is None:
            pkg = {"gcc": "gcc", "arm-none-eabi-gcc": "gcc-arm-none-eabi libnewlib-arm-none-eabi",
                   "qemu-system-arm": "qemu-system-arm"}[tool]
            raise SpecError(f"--target {target}: {tool} not found (install the Debian packages {pkg}; "
                            "tools/setup.sh does)")
        out[tool] = path
    return out


def run_tool(cmd: list[str], cwd: Path, timeout: float = TIMEOUT, what: str = "build") -> subprocess.CompletedProcess:
    """Run a tool with a timeout; :class:`BuildError` on a nonzero exit or a timeout."""
    try:
        proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise BuildError(f"{what}: {cmd[0]} timed out after {timeout:g} s") from None
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-20:]
        raise BuildError(f"{what}: {' '.join(cmd[:2])} ... exited {proc.returncode}:\n" + "\n".join(tail))
    return proc


def _compiler_version(cc: str) -> str:
    try:
        return subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout.splitlines()[0]
    except (OSError, subprocess.TimeoutExpired, IndexError):
        return cc


def _cache_dir(build_dir: Path, kind: str, parts: list) -> Path:
    h = hashlib.sha256()
    for p in parts:
        h.update(p if isinstance(p, bytes) else str(p).encode())
        h.update(b"\0")
    return Path(build_dir) / f"{kind}-{h.hexdigest()[:16]}"


def _sources(m: Manifest) -> list[bytes]:
    return [m.source.read_bytes(), m.header.read_bytes()]


def _prepare(d: Path, m: Manifest, extra: dict[str, str]) -> Path:
    """Fill a fresh build directory: the controller's sources and the harness files."""
    tmp = d.with_name(d.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    shutil.copy2(m.source, tmp / m.source.name)
    shutil.copy2(m.header, tmp / m.header.name)
    for fname, text in extra.items():
        (tmp / fname).write_text(text, encoding="utf-8")
    return tmp


def _finish(tmp: Path, d: Path) -> Path:
    shutil.rmtree(d, ignore_errors=True)
    tmp.rename(d)
    return d


@dataclass(frozen=True)
class BuildResult:
    """A built artifact: its path and the compiler's warnings (empty for a clean build)."""

    path: Path
    warnings: str


def _warnings_file(d: Path) -> str:
    p = d / "warnings.txt"
    return p.read_text() if p.is_file() else ""


# ----------------------------------------------------------------------------- host
def build_host_library(m: Manifest, build_dir) -> BuildResult:
    """``lib<name>.so`` with the strict host flags (cached).

    Returns
    -------
    BuildResult
        ``warnings`` holds the compiler's stderr (the generated C is meant to be
        warning-free under these flags).
    """
    cc = toolchain("host")["gcc"]
    flags = HOST_FLAGS.split() + ["-fPIC", "-shared"]
    d = _cache_dir(build_dir, "host", _sources(m) + [flags, _compiler_version(cc)])
    lib = d / f"lib{m.name}.so"
    if not lib.is_file():
        tmp = _prepare(d, m, {})
        proc = run_tool([cc, *flags, "-o", lib.name, m.source.name, "-lm"], tmp, what="host build")
        (tmp / "warnings.txt").write_text(proc.stderr)
        _finish(tmp, d)
    return BuildResult(lib, _warnings_file(d))


HOST_HARNESS = r"""/* cpgdesign verification harness (host, sanitizers): not generated code. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include "@NAME@.h"

int main(int argc, char **argv)
{
    FILE *in;
    FILE *out;
    @NAME@_state s;
    @NAME@_real z[@UNAME@_NZ];
    @NAME@_real u[@UNAME@_NZ];
    double zin[@UNAME@_NZ];
    double uout[@UNAME@_NZ];
    double xout[@UNAME@_NX];
    int32_t st;
    int i;
    long k = 0;
    long reinit = -1;
    if (argc != 3 && argc != 4) {
        return 2;
    }
    if (argc == 4) {
        reinit = strtol(argv[3], NULL, 10);
    }
    in = fopen(argv[1], "rb");
    out = fopen(argv[2], "wb");
    if (in == NULL || out == NULL) {
        return 2;
    }
    @NAME@_init(&s);
    for (i = 0; i < @UNAME@_NX; ++i) {
        xout[i] = (double)s.x[i];
    }
    if (fwrite(xout, sizeof xout, 1, out) != 1) {
        return 3;
    }
    while (fread(zin, sizeof zin, 1, in) == 1) {
        for (i = 0; i < @UNAME@_NZ; ++i) {
            z[i] = (@NAME@_real)zin[i];
        }
        if (k == reinit) {
            @NAME@_init(&s); /* the controller switched on: its initial state */
        }
        ++k;
        st = (int32_t)@NAME@_step(&s, z, u);
        for (i = 0; i < @UNAME@_NZ; ++i) {
            uout[i] = (double)u[i];
        }
        for (i = 0; i < @UNAME@_NX; ++i) {
            xout[i] = (double)s.x[i];
        }
        if (fwrite(uout, sizeof uout, 1, out) != 1 || fwrite(&st, sizeof st, 1, out) != 1
            || fwrite(xout, sizeof xout, 1, out) != 1) {
            return 3;
        }
    }
    /* guard paths: a null pointer, then a non-finite input */
    st = (int32_t)@NAME@_step(NULL, z, u);
    fwrite(&st, sizeof st, 1, out);
    @NAME@_init(NULL);
    z[0] = (@NAME@_real)NAN;
    st = (int32_t)@NAME@_step(&s, z, u);
    fwrite(&st, sizeof st, 1, out);
    fclose(in);
    return fclose(out) == 0 ? 0 : 3;
}
"""


def _subst(text: str, m: Manifest) -> str:
    return text.replace("@NAME@", m.name).replace("@UNAME@", m.name.upper())


def build_sanitizer_harness(m: Manifest, build_dir) -> BuildResult:
    """The host harness with AddressSanitizer and UBSan (cached); see the module notes."""
    cc = toolchain("sanitize")["gcc"]
    harness = _subst(HOST_HARNESS, m)
    flags = HOST_FLAGS.split() + SANITIZE_FLAGS.split()
    d = _cache_dir(build_dir, "sanitize", _sources(m) + [harness, flags, _compiler_version(cc)])
    exe = d / "harness"
    if not exe.is_file():
        tmp = _prepare(d, m, {"harness.c": harness})
        proc = run_tool([cc, *flags, "-o", exe.name, "harness.c", m.source.name, "-lm"], tmp,
                        what="sanitizer build")
        (tmp / "warnings.txt").write_text(proc.stderr)
        _finish(tmp, d)
    return BuildResult(exe, _warnings_file(d))


# ----------------------------------------------------------------------------- Cortex-M4F
M4_LINKER_SCRIPT = """/* cpgdesign verification: QEMU mps2-an386 (Cortex-M4F), code in SSRAM1, data in SSRAM2/3 */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(cpgv_reset)
SECTIONS
{
  .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  _sidata = LOADADDR(.data);
  .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
  .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
"""

M4_STARTUP = r"""/* cpgdesign verification: minimal Cortex-M4F startup and ARM semihosting (not generated code). */
#include <stdint.h>
#include "cpgv_semihost.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, __stack_top;
int main(void);
void cpgv_reset(void);
void cpgv_fault(void);

int cpgv_semihost(int op, void *arg)
{
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void cpgv_exit(int status)
{
    uint32_t block[2];
    block[0] = 0x20026u; /* ADP_Stopped_ApplicationExit */
    block[1] = (uint32_t)status;
    (void)cpgv_semihost(0x20, block); /* SYS_EXIT_EXTENDED */
    for (;;) {
    }
}

void cpgv_fault(void)
{
    cpgv_exit(101);
}

void cpgv_reset(void)
{
    uint32_t *src = &_sidata;
    uint32_t *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0u;
    }
    *(volatile uint32_t *)0xE000ED88u |= (0xFu << 20); /* CPACR: CP10, CP11 full access (FPU) */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    cpgv_exit(main());
}

__attribute__((section(".vectors"), used)) static void (*const cpgv_vectors[16])(void) = {
    (void (*)(void))&__stack_top, cpgv_reset, cpgv_fault, cpgv_fault, cpgv_fault, cpgv_fault, cpgv_fault,
    0, 0, 0, 0, cpgv_fault, cpgv_fault, 0, cpgv_fault, cpgv_fault,
};
"""

M4_SEMIHOST_H = r"""#ifndef CPGV_SEMIHOST_H
#define CPGV_SEMIHOST_H
int cpgv_semihost(int op, void *arg);
void cpgv_exit(int status);
#endif
"""

M4_HARNESS = r"""/* cpgdesign verification harness (Cortex-M4F under QEMU): not generated code. */
#include <stdint.h>
#include "cpgv_semihost.h"
#include "cpgv_vectors.h"
#include "@NAME@.h"

#define CPGV_BLOCK 64

#define CPGV_RECORD ((@UNAME@_NZ + @UNAME@_NX) * sizeof(@NAME@_real) + 4u)

static unsigned char cpgv_buf[CPGV_BLOCK * CPGV_RECORD];

static int cpgv_write(int fd, const void *p, uint32_t n)
{
    uint32_t args[3];
    args[0] = (uint32_t)fd;
    args[1] = (uint32_t)(uintptr_t)p;
    args[2] = n;
    return cpgv_semihost(0x05, args); /* SYS_WRITE: bytes not written */
}

int main(void)
{
    static const char path[] = CPGV_OUTPUT;
    uint32_t open_args[3];
    @NAME@_state s;
    @NAME@_real u[@UNAME@_NZ];
    uint32_t k;
    uint32_t fill = 0u;
    int fd;
    open_args[0] = (uint32_t)(uintptr_t)path;
    open_args[1] = 5u; /* "wb" */
    open_args[2] = (uint32_t)(sizeof path - 1u);
    fd = cpgv_semihost(0x01, open_args); /* SYS_OPEN */
    if (fd < 0) {
        return 2;
    }
    @NAME@_init(&s);
    if (cpgv_write(fd, s.x, (uint32_t)sizeof s.x) != 0) {
        return 3;
    }
    for (k = 0u; k < CPGV_N; ++k) {
        int32_t st;
        if (k == CPGV_REINIT) {
            @NAME@_init(&s); /* the controller switched on: its initial state */
        }
        st = (int32_t)@NAME@_step(&s, &cpgv_z[k * @UNAME@_NZ], u);
        unsigned char *p = &cpgv_buf[fill];
        __builtin_memcpy(p, u, sizeof u);
        __builtin_memcpy(p + sizeof u, &st, 4);
        __builtin_memcpy(p + sizeof u + 4u, s.x, sizeof s.x);
        fill += (uint32_t)CPGV_RECORD;
        if (fill == sizeof cpgv_buf || k + 1u == CPGV_N) {
            if (cpgv_write(fd, cpgv_buf, fill) != 0) {
                return 3;
            }
            fill = 0u;
        }
    }
    {
        uint32_t fd_arg = (uint32_t)fd;
        (void)cpgv_semihost(0x02, &fd_arg); /* SYS_CLOSE */
    }
    return 0;
}
"""


def _c_literal(v: float, real: str) -> str:
    if not math.isfinite(v):
        return "(0.0f/0.0f)" if real == "float" else "(0.0/0.0)"
    if real == "float":
        return float(np.float32(v)).hex() + "f"
    return float(v).hex()


def vectors_header(m: Manifest, z: np.ndarray, reinit: int | None = None) -> str:
    """``cpgv_vectors.h``: the input sequence as exact hex-float literals of ``<name>_real``.

    ``reinit``: the sample before whose step ``<name>_init`` is called again (None: never).
    """
    z = np.asarray(z, dtype=float).reshape(-1, m.nz)
    lines = [f"/* input sequence for the M4 harness: {len(z)} samples of nz = {m.nz} */",
             "#ifndef CPGV_VECTORS_H", "#define CPGV_VECTORS_H", f'#include "{m.name}.h"',
             f"#define CPGV_N {len(z)}u", '#define CPGV_OUTPUT "u.bin"',
             f"#define CPGV_REINIT {'0xFFFFFFFFu' if reinit is None else f'{int(reinit)}u'}",
             f"static const {m.name}_real cpgv_z[{max(1, z.size)}] = {{"]
    flat = [_c_literal(v, m.real) for v in z.ravel()] or ["0"]
    for i in range(0, len(flat), 6):
        lines.append("    " + ", ".join(flat[i:i + 6]) + ",")
    lines += ["};", "#endif", ""]
    return "\n".join(lines)


def build_m4_elf(m: Manifest, build_dir, z: np.ndarray, reinit: int | None = None) -> BuildResult:
    """The Cortex-M4F ELF of the controller and an input sequence (cached on the sequence too).

    ``reinit``: the sample before whose step the harness calls ``<name>_init`` again (the
    controller switched on mid-run); None: only at the start.
    """
    cc = toolchain("qemu-cortex-m4")["arm-none-eabi-gcc"]
    files = {"harness.c": _subst(M4_HARNESS, m), "startup.c": M4_STARTUP, "cpgv_semihost.h": M4_SEMIHOST_H,
             "link.ld": M4_LINKER_SCRIPT, "cpgv_vectors.h": vectors_header(m, z, reinit)}
    flags = M4_FLAGS.split()
    d = _cache_dir(build_dir, "m4", _sources(m) + [files[k] for k in sorted(files)] + [flags, _compiler_version(cc)])
    elf = d / "harness.elf"
    if not elf.is_file():
        tmp = _prepare(d, m, files)
        proc = run_tool([cc, *flags, "-c", "-o", f"{m.name}.o", m.source.name], tmp, what="Cortex-M4F build")
        (tmp / "warnings.txt").write_text(proc.stderr)
        # the harness and startup are ours: built with the same ABI flags, linked with newlib's libm
        abi = [f for f in flags if f.startswith(("-mcpu", "-mthumb", "-mfpu", "-mfloat-abi"))]
        run_tool([cc, *abi, "-std=c99", "-O2", "-ffreestanding", "-nostartfiles", "-T", "link.ld",
                  "-o", elf.name, "startup.c", "harness.c", f"{m.name}.o", "-lm", "-lc", "-lgcc"],
                 tmp, what="Cortex-M4F link")
        _finish(tmp, d)
    return BuildResult(elf, _warnings_file(d))

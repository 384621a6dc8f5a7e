"""Build a generated controller (``GENDIR``) for the host and for an emulated Cortex-M4F.

Three artifacts, each built once per content and cached under a build directory
(``<build_dir>/<kind>-<key>/``, the key a sha256 of the sources, the harness, the flags
and the compiler's version, so an edited ``.c`` or another compiler rebuilds).  The
compilers, flags and harness templates are the codegen targets'
(:mod:`cpgdesign.codegen.targets`); the harnesses are rendered from their templates in
:mod:`cpgdesign.templates` for each controller:

* ``host``: ``lib<name>.so`` from ``<name>.c`` with the strict host flags of
  :data:`cpgdesign.codegen.targets.HOST` (``-std=c99 -O2`` and the warning set),
  loaded by :class:`cpgdesign.verification.drivers.HostController` through ctypes;
* ``sanitize``: a standalone harness executable (``harness_host_sanitize.c.j2``) linked
  with the controller, both compiled with ``-fsanitize=address,undefined
  -fno-omit-frame-pointer -fno-sanitize-recover=all``.  It reads the input sequence from
  a file, writes the outputs to a file (an optional third argument: the sample before
  whose step ``<name>_init`` is called again) and finally exercises the guard paths (null
  pointers, a NaN input).  A standalone binary avoids loading the ASan runtime into
  Python;
* ``m4``: an ELF for QEMU's ``mps2-an386`` board (Cortex-M4 with FPU) built with the
  flags of :data:`cpgdesign.codegen.targets.CORTEX_M4F` (``-mcpu=cortex-m4 -mthumb
  -mfpu=fpv4-sp-d16 -mfloat-abi=hard``), a minimal startup (vector table, ``.data``
  copy, ``.bss`` zeroing, FPU enable) and linker script (``m4_startup.c.j2``,
  ``m4.ld.j2``), and a harness (``harness_m4_semihost.c.j2``) whose input sequence is
  compiled in (``cpgv_vectors.h`` from ``m4_vectors.h.j2``, hex-float literals, exact).
  It writes the outputs to a host file through ARM semihosting and exits with a status
  through ``SYS_EXIT_EXTENDED``.  The harness and startup compile under the same strict
  flags as the controller.

Two more artifacts are the controller's object alone, ``<name>.o``, compiled with each
target's flags (:func:`build_host_object`, :func:`build_m4_object`, cached the same way):
:mod:`cpgdesign.verification.trust` reads their symbols with the target's ``nm``
(:func:`symbol_tool`) for mutable globals, heap and stdio.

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

import functools
import hashlib
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cpgdesign.codegen.emit import c_literal
from cpgdesign.codegen.targets import CORTEX_M4F, HOST, QEMU_MACHINE, SANITIZE_FLAGS
from cpgdesign.design.documents import ManifestDocument
from cpgdesign.design.errors import SpecError

__all__ = [
    "Manifest",
    "BuildError",
    "read_manifest",
    "build_host_library",
    "build_sanitizer_harness",
    "build_m4_elf",
    "build_host_object",
    "build_m4_object",
    "symbol_tool",
    "vectors_header",
    "BuildResult",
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

# SANITIZE_FLAGS (added to the host flags for the instrumented harness) and QEMU_MACHINE (the
# emulated board) are the targets', re-exported here.

#: Template of the sanitizer harness (``harness.c`` of the ``sanitize`` build).
HOST_HARNESS = HOST.harness[0].template

#: Templates of the Cortex-M4F harness, its startup, its semihosting header and its linker script.
M4_HARNESS, M4_STARTUP, M4_SEMIHOST_H, M4_LINKER_SCRIPT = CORTEX_M4F.templates[:4]

#: The codegen target whose tools each ``toolchain`` name needs.
_TOOLCHAINS = {"host": HOST, "sanitize": HOST, CORTEX_M4F.name: CORTEX_M4F}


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
    def engage(self) -> str | None:
        """``envelope.engage``: ``"keep_state"`` or ``"init"``; None: C generated before ``<name>_engage`` existed."""
        return getattr(self.document.envelope, "engage", None)

    @property
    def engage_keeps_state(self) -> bool:
        """``<name>_engage`` keeps the controller's state at switch-on (older manifests: no)."""
        return self.engage == "keep_state"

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
    spec = _TOOLCHAINS[target]
    return {tool: _which(target, tool, spec.debian_packages(tool)) for tool in spec.tools}


def _which(target: str, tool: str, packages: str) -> str:
    """The path of ``tool``, or a :class:`SpecError` naming it and the Debian ``packages`` installing it."""
    path = shutil.which(tool)
    if path is None:
        raise SpecError(f"--target {target}: {tool} not found (install the Debian packages {packages}; "
                        "tools/setup.sh does)")
    return path


def symbol_tool(target: str) -> str:
    """Path of the ``nm`` of a target's toolchain (``nm`` for ``gcc``, ``arm-none-eabi-nm`` for the M4F).

    The name is the compiler's with ``gcc`` replaced by ``nm`` (binutils of the same prefix,
    installed with the compiler's Debian packages); ``target`` as for :func:`toolchain`,
    and the same :class:`SpecError` when it is not installed.
    """
    spec = _TOOLCHAINS[target]
    cc = spec.compiler
    tool = (cc[:-3] if cc.endswith("gcc") else cc + "-") + "nm"
    return _which(target, tool, "binutils" if spec is HOST else spec.debian_packages(cc))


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


@functools.lru_cache(maxsize=None)
def _compiler_version(cc: str) -> str:
    """The first line of ``cc --version`` (once per process and compiler path), or ``cc`` when it cannot run."""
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
    cc = toolchain("host")[HOST.compiler]
    lib_name = f"lib{m.name}.so"
    cmd = HOST.shared_library_command(cc, lib_name, m.source.name)
    d = _cache_dir(build_dir, "host", _sources(m) + [cmd[1:], _compiler_version(cc)])
    lib = d / lib_name
    if not lib.is_file():
        tmp = _prepare(d, m, {})
        proc = run_tool(cmd, tmp, what="host build")
        (tmp / "warnings.txt").write_text(proc.stderr)
        _finish(tmp, d)
    return BuildResult(lib, _warnings_file(d))


def build_host_object(m: Manifest, build_dir) -> BuildResult:
    """``<name>.o`` compiled (not linked) with the host flags of the generated Makefile (cached).

    Returns
    -------
    BuildResult
        ``path`` is the object, ``warnings`` the compiler's stderr.
    """
    cc = toolchain("host")[HOST.compiler]
    obj = f"{m.name}.o"
    cmd = [cc, *HOST.flags.split(), "-c", "-o", obj, m.source.name]
    return _build_object(m, build_dir, "host-object", cmd, cc, "host object build")


def build_m4_object(m: Manifest, build_dir) -> BuildResult:
    """``<name>.o`` for the Cortex-M4F, compiled with :data:`~cpgdesign.codegen.targets.CORTEX_M4F`'s flags (cached)."""
    cc = toolchain(CORTEX_M4F.name)[CORTEX_M4F.compiler]
    cmd = CORTEX_M4F.object_command(cc, f"{m.name}.o", m.source.name)
    return _build_object(m, build_dir, "m4-object", cmd, cc, "Cortex-M4F object build")


def _build_object(m: Manifest, build_dir, kind: str, cmd: list[str], cc: str, what: str) -> BuildResult:
    d = _cache_dir(build_dir, kind, _sources(m) + [cmd[1:], _compiler_version(cc)])
    obj = d / f"{m.name}.o"
    if not obj.is_file():
        tmp = _prepare(d, m, {})
        proc = run_tool(cmd, tmp, what=what)
        (tmp / "warnings.txt").write_text(proc.stderr)
        _finish(tmp, d)
    return BuildResult(obj, _warnings_file(d))


def build_sanitizer_harness(m: Manifest, build_dir) -> BuildResult:
    """The host harness with AddressSanitizer and UBSan (cached); see the module notes."""
    cc = toolchain("sanitize")[HOST.compiler]
    files = HOST.render_harness(m.name, m.real, has_engage=m.engage is not None)
    cmd = HOST.sanitizer_command(cc, "harness", [*files, m.source.name])
    d = _cache_dir(build_dir, "sanitize", _sources(m) + [files[k] for k in sorted(files)]
                   + [cmd[1:], _compiler_version(cc)])
    exe = d / "harness"
    if not exe.is_file():
        tmp = _prepare(d, m, files)
        proc = run_tool(cmd, tmp, what="sanitizer build")
        (tmp / "warnings.txt").write_text(proc.stderr)
        _finish(tmp, d)
    return BuildResult(exe, _warnings_file(d))


# ----------------------------------------------------------------------------- Cortex-M4F
def vectors_header(m: Manifest, z: np.ndarray, reinit: int | None = None, engage: int | None = None) -> str:
    """``cpgv_vectors.h``: the input sequence as exact literals (codegen.emit.c_literal) of ``<name>_real``.

    ``reinit``: the sample before whose step ``<name>_init`` is called again; ``engage``: before whose
    step ``<name>_engage`` is (the switch-on); None: never.
    """
    z = np.asarray(z, dtype=float).reshape(-1, m.nz)
    flat = [c_literal(v, m.real, "test input", nonfinite=True) for v in z.ravel()] or ["0"]
    rows = [flat[i:i + 6] for i in range(0, len(flat), 6)]
    return CORTEX_M4F.render(CORTEX_M4F.vectors.template, name=m.name, real=m.real, n=len(z), nz=m.nz,
                             reinit="0xFFFFFFFFu" if reinit is None else f"{int(reinit)}u",
                             engage="0xFFFFFFFFu" if engage is None else f"{int(engage)}u", size=max(1, z.size),
                             rows=rows)


def build_m4_elf(m: Manifest, build_dir, z: np.ndarray, reinit: int | None = None,
                 engage: int | None = None) -> BuildResult:
    """The Cortex-M4F ELF of the controller and an input sequence (cached on the sequence too).

    ``reinit``: the sample before whose step the harness calls ``<name>_init`` again; ``engage``:
    before whose step it calls ``<name>_engage`` (the controller switched on mid-run); None: never.
    """
    cc = toolchain(CORTEX_M4F.name)[CORTEX_M4F.compiler]
    files = CORTEX_M4F.render_harness(m.name, m.real, has_engage=m.engage is not None)
    files[CORTEX_M4F.vectors.output] = vectors_header(m, z, reinit, engage)
    obj = f"{m.name}.o"
    compile_cmd = CORTEX_M4F.object_command(cc, obj, m.source.name)
    sources = [f for f in files if f.endswith(".c")]
    link_cmd = CORTEX_M4F.link_command(cc, "harness.elf", [*sources, obj])
    d = _cache_dir(build_dir, "m4", _sources(m) + [files[k] for k in sorted(files)]
                   + [compile_cmd[1:], link_cmd[1:], _compiler_version(cc)])
    elf = d / "harness.elf"
    if not elf.is_file():
        tmp = _prepare(d, m, files)
        proc = run_tool(compile_cmd, tmp, what="Cortex-M4F build")
        (tmp / "warnings.txt").write_text(proc.stderr)
        # the harness and startup are ours: the same flags, freestanding, linked with newlib's libm
        run_tool(link_cmd, tmp, what="Cortex-M4F link")
        _finish(tmp, d)
    return BuildResult(elf, _warnings_file(d))

"""Codegen targets: what each platform the generated C is built for needs, in one frozen object.

A target owns its compiler, its compile flags (the ones the generated ``Makefile`` and
``manifest.json`` record), the extra flags of the builds the verification layer makes,
its harness templates and the Debian packages that install its tools, the way a
SymForce backend config owns its templates and printer.  Three targets exist, registered
in :data:`TARGETS` by the ``--target`` name of ``cpgdesign verify``:

* :data:`HOST` (``"host"``): C99 with ``gcc``, the shared library loaded through ctypes
  and the standalone AddressSanitizer / UBSan harness (``harness_host_sanitize.c.j2``);
* :data:`CORTEX_M4F` (``"qemu-cortex-m4"``): ``arm-none-eabi-gcc`` for a Cortex-M4 with
  its single-precision FPU (hard float ABI), linked with a minimal startup and linker
  script into an ELF for QEMU's ``mps2-an386`` board, whose harness writes its outputs
  through ARM semihosting (``harness_m4_semihost.c.j2``, ``m4_startup.c.j2``,
  ``m4_semihost.h.j2``, ``m4.ld.j2``; the input sequence is ``m4_vectors.h.j2``).
* :data:`FMU` (``"fmu"``): the FMI 3.0 co-simulation FMU of ``codegen --fmu``, built with the
  host's ``gcc`` and flags and run with FMPy (its templates are :mod:`cpgdesign.codegen.fmu`'s).

Every harness template is rendered through codegen's one Jinja2 environment
(:func:`cpgdesign.codegen.generate.template_environment`, ``StrictUndefined``) by
:meth:`Target.render`, with the target itself as ``target`` in the context; each
rendered file starts with the comment ``generated from <template> by cpgdesign
<version>, do not edit`` like the controller templates.  Nothing here looks a tool up on
``PATH``: the callers (:mod:`cpgdesign.verification.build`) find the tools and pass their
paths to the command-line methods.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Target", "HostTarget", "CrossTarget", "HarnessFile", "MemoryRegion", "HOST", "CORTEX_M4F", "FMU",
           "TARGETS", "PROOF_TARGET", "VERIFY_TARGETS",
           "WARNING_FLAGS", "HOST_FLAGS", "M4_FLAGS", "SANITIZE_FLAGS", "QEMU_MACHINE"]

#: Warning flags the generated C compiles cleanly with (tests add ``-Werror``).
WARNING_FLAGS = ("-Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes "
                 "-Wmissing-prototypes")

#: Host compile flags of the generated Makefile.
HOST_FLAGS = f"-std=c99 -O2 {WARNING_FLAGS}"

#: Cortex-M4F compile flags of the generated Makefile (single-precision FPU, hard float ABI).
M4_FLAGS = f"-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -std=c99 -O2 {WARNING_FLAGS}"

#: Flags added to the host flags for the instrumented harness (the later ``-O1`` wins).
SANITIZE_FLAGS = "-O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all"

#: QEMU machine with a Cortex-M4F (``qemu-system-arm -M help``).
QEMU_MACHINE = "mps2-an386"


@dataclass(frozen=True)
class HarnessFile:
    """One file of a target's harness.

    Attributes
    ----------
    template : str
        Template name in :mod:`cpgdesign.templates`.
    output : str
        File name the rendered text is written as in the build directory.
    """

    template: str
    output: str


@dataclass(frozen=True)
class MemoryRegion:
    """A ``MEMORY`` region of a linker script.

    Attributes
    ----------
    name : str
        Region name used by the ``SECTIONS`` of the script (``FLASH``, ``RAM``).
    access : str
        Access attributes (``rx``, ``rwx``).
    origin : int
        Start address.
    length : str
        Length in the linker's notation (``4M``).
    """

    name: str
    access: str
    origin: int
    length: str

    @property
    def origin_hex(self) -> str:
        """The origin as eight hex digits (``0x20000000``)."""
        return f"0x{self.origin:08X}"


@dataclass(frozen=True)
class Target:
    """What one platform of the generated C needs: compiler, flags, harness, packages.

    Attributes
    ----------
    name : str
        Registry key and ``--target`` name of ``cpgdesign verify``.
    description : str
        One line for messages and comments.
    compiler : str
        The C compiler's executable name.
    flags : str
        Compile flags of the generated C (the ``Makefile`` and ``manifest.json`` record them).
    harness : tuple of HarnessFile
        The harness files, rendered once per controller.
    packages : tuple of (str, str)
        Each tool the target runs (compiler first) with the Debian package(s) installing it
        (space separated).
    """

    name: str
    description: str
    compiler: str
    flags: str
    harness: tuple[HarnessFile, ...]
    packages: tuple[tuple[str, str], ...]

    @property
    def tools(self) -> tuple[str, ...]:
        """Executable names of the tools the target runs, compiler first."""
        return tuple(tool for tool, _ in self.packages)

    def debian_packages(self, tool: str) -> str:
        """The Debian package(s) installing ``tool`` (space separated).

        Raises
        ------
        KeyError
            ``tool`` is not one of :attr:`tools`.
        """
        return dict(self.packages)[tool]

    @property
    def templates(self) -> tuple[str, ...]:
        """Names of every template the target renders."""
        return tuple(h.template for h in self.harness)

    def render(self, template: str, **context) -> str:
        """Render one of the target's templates.

        Parameters
        ----------
        template : str
            Template name in :mod:`cpgdesign.templates`.
        **context
            Template variables besides ``target`` (this object) and ``version``
            (:func:`~cpgdesign.design.documents.base.cpgdesign_version`); a harness of a
            controller takes ``name``, ``NAME`` and ``real``.

        Returns
        -------
        str
            The text; ``StrictUndefined`` makes a missing variable an error.
        """
        from cpgdesign.design.documents.base import cpgdesign_version

        from .generate import template_environment

        ctx = {"target": self, "version": cpgdesign_version(), **context}
        return template_environment().get_template(template).render(ctx)

    def render_harness(self, name: str, real: str, has_engage: bool = True, **context) -> dict[str, str]:
        """The harness of one controller: output file name -> rendered text.

        Parameters
        ----------
        name : str
            The controller's name (``<name>.h`` is included, ``NAME`` is its upper case).
        real : {"double", "float"}
            The controller's ``<name>_real``.
        has_engage : bool
            The C has ``<name>_engage`` (the switch-on calls it; C generated before it: ``<name>_init``).
        **context
            More template variables.
        """
        return {h.output: self.render(h.template, name=name, NAME=name.upper(), real=real, has_engage=has_engage,
                                      **context)
                for h in self.harness}


@dataclass(frozen=True)
class HostTarget(Target):
    """The host: a shared library for ctypes and a sanitizer harness executable.

    Attributes
    ----------
    shared_flags : str
        Flags added to :attr:`flags` for the shared library.
    libraries : str
        Libraries linked last (``-lm``).
    sanitize_flags : str
        Flags added to :attr:`flags` for the instrumented harness and controller.
    """

    shared_flags: str
    libraries: str
    sanitize_flags: str

    def shared_library_command(self, cc: str, library: str, source: str) -> list[str]:
        """The compile-and-link command of ``library`` (``lib<name>.so``) from ``source``.

        Parameters
        ----------
        cc : str
            Path of :attr:`compiler`.
        library, source : str
            File names relative to the build directory.
        """
        return [cc, *self.flags.split(), *self.shared_flags.split(), "-o", library, source,
                *self.libraries.split()]

    def sanitizer_command(self, cc: str, executable: str, sources: list[str]) -> list[str]:
        """The compile-and-link command of the instrumented harness ``executable`` from ``sources``."""
        return [cc, *self.flags.split(), *self.sanitize_flags.split(), "-o", executable, *sources,
                *self.libraries.split()]


@dataclass(frozen=True)
class CrossTarget(Target):
    """A cross-compiled bare-metal target run under an emulator with semihosting.

    Attributes
    ----------
    link_flags : str
        Flags added to :attr:`flags` for compiling the harness and linking the ELF.
    libraries : str
        Libraries linked last (newlib's ``-lm -lc`` and ``-lgcc``).
    linker_script : str
        File name of the rendered linker script (a :attr:`harness` output).
    entry : str
        Entry symbol (the reset handler of the startup).
    memory : tuple of MemoryRegion
        The ``MEMORY`` of the linker script.
    fault_status : int
        Exit status the startup's fault handler reports through semihosting.
    vectors : HarnessFile
        The input-sequence header, rendered once per sequence.
    output_file : str
        File the harness writes on the host through semihosting.
    block : int
        Records the harness buffers per semihosting write.
    emulator : str
        The emulator's executable name.
    machine, cpu : str
        The emulator's ``-M`` and ``-cpu``.
    emulator_flags : str
        The rest of the emulator's command line before ``-kernel ELF``.
    """

    link_flags: str
    libraries: str
    linker_script: str
    entry: str
    memory: tuple[MemoryRegion, ...]
    fault_status: int
    vectors: HarnessFile
    output_file: str
    block: int
    emulator: str
    machine: str
    cpu: str
    emulator_flags: str

    @property
    def templates(self) -> tuple[str, ...]:
        """Names of every template the target renders (the harness and the input-sequence header)."""
        return super().templates + (self.vectors.template,)

    def object_command(self, cc: str, obj: str, source: str) -> list[str]:
        """The compile command of the controller's object ``obj`` from ``source`` with :attr:`flags`."""
        return [cc, *self.flags.split(), "-c", "-o", obj, source]

    def link_command(self, cc: str, elf: str, sources: list[str]) -> list[str]:
        """The command compiling the harness ``sources`` and linking them (and objects) into ``elf``."""
        return [cc, *self.flags.split(), *self.link_flags.split(), "-T", self.linker_script, "-o", elf, *sources,
                *self.libraries.split()]

    def emulator_command(self, emulator: str, elf: str) -> list[str]:
        """The emulator's command line running ``elf``.

        Parameters
        ----------
        emulator : str
            Path of :attr:`emulator`.
        elf : str
            Path of the ELF.
        """
        return [emulator, "-M", self.machine, "-cpu", self.cpu, *self.emulator_flags.split(), "-kernel", str(elf)]


#: The host: gcc, C99, ctypes and the ASan/UBSan harness.
HOST = HostTarget(
    name="host",
    description="host C99 (gcc)",
    compiler="gcc",
    flags=HOST_FLAGS,
    harness=(HarnessFile("harness_host_sanitize.c.j2", "harness.c"),),
    packages=(("gcc", "gcc"),),
    shared_flags="-fPIC -shared",
    libraries="-lm",
    sanitize_flags=SANITIZE_FLAGS,
)

#: The Cortex-M4F on QEMU's mps2-an386 (code in SSRAM1, data in SSRAM2/3), ARM semihosting.
CORTEX_M4F = CrossTarget(
    name="qemu-cortex-m4",
    description=f"Cortex-M4F (arm-none-eabi-gcc, hard float) on QEMU {QEMU_MACHINE}",
    compiler="arm-none-eabi-gcc",
    flags=M4_FLAGS,
    harness=(HarnessFile("harness_m4_semihost.c.j2", "harness.c"), HarnessFile("m4_startup.c.j2", "startup.c"),
             HarnessFile("m4_semihost.h.j2", "cpgv_semihost.h"), HarnessFile("m4.ld.j2", "link.ld")),
    packages=(("arm-none-eabi-gcc", "gcc-arm-none-eabi libnewlib-arm-none-eabi"),
              ("qemu-system-arm", "qemu-system-arm")),
    link_flags="-ffreestanding -nostartfiles",
    libraries="-lm -lc -lgcc",
    linker_script="link.ld",
    entry="cpgv_reset",
    memory=(MemoryRegion("FLASH", "rx", 0x00000000, "4M"), MemoryRegion("RAM", "rwx", 0x20000000, "4M")),
    fault_status=101,
    vectors=HarnessFile("m4_vectors.h.j2", "cpgv_vectors.h"),
    output_file="u.bin",
    block=64,
    emulator="qemu-system-arm",
    machine=QEMU_MACHINE,
    cpu="cortex-m4",
    emulator_flags="-nographic -monitor none -serial none -semihosting-config enable=on,target=native",
)

#: The FMI 3.0 co-simulation FMU of ``codegen --fmu`` run with FMPy: the host's gcc and flags build its
#: binary (:mod:`cpgdesign.codegen.fmu` renders and builds it; no harness of its own).
FMU = HostTarget(
    name="fmu",
    description="FMI 3.0 co-simulation FMU (gcc, x86_64-linux) run with FMPy",
    compiler="gcc",
    flags=HOST_FLAGS,
    harness=(),
    packages=(("gcc", "gcc"),),
    shared_flags="-fPIC -shared -fvisibility=hidden",
    libraries="-lm",
    sanitize_flags=SANITIZE_FLAGS,
)

#: Every target by its ``--target`` name.
TARGETS: dict[str, Target] = {t.name: t for t in (HOST, CORTEX_M4F, FMU)}
#: ``cpgdesign verify --target`` of the proof: nothing is built or run, Frama-C's EVA analyses the C on every input
#: (``verification/proof_verify.py``).
PROOF_TARGET = "frama-c"
#: Every ``cpgdesign verify --target``: the :data:`TARGETS` and :data:`PROOF_TARGET`.
VERIFY_TARGETS = (*TARGETS, PROOF_TARGET)

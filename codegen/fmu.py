"""``codegen --fmu``: the generated controller as an FMI 3.0 co-simulation FMU (``<name>.fmu``).

:func:`write_fmu` wraps the C that :func:`cpgdesign.codegen.generate.generate` wrote into a
directory in the toolkit's own FMI 3.0 wrapper and zips it, laid out like the Modelica
Reference-FMUs::

    <name>.fmu
      modelDescription.xml              inputs z[i], outputs u[i] and status, locals x[j] (docs/fmu.md)
      binaries/x86_64-linux/<name>.so   built here with gcc and the host's strict flags
      sources/buildDescription.xml      how another platform builds the binary (C99, -lm)
      sources/<name>_fmi3.c             the wrapper (templates/fmu_wrapper.c.j2)
      sources/<name>.c, sources/<name>.h  the controller, byte for byte the generated files

Every file is rendered from a ``templates/fmu_*.j2`` template through codegen's one Jinja2
environment (:func:`cpgdesign.codegen.generate.template_environment`).  The variables are
``Float64`` for a double build and ``Float32`` for a float one (``manifest.json`` ``real``);
``time`` is a ``Float64`` in both.  The communication step is fixed at the manifest's ``dt``
(``DefaultExperiment stepSize``, ``fixedInternalStepSize``,
``canHandleVariableCommunicationStepSize="false"``); a ``doStep`` whose end lies on the
sample grid does ``round(h / dt)`` controller steps with ``z`` held, at most
:data:`MAX_STEPS`; any other is an ``fmi3Error`` (:data:`GRID_TOLERANCE`).

The FMI 3.0 headers come from the installed FMPy (``fmpy/c-code``, :func:`fmi_headers`) at
build time; they are not put into the FMU (an importer that builds from ``sources/`` has
its own, as the standard expects).  The wrapper allocates its instance on the heap (FMI
has no static instance); the controller itself never does.

The ``.fmu`` is a deterministic zip (sorted entries, fixed timestamps); its sha256, the
instantiation token and the platforms are recorded in ``manifest.json`` ``fmu``
(:class:`~cpgdesign.design.documents.manifest.FmuReference`), which ``verify --target fmu``
checks before loading it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import platform
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from cpgdesign.design.errors import SpecError

from .targets import FMU

__all__ = ["write_fmu", "check_fmu_tools", "fmi_headers", "fmu_files", "value_references", "instantiation_token",
           "fmu_build_command", "FmuBuildError", "PLATFORM", "GRID_TOLERANCE", "MAX_STEPS", "FMI_HEADERS",
           "TEMPLATES", "WRAPPER_SUFFIX"]

#: The FMI 3.0 platform tuple of the binary :func:`write_fmu` builds.
PLATFORM = "x86_64-linux"
#: How far (in samples of dt) a doStep's start and end may be from the sample grid.
GRID_TOLERANCE = 1e-6
#: The most controller steps one doStep runs (FMU_MAX_STEPS of the wrapper; 10^6 samples are 1000 s at
#: dt = 1 ms): a longer communication step is an fmi3Error that leaves the instance unchanged (docs/fmu.md, Time).
MAX_STEPS = 1_000_000
#: The FMI 3.0 headers the wrapper includes (found in FMPy's ``c-code``).
FMI_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
#: The templates, by the file of the FMU each renders (``{name}``: the controller's name).
TEMPLATES = {"modelDescription.xml": "fmu_model_description.xml.j2",
             "sources/buildDescription.xml": "fmu_build_description.xml.j2",
             "sources/{name}_fmi3.c": "fmu_wrapper.c.j2"}
#: The wrapper's file name after the controller's name.
WRAPPER_SUFFIX = "_fmi3.c"
#: Seconds the compiler may take.
TIMEOUT = 120.0


class FmuBuildError(RuntimeError):
    """The FMU's binary did not build (the message has the compiler's output)."""


def fmi_headers() -> Path:
    """The directory with the FMI 3.0 headers of the installed FMPy (``fmpy/c-code``).

    Raises
    ------
    SpecError
        FMPy is not installed or lacks a header.
    """
    try:
        import fmpy
    except ImportError:
        raise SpecError("--fmu: FMPy is not installed (pip install fmpy): its FMI 3.0 headers build the FMU") from None
    d = Path(fmpy.__file__).parent / "c-code"
    missing = [h for h in FMI_HEADERS if not (d / h).is_file()]
    if missing:
        raise SpecError(f"--fmu: {', '.join(missing)} not found in {d} (reinstall fmpy)")
    return d


def check_fmu_tools() -> tuple[str, Path]:
    """The compiler and the header directory the FMU needs, checked before anything is generated.

    Returns
    -------
    (str, Path)
        Path of ``gcc`` and :func:`fmi_headers`.

    Raises
    ------
    SpecError
        Not an x86_64 Linux host, no ``gcc`` or no FMPy headers.
    """
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        raise SpecError(f"--fmu: the {PLATFORM} binary is built on an x86_64 Linux host only "
                        f"(this is {platform.system()} {platform.machine()})")
    cc = shutil.which("gcc")
    if cc is None:
        raise SpecError("--fmu: gcc not found (install the Debian package gcc)")
    return cc, fmi_headers()


def value_references(nz: int, nx: int) -> dict[str, int]:
    """The first value reference of each group: ``time``, ``z`` (nz), ``u`` (nz), ``status``, ``x`` (nx), ``engage``."""
    return {"time": 0, "z": 1, "u": 1 + nz, "status": 1 + 2 * nz, "x": 2 + 2 * nz, "engage": 2 + 2 * nz + nx}


def instantiation_token(header: bytes, source: bytes) -> str:
    """The ``instantiationToken``: a UUID (in braces) from the sha256 of the controller's ``.h`` and ``.c``."""
    digest = hashlib.sha256(hashlib.sha256(header).digest() + hashlib.sha256(source).digest()).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16], version=4)) + "}"


def _variables(m, vr: dict[str, int]) -> list[dict]:
    """The model variables of the modelDescription (attribute values escaped for XML)."""
    ftype = "Float64" if m.real == "double" else "Float32"
    out = [dict(type="Float64", name="time", vr=vr["time"], causality="independent", variability="continuous",
                initial=None, start=None, description=quoteattr("simulation time (s)"))]
    for i in range(m.nz):
        out.append(dict(type=ftype, name=f"z[{i}]", vr=vr["z"] + i, causality="input", variability="discrete",
                        initial=None, start="0", description=quoteattr(
                            f"measured position z[{i}], sampled at the step's start and held over it")))
    for i in range(m.nz):
        out.append(dict(type=ftype, name=f"u[{i}]", vr=vr["u"] + i, causality="output", variability="discrete",
                        initial="exact", start="0", description=quoteattr(
                            f"force u[{i}] of the last controller step, u_k of the sample at t_k (0 before the first)")))
    bits = ", ".join(f"{k} {v}" for k, v in m.status_bits.items())
    out.append(dict(type="UInt32", name="status", vr=vr["status"], causality="output", variability="discrete",
                    initial="exact", start="0", description=quoteattr(
                        f"OR of the status bits of the last doStep's controller steps ({bits})")))
    for j, state in enumerate(m.state_names):
        out.append(dict(type=ftype, name=f"x[{j}]", vr=vr["x"] + j, causality="local", variability="discrete",
                        initial="calculated", start=None,
                        description=quoteattr(f"controller state {state} after the last step")))
    out.append(dict(type="Boolean", name="engage", vr=vr["engage"], causality="input", variability="discrete",
                    initial=None, start="false", description=quoteattr(
                        f"the switch-on: a doStep that sees it turn true calls {m.name}_engage before its first "
                        "step (envelope.engage of manifest.json)")))
    return out


def fmu_files(manifest, header: bytes, source: bytes) -> dict[str, bytes]:
    """Every file of the FMU but its binary: path in the zip -> bytes.

    Parameters
    ----------
    manifest : ManifestDocument
        The generated directory's ``manifest.json``.
    header, source : bytes
        ``<name>.h`` and ``<name>.c`` as generated.

    Returns
    -------
    dict
        ``modelDescription.xml``, ``sources/buildDescription.xml``, ``sources/<name>_fmi3.c``,
        ``sources/<name>.h``, ``sources/<name>.c``.
    """
    from cpgdesign.design.documents.base import cpgdesign_version

    from .generate import template_environment

    name = manifest.name
    vr = value_references(manifest.nz, len(manifest.state_names))
    wrapper = f"{name}{WRAPPER_SUFFIX}"
    ctx = dict(version=cpgdesign_version(), name=name, NAME=name.upper(), real=manifest.real,
               dt=repr(float(manifest.dt)), token=instantiation_token(header, source), vr=vr,
               grid_tolerance=repr(GRID_TOLERANCE), max_steps=MAX_STEPS, sources=[wrapper, f"{name}.c"],
               variables=_variables(manifest, vr),
               description=quoteattr(f"cpgdesign controller {name} ({manifest.controller}, {manifest.real}, "
                                     f"dt = {manifest.dt!r} s): inputs z, outputs u and status"))
    env = template_environment()
    out = {path.format(name=name): env.get_template(template).render(ctx).encode("utf-8")
           for path, template in TEMPLATES.items()}
    out[f"sources/{name}.h"] = header
    out[f"sources/{name}.c"] = source
    return out


def fmu_build_command(cc: str, name: str, include: Path) -> list[str]:
    """The gcc command building ``<name>.so`` in ``sources/``.

    The flags are :data:`~cpgdesign.codegen.targets.FMU`'s: the host's strict C99 flags, a shared
    library exporting only the ``fmi3`` functions (``-fvisibility=hidden``; the FMI headers mark
    them visible), the FMI headers as system headers (``-isystem``: their own style is not
    checked), ``-lm``.
    """
    return [cc, *FMU.flags.split(), *FMU.shared_flags.split(), "-isystem", str(include), "-I", ".",
            "-o", f"{name}.so", f"{name}{WRAPPER_SUFFIX}", f"{name}.c", *FMU.libraries.split()]


def _build_binary(files: dict[str, bytes], name: str, cc: str, include: Path) -> tuple[bytes, str]:
    """Compile the sources of ``files`` into the FMU's shared library; its bytes and the compiler's warnings."""
    with tempfile.TemporaryDirectory(prefix="cpgdesign-fmu-") as tmp:
        src = Path(tmp)
        for path, data in files.items():
            if path.startswith("sources/"):
                (src / path.removeprefix("sources/")).write_bytes(data)
        cmd = fmu_build_command(cc, name, include)
        try:
            proc = subprocess.run(cmd, cwd=src, capture_output=True, text=True, timeout=TIMEOUT)
        except subprocess.TimeoutExpired:
            raise FmuBuildError(f"FMU binary: gcc timed out after {TIMEOUT:g} s") from None
        if proc.returncode != 0:
            raise FmuBuildError(f"FMU binary: {' '.join(cmd)} failed:\n{proc.stderr}")
        return (src / f"{name}.so").read_bytes(), proc.stderr


def _zip(path: Path, files: dict[str, bytes]) -> None:
    """A deterministic zip: modelDescription.xml first, then sorted paths, fixed timestamps and modes."""
    order = ["modelDescription.xml"] + sorted(p for p in files if p != "modelDescription.xml")
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in order:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            zf.writestr(info, files[name])


def write_fmu(gendir) -> list[Path]:
    """Write ``<name>.fmu`` into a directory :func:`~cpgdesign.codegen.generate.generate` wrote.

    Parameters
    ----------
    gendir : path
        Holds ``manifest.json``, ``<name>.h`` and ``<name>.c`` (the CLI passes its stage).

    Returns
    -------
    list of Path
        ``<name>.fmu`` and ``manifest.json`` (rewritten with its ``fmu`` record).

    Raises
    ------
    SpecError
        No gcc, no FMPy headers, not an x86_64 Linux host (:func:`check_fmu_tools`).
    FmuBuildError
        The binary did not compile.
    """
    from cpgdesign.design.documents.manifest import FmuReference, ManifestDocument

    cc, include = check_fmu_tools()
    d = Path(gendir)
    manifest = ManifestDocument.read(d / ManifestDocument.FILE)
    name = manifest.name
    header, source = (d / f"{name}.h").read_bytes(), (d / f"{name}.c").read_bytes()
    files = fmu_files(manifest, header, source)
    binary, _warnings = _build_binary(files, name, cc, include)
    files[f"binaries/{PLATFORM}/{name}.so"] = binary
    fmu = d / f"{name}.fmu"
    _zip(fmu, files)
    ref = FmuReference(file=fmu.name, sha256=hashlib.sha256(fmu.read_bytes()).hexdigest(), fmi_version="3.0",
                       instantiation_token=instantiation_token(header, source), platforms=[PLATFORM])
    mp = dataclasses.replace(manifest, fmu=ref).write(d / ManifestDocument.FILE)
    return [fmu, mp]

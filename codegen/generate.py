"""``generate``: a design plus codegen settings -> C sources, a Makefile and ``manifest.json``.

Written per controller ``<name>``:

* ``<name>.h``, ``<name>.c`` -- the C API of docs/c_api.md (templates
  ``controller.h.j2``, ``controller.c.j2``); the math is the CasADi step Function of
  :func:`cpgdesign.codegen.discrete.discrete_controller`, emitted by
  :func:`cpgdesign.codegen.emit.emit_function`;
* ``Makefile`` -- ``make`` builds ``lib<name>.so`` (for ctypes) and ``<name>.o`` on
  the host, ``make m4`` builds ``<name>_m4.o`` for a Cortex-M4F (``Makefile.j2``);
* ``manifest.json`` -- what was generated from what: name, controller, real, dt,
  substeps, nx, nz, u_max, the envelope (:class:`cpgdesign.codegen.discrete.Envelope`),
  the sampled-data certificate (``sampled_floquet_max``, ``sampled_certified``, ``sampled``:
  :mod:`cpgdesign.codegen.sampled`), for a float build the rounding bound
  (``float_rounding_bound``: :mod:`cpgdesign.codegen.rounding`), the files with their sha256,
  the design's sha256, tool versions.

Output is reproducible byte for byte (no timestamps, no absolute paths): only the
``tools`` entry of the manifest depends on the installed CasADi, Jinja2 and Python.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import platform
import textwrap
from functools import lru_cache
from importlib import resources
from pathlib import Path

import jinja2
import numpy as np

from cpgdesign.design.documents.base import cpgdesign_version
from cpgdesign.design.documents.manifest import (BuildFlags, DesignReference, EnvelopeRecord, FloatRoundingRecord,
                                                  SampledRecord)
from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import kind_of
from cpgdesign.design.models.controller import discrete_output

from .controllers import continuous_controller
from .discrete import CONFIRM, MARGINS_WHY, STATE_FIELDS, STATUS_BITS, DiscreteController, discrete_controller
from .emit import c_literal, emit_function
from .settings import ENVELOPE_OPTIONS, CodegenSettings
# the flags are the targets' (:mod:`cpgdesign.codegen.targets`), re-exported here
from .targets import CORTEX_M4F, HOST, HOST_FLAGS, M4_FLAGS, QEMU_MACHINE, WARNING_FLAGS

__all__ = ["generate", "design_source", "template_environment", "HOST_FLAGS", "M4_FLAGS", "WARNING_FLAGS",
           "tool_versions", "cpgdesign_version", "sampled_for", "rounding_for"]

#: MISRA C:2012 deviations and static-analysis record shipped beside the C (templates/misra_deviations.md.j2).
DEVIATIONS_FILE = "misra_deviations.md"

#: File name of the design's copy in the output directory (``verify GENDIR`` needs nothing else).
DESIGN_COPY = "design.json"


@lru_cache(maxsize=1)
def template_environment() -> jinja2.Environment:
    """The one Jinja2 environment of codegen (``StrictUndefined``, templates as package data)."""
    root = resources.files("cpgdesign.templates")

    def load(name: str):
        path = root / name
        if not path.is_file():
            return None
        return path.read_text(encoding="utf-8")

    return jinja2.Environment(loader=jinja2.FunctionLoader(load), undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True, autoescape=False)




def tool_versions() -> dict:
    """Versions of the tools generation depends on (recorded in ``manifest.json``)."""
    import casadi

    return {"cpgdesign": cpgdesign_version(), "casadi": casadi.__version__, "jinja2": jinja2.__version__,
            "python": platform.python_version()}


def design_source(design) -> tuple:
    """A design and the bytes codegen copies: from a document object, a dict, or the path of a ``design.json``.

    Returns
    -------
    doc : DesignDocument
    label : str
        File name for messages (``"design"`` for an object in memory).
    data : bytes
        The bytes of the design as it is copied into the output directory: the file's
        own bytes, or the document's JSON text for an object in memory.

    Raises
    ------
    SpecError
        Missing, unreadable, not JSON or not a valid design.json (naming the file and key).
    """
    from cpgdesign.design.documents import DesignDocument, load_design as read_design, parse_design

    if isinstance(design, dict):
        doc = parse_design(design, "design")
        return doc, "design", doc.text().encode("utf-8")
    if isinstance(design, DesignDocument):
        if design.source_path is not None:
            return design, str(design.source_path), design.source_path.read_bytes()
        return design, "design", design.text().encode("utf-8")
    doc = read_design(design)
    return doc, str(design), Path(design).read_bytes()


def _check_verified(doc, label: str, force: bool) -> bool:
    if not doc.verified and not force:
        raise SpecError(f"{label}: verified is false (use --force to generate anyway)")
    return doc.verified


def _param_lines(desc: dict, real: str) -> list[str]:
    lines = []
    for key, value in desc.get("params", {}).items():
        vals = value if isinstance(value, list) else [value]
        text = ", ".join(repr(float(v)) for v in vals)
        lines.append(f"{key} = {text}" if not isinstance(value, list) else f"{key} = [{text}]")
    return lines


def _state_fields(name: str, NAME: str, dc: DiscreteController) -> list[dict]:
    """The members of ``<name>_state`` (:data:`~cpgdesign.codegen.discrete.STATE_FIELDS`) as C declarations."""
    out = []
    for key, kind, length, comment in STATE_FIELDS:
        ctype = f"{name}_real" if kind == "real" else "int"
        decl = f"{ctype} {key}" + (f"[{NAME}_{length}]" if length else "")
        if key == "x":
            comment = f"{comment}: {', '.join(dc.state_names)}"
        out.append({"decl": decl, "comment": comment})
    return out


def _envelope_context(dc: DiscreteController, NAME: str) -> dict:
    """The envelope's macros, the header's lines about it and the .c tables' initialisers."""
    env, real = dc.envelope, dc.real
    macros, refs = [], {}
    tables = (("Z_MAX", env.z_max, "range |z[{i}]|"), ("DZ_MAX", env.dz_max, "jump of z[{i}] per sample"),
              ("DZ_NOISE", env.dz_noise, "the jump test's allowance for the noise of z[{i}]"),
              ("OFFSET_MAX", env.offset_max, "bound of the running mean of z[{i}] (0: no offset test)"),
              ("X_MAX", env.x_max, "bound |x[{i}]| ({s})"))
    for key, values, what in tables:
        refs[key] = []
        for i, v in enumerate(values):
            s = dc.state_names[i] if key == "X_MAX" else ""
            macros.append((key, i, c_literal(float(v), real, key.lower()), what.format(i=i, s=s)))
            refs[key].append(f"{NAME}_{key}_{i}")
    notes = env.notes

    def vals(a):
        return "{" + ", ".join(repr(float(v)) for v in a) + "}"

    source = dc.continuous.orbit.source if dc.continuous.orbit is not None else "none (every bound given)"
    lines = [f"design orbit: {source}",
             f"z_max = {vals(env.z_max)}: {notes['z_max']}",
             f"dz_max = {vals(env.dz_max)}: {notes['dz_max']}",
             f"sensor_noise = {vals(env.sensor_noise)}: {notes['sensor_noise']}",
             f"dz_noise = {vals(env.dz_noise)}: {notes['dz_noise']}",
             f"x_max = {vals(env.x_max)}: {notes['x_max']}",
             f"du_max = {env.du_max!r}: {notes['du_max']}",
             f"reject_limit = {env.reject_limit}: {notes['reject_limit']}",
             f"stuck_limit = {env.stuck_limit}: {notes['stuck_limit']}",
             f"stuck_force = {env.stuck_force!r}: {notes['stuck_force']}",
             f"offset_max = {vals(env.offset_max)}: {notes['offset_max']}",
             f"offset_time = {env.offset_time!r} s: {notes['offset_time']}",
             f"offset_rate = {env.offset_rate!r}: {notes['offset_rate']}",
             f"offset_arm = {notes['offset_arm']}",
             f"fault_ramp = {env.fault_ramp} samples ({env.fault_ramp_s!r} s): {notes['fault_ramp']}"]
    forced = dc.continuous.forced_floquet_max
    if forced is not None and forced > 0 and dc.continuous.orbit is not None:
        T = 2 * np.pi / dc.continuous.orbit.omega
        if abs(math.log(forced)) > 1e-12:
            n_e = 1.0 / abs(math.log(forced))
            lines.append(f"forced (open-loop) multiplier of x_d in (10) alone: {forced:.4g} per period: driven by z_d "
                         + ("alone the RIO leaves x_d (unstable), its drift grows e-fold every " if forced > 1 else
                            "alone the RIO converges to x_d, a deviation decays e-fold every ")
                         + f"{n_e:.3g} periods ({n_e * T:.3g} s); the state stays within x_max either way")
    if len(env.given) < len(ENVELOPE_OPTIONS):
        lines.append(MARGINS_WHY)
    wrapped = []
    for line in lines:  # the header's comment: lines of at most ~100 characters, continuations indented
        wrapped += textwrap.wrap(line, width=92, subsequent_indent="  ", break_long_words=False,
                                 break_on_hyphens=False)
    return dict(envelope_macros=macros, acsl_x_max=[acsl_exact(v, real) for v in env.x_max],
                z_max_refs=refs["Z_MAX"], dz_max_refs=refs["DZ_MAX"],
                dz_noise_refs=refs["DZ_NOISE"], offset_max_refs=refs["OFFSET_MAX"],
                offset_rate=c_literal(env.offset_rate, real, "offset_rate"), offset_arm=env.offset_arm,
                x_max_refs=refs["X_MAX"], envelope_lines=wrapped,
                du_max=c_literal(env.du_max, real, "du_max"), reject_limit=env.reject_limit,
                confirm=CONFIRM, stuck_limit=env.stuck_limit, stuck_force=c_literal(env.stuck_force, real, "stuck_force"),
                fault_ramp=env.fault_ramp, fault_ramp_s=repr(env.fault_ramp_s), offset_time=f"{env.offset_time:.6g}")


def acsl_exact(value: float, real: str) -> str:
    """The exact value of the C constant :func:`~cpgdesign.codegen.emit.c_literal` emits for ``value``, as a hexadecimal
    literal (``0x1.ff9592p-3``): in the header's ACSL contracts a bound is a real number, and a decimal is not the
    constant the C compares with (nor is a cast of it, which Frama-C's EVA evaluates as an interval)."""
    exact = float(np.float32(value)) if real == "float" else float(value)
    return exact.hex()


def _engage_text(dc: DiscreteController) -> str:
    """The header's sentence on what ``<name>_engage`` does for this design (and why)."""
    forced = dc.continuous.forced_floquet_max
    if dc.engage_keeps_state:
        return (f"{dc.name.upper()}_ENGAGE_KEEPS_STATE 1: the state is kept, the soft start and the slew limit "
                f"start again from 0 force: stepped with its force off, the RIO driven by z converges to the "
                f"orbit (forced multiplier {forced:.4g} < 1 per period), so its force is the orbit's at once.  "
                f"Keep calling {dc.name}_step while the force is off.")
    why = ("the RIO driven by z alone drifts from the orbit (forced multiplier "
           f"{forced:.4g} >= 1 per period)" if forced is not None and kind_of(dc.controller).engage_keeps_state
           else "the controller is started from its initial state when its force is applied")
    return f"{dc.name.upper()}_ENGAGE_KEEPS_STATE 0: as {dc.name}_init (FAULT excepted): {why}."


def _render(dc: DiscreteController, ctx: dict) -> dict[str, str]:
    env = template_environment()
    real = dc.real
    body = emit_function(dc.step_function, real, ("x", "z"), ("x_next", "u"))
    tanh = "tanh" if real == "double" else "tanhf"  # given an ACSL contract for Frama-C when called (controller.c.j2)
    tanh = tanh if any(f"= {tanh}(" in ln for ln in body.lines) else ""
    NAME = dc.name.upper()
    common = dict(
        ctx,
        name=dc.name, NAME=NAME, real=real, controller=dc.controller, description=dc.continuous.description,
        dt=c_literal(dc.dt, real, "--dt"), dt_text=repr(dc.dt), nx=dc.nx, nz=dc.nz, substeps=dc.substeps,
        u_max=c_literal(dc.u_max, real, "u_max"), acsl_u_max=acsl_exact(dc.u_max, real), zero=c_literal(0.0, real),
        one=c_literal(1.0, real),
        status_bits=list(STATUS_BITS.items()), state_names=list(dc.state_names),
        param_lines=_param_lines(dc.continuous.description, real),
        state_fields=_state_fields(dc.name, NAME, dc), fabs="fabs" if real == "double" else "fabsf",
        **_envelope_context(dc, NAME), engage_keeps_state=dc.engage_keeps_state,
        offset_needs_force=dc.offset_needs_force, tanh=tanh,
        engage_lines=textwrap.wrap(_engage_text(dc), width=92, break_long_words=False, break_on_hyphens=False),
        output_text=("the state at the start of the sample, before the state advances"
                     if discrete_output(dc.controller) == "start" else
                     "the state at the end of the sample (x_next: no loop delay, docs/c_api.md)"),
    )
    x0 = [(c_literal(v, real, "initial state"), s) for v, s in zip(dc.x0, dc.state_names)]
    return {
        f"{dc.name}.h": env.get_template("controller.h.j2").render(common),
        f"{dc.name}.c": env.get_template("controller.c.j2").render(
            common, x0=x0, body=list(body.lines), n_work=body.n_work, n_instructions=body.n_instructions,
            n_operations=body.n_operations, function_name=dc.step_function.name()),
        "Makefile": env.get_template("Makefile.j2").render(
            common, host_flags=HOST.flags, shared_flags=HOST.shared_flags, libraries=HOST.libraries,
            arm_cc=CORTEX_M4F.compiler, m4_flags=CORTEX_M4F.flags),
        DEVIATIONS_FILE: env.get_template("misra_deviations.md.j2").render(common),
        **_cmake_files(dc, env, common),
    }


#: SysTick clock of QEMU's mps2-an386 (the core clock), the example's default ``CPU_HZ``.
EXAMPLE_CPU_HZ = 25_000_000


def cmake_file_names(name: str) -> tuple:
    """The CMake package's files in GENDIR (flat, like every generated file): CMakeLists.txt, the package
    config template, the Cortex-M4F toolchain file and the bare-metal example's main, startup and linker script."""
    return ("CMakeLists.txt", f"{name}Config.cmake.in", "arm-none-eabi-cortex-m4f.cmake", f"{name}_example.c",
            f"{name}_example_startup.c", f"{name}_example.ld")


def _cmake_files(dc: DiscreteController, env, common: dict) -> dict:
    """The CMake package (issue: where users put the controller): a static library ``<name>::<name>``
    with an installed package config, a toolchain file and a SysTick example for the Cortex-M4F."""
    real = dc.real
    orbit = dc.continuous.orbit
    amp = [float(v) for v in (orbit.amplitude if orbit is not None else np.zeros(dc.nz))]
    omega = float(orbit.omega) if orbit is not None else 0.0
    arch = " ".join(t for t in CORTEX_M4F.flags.split() if not t.startswith(("-std", "-O", "-W")))
    steps = int(min(1000, max(20, round(0.25 / dc.dt))))
    version = common["version"]
    numeric = ".".join((version.split("+")[0].split(".") + ["0", "0", "0"])[:3])
    ctx = dict(common, cmake_version=numeric if all(p.isdigit() for p in numeric.split(".")) else "0.0.0",
               warning_flags=WARNING_FLAGS, arm_cc=CORTEX_M4F.compiler, m4_arch=arch,
               amplitudes=", ".join(c_literal(a, real, "amplitude") for a in amp),
               omega_literal=c_literal(omega, real, "omega"), omega_text=repr(omega), example_steps=steps,
               cpu_hz=EXAMPLE_CPU_HZ, machine=QEMU_MACHINE, memory=CORTEX_M4F.memory,
               sin="sin" if real == "double" else "sinf")
    names = cmake_file_names(dc.name)
    templates = ("CMakeLists.txt.j2", "cmake_config.cmake.in.j2", "cmake_toolchain_m4.cmake.j2", "cmake_example.c.j2",
                 "cmake_example_startup.c.j2", "cmake_example.ld.j2")
    return {n: env.get_template(t).render(ctx) for n, t in zip(names, templates)}


def sampled_for(doc, design_bytes: bytes, dc: DiscreteController):
    """The sampled-data certificate of ``dc`` (cached per design bytes, or per world and step (:func:`_world_key`),
    and the settings that change the step).

    Parameters
    ----------
    doc : DesignDocument
    design_bytes : bytes
        The design file's bytes (the cache key without a :func:`_world_key`, with ``dc``'s sample time, substeps and
        envelope).
    dc : DiscreteController

    Returns
    -------
    SampledCertificate or None
        With the default ``compensation_tol`` (the caller replaces it).
    """
    from .sampled import sampled_certificate, sampled_world

    env = dc.envelope
    world = sampled_world(doc)
    inputs = _world_key(world, dc)
    key = (inputs or hashlib.sha256(design_bytes).hexdigest(), dc.dt, dc.substeps, dc.u_max, tuple(env.z_max),
           tuple(env.dz_max), tuple(env.x_max), env.du_max)
    if key not in _SAMPLED_CACHE:
        if len(_SAMPLED_CACHE) >= 16:
            _SAMPLED_CACHE.pop(next(iter(_SAMPLED_CACHE)))
        _SAMPLED_CACHE[key] = sampled_certificate(doc, dc, world)
    return _SAMPLED_CACHE[key]


def _world_key(world, dc) -> str | None:
    """What the certificate of ``dc`` reads besides the envelope, hashed, when it is all numbers: every field
    of the world (arrays to the bit) and the step at ``dt`` serialized (every constant to the bit).

    None (the design file's bytes are the key): no world, or a world with a function in it (the RIO kinds'
    forcing and target), or a sample time the certificate brackets (it takes other steps than ``dc``'s).
    """
    if world is None or not world.autonomous:
        return None
    h = hashlib.sha256(dc.step_at(dc.dt).serialize().encode())
    for f in dataclasses.fields(world):
        v = getattr(world, f.name)
        if isinstance(v, np.ndarray):
            h.update(f"{f.name}:{v.dtype.str}{v.shape}:".encode() + np.ascontiguousarray(v).tobytes())
        elif v is None or isinstance(v, (bool, int, str)) or (isinstance(v, float) and not math.isnan(v)):
            h.update(f"{f.name}:{type(v).__name__}:{v!r};".encode())
        else:
            return None
    return h.hexdigest()


def rounding_for(sampled, dc: DiscreteController):
    """The float rounding bound of ``dc`` in its sampled loop (:mod:`cpgdesign.codegen.rounding`), cached.

    Parameters
    ----------
    sampled : SampledCertificate or None
    dc : DiscreteController

    Returns
    -------
    RoundingBound or None
        None for a double build or without a certificate.
    """
    from .rounding import rounding_bound

    if sampled is None or dc.real != "float":
        return None
    key = (id(sampled), dc.dt, dc.substeps)
    if key not in _ROUNDING_CACHE or _ROUNDING_CACHE[key][0] is not sampled:
        if len(_ROUNDING_CACHE) >= 16:
            _ROUNDING_CACHE.pop(next(iter(_ROUNDING_CACHE)))
        _ROUNDING_CACHE[key] = (sampled, rounding_bound(sampled, dc))
    return _ROUNDING_CACHE[key][1]


#: Rounding bounds already computed in this process, per certificate (kept alive with it).
_ROUNDING_CACHE: dict = {}


#: Sampled-data certificates already computed in this process (a run of the tests generates the
#: same design for double and float, which share the certificate), by the design file's bytes or, for an
#: autonomous world of numbers only, by what the certificate reads (:func:`_world_key`).
_SAMPLED_CACHE: dict = {}


def _envelope_record(dc) -> EnvelopeRecord:
    """The manifest's ``envelope`` of a discrete controller (JSON types)."""
    return EnvelopeRecord(
        z_max=[float(v) for v in dc.envelope.z_max], dz_max=[float(v) for v in dc.envelope.dz_max],
        sensor_noise=[float(v) for v in dc.envelope.sensor_noise],
        dz_noise=[float(v) for v in dc.envelope.dz_noise],
        x_max=[float(v) for v in dc.envelope.x_max], u_max=dc.u_max, du_max=dc.envelope.du_max,
        reject_limit=dc.envelope.reject_limit, fault_ramp_s=dc.envelope.fault_ramp_s,
        stuck_limit=dc.envelope.stuck_limit, stuck_force=dc.envelope.stuck_force,
        offset_max=[float(v) for v in dc.envelope.offset_max], offset_time=dc.envelope.offset_time,
        offset_rate=dc.envelope.offset_rate, offset_arm_samples=dc.envelope.offset_arm,
        fault_ramp_samples=dc.envelope.fault_ramp, given=list(dc.envelope.given),
        soft_start_periods=getattr(dc.envelope, "soft_start_periods", None),
        soft_start_samples=getattr(dc.envelope, "soft_start", None),
        engage="keep_state" if dc.engage_keeps_state else "init")


def generate(design, out_dir, settings: CodegenSettings | None = None, force: bool = False,
             sampled=None) -> list[Path]:
    """Generate the C controller of a design into ``out_dir``, with a copy of the design.

    Parameters
    ----------
    design : dict or path
        A parsed ``design.json`` or its path (``controller`` a kind of :data:`cpgdesign.design.kinds.KINDS`).
    out_dir : path
        Directory to write into (created if missing; files of the same name replaced).
    settings : CodegenSettings, optional
        Default ``CodegenSettings()`` (double, 1 ms).
    force : bool
        Generate from a design whose ``verified`` is false.
    sampled : SampledCertificate, optional
        The sampled-data certificate of these settings, if already computed
        (:func:`cpgdesign.codegen.sampled.sampled_certificate`); computed otherwise.

    Returns
    -------
    list of Path
        The files written: ``<name>.h``, ``<name>.c``, ``Makefile``, ``design.json`` (the design's
        bytes, as read), ``manifest.json``.

    Raises
    ------
    SpecError
        Bad or unverified design, bad settings (one line naming the file, key or option).
    """
    from cpgdesign.design.documents import ManifestDocument

    settings = CodegenSettings() if settings is None else settings
    doc, label, design_bytes = design_source(design)
    design_sha = hashlib.sha256(design_bytes).hexdigest()
    verified = _check_verified(doc, label, force)
    cont = continuous_controller(doc, label)
    dc = discrete_controller(cont, settings, label)
    if sampled is None:
        sampled = sampled_for(doc, design_bytes, dc)
    rounding = rounding_for(sampled, dc)
    sampled = None if sampled is None else dataclasses.replace(sampled, compensation_tol=settings.compensation_tol)
    version = cpgdesign_version()
    design_file = DESIGN_COPY
    files = _render(dc, {"version": version, "design_file": design_file, "design_sha256": design_sha})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for fname, text in files.items():
        p = out / fname
        p.write_text(text, encoding="utf-8", newline="\n")
        written.append(p)
    copy = out / DESIGN_COPY
    copy.write_bytes(design_bytes)
    manifest = ManifestDocument(
        name=dc.name, controller=dc.controller, schema_version=ManifestDocument.SCHEMA_VERSION, real=dc.real,
        dt=dc.dt, substeps=dc.substeps, nx=dc.nx, nz=dc.nz, u_max=dc.u_max, fastest_rate=dc.rho,
        state_names=list(dc.state_names), x0=[float(v) for v in dc.x0], status_bits=dict(STATUS_BITS),
        envelope=_envelope_record(dc),
        sampled_floquet_max=None if sampled is None else sampled.floquet_max,
        sampled_certified=None if sampled is None else sampled.certified,
        sampled=None if sampled is None else SampledRecord(**sampled.record()),
        float_rounding_bound=None if rounding is None else FloatRoundingRecord(**rounding.record()),
        design=DesignReference(file=design_file, sha256=design_sha, verified=verified),
        files={p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in written},
        build=BuildFlags(host=HOST_FLAGS, cortex_m4=M4_FLAGS, shared_library=f"lib{dc.name}.so"),
        tools=tool_versions(),
    )
    mp = manifest.write(out / ManifestDocument.FILE)
    return written + [copy, mp]

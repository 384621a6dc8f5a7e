"""What ``verify`` checks of the envelope and of the records around the C, beyond the hashes (issue 20).

The hashes of :mod:`~cpgdesign.verification.trust` keep a file from changing behind the
manifest's back, but the manifest itself carries them: a header edited together with its
sha256 in the manifest, or an edited manifest, passed.  These checks close that:

* :func:`check_listed_files`: ``files`` names every file codegen writes for the controller
  (:func:`generated_file_names`), so none of them can be replaced by dropping its entry;
* :func:`check_design_file`: ``design.file`` is a plain file name inside GENDIR;
* :func:`check_build_flags`: ``build`` records the toolkit's own compile flags (an appended
  ``-ffast-math`` breaks the non-finite checks the envelope relies on);
* :func:`check_envelope_defines`: every envelope define of the header equals the manifest's
  ``envelope`` (``Z_MAX_i``, ``DZ_MAX_i``, ``DZ_NOISE_i``, ``X_MAX_j``, ``DU_MAX``,
  ``REJECT_LIMIT``, ``STUCK_LIMIT``, ``STUCK_FORCE``, ``FAULT_RAMP``, ``SOFT_START``);
* :func:`check_envelope_derivation`: the manifest's ``envelope`` is what codegen derives from
  the design for the bounds it does not list as ``given`` (codegen's derivation recomputed);
* :func:`certificate_failures`: ``design.verified`` and ``sampled_certified`` are true, or the
  run fails (exit 3) naming the record.

Each check but the last is a :class:`~cpgdesign.design.errors.SpecError` (exit 2), one line
naming the file and the key.
"""

from __future__ import annotations

import math
from pathlib import PurePosixPath, PureWindowsPath

import numpy as np

from cpgdesign.design.errors import SpecError

from .build import Manifest
from .trust import _LITERAL_RTOL, HeaderInfo, _int_define, _real_define

__all__ = ["check_records", "generated_file_names", "check_listed_files", "check_design_file", "check_build_flags",
           "check_envelope_defines", "check_envelope_derivation", "certificate_failures"]

#: Relative tolerance of a recomputed envelope bound against the manifest's (the derived bounds are stated
#: to 6 significant digits, so the same derivation gives the same numbers; 1e-9 absorbs nothing else).
DERIVATION_RTOL = 1e-9


def generated_file_names(name: str) -> list[str]:
    """Every file codegen writes for controller ``name`` besides ``manifest.json`` and the design copy."""
    from cpgdesign.codegen.generate import DEVIATIONS_FILE, cmake_file_names

    return [f"{name}.h", f"{name}.c", "Makefile", DEVIATIONS_FILE, *cmake_file_names(name)]


def check_listed_files(m: Manifest) -> None:
    """``manifest.json`` ``files`` lists every file codegen writes (each then hashed by ``check_files``)."""
    missing = [f for f in generated_file_names(m.name) if f not in m.document.files]
    if missing:
        raise SpecError(f"{m.gendir / 'manifest.json'}: files: {', '.join(missing)} not listed (codegen lists and "
                        "hashes every file it writes; edited? generate it again)")


def check_design_file(m: Manifest) -> None:
    """``design.file`` names a file in GENDIR itself: no directory part, not absolute, not ``..``."""
    f = m.design_file
    if f is None:
        return
    plain = (f not in ("", ".", "..") and PurePosixPath(f).name == f and PureWindowsPath(f).name == f)
    if not plain:
        raise SpecError(f"{m.gendir / 'manifest.json'}: design.file {f!r} is not a file name in {m.gendir} "
                        "(codegen writes the design's copy next to the manifest)")


def check_build_flags(m: Manifest) -> None:
    """``build.host`` and ``build.cortex_m4`` are the toolkit's flags (``codegen/targets.py``)."""
    from cpgdesign.codegen.targets import HOST_FLAGS, M4_FLAGS

    b = m.document.build
    for key, value, own in (("host", b.host, HOST_FLAGS), ("cortex_m4", b.cortex_m4, M4_FLAGS)):
        if value != own:
            raise SpecError(f"{m.gendir / 'manifest.json'}: build.{key} is {value!r}, not the toolkit's flags "
                            f"{own!r} (edited? generate it again)")


def _close(a: float, b: float, rtol: float) -> bool:
    return math.isclose(float(a), float(b), rel_tol=rtol, abs_tol=0.0)


def check_envelope_defines(m: Manifest, info: HeaderInfo) -> None:
    """Every envelope define of the header equals the manifest's ``envelope`` (module notes)."""
    env, NAME, h = m.document.envelope, m.name.upper(), m.header
    mp = m.gendir / "manifest.json"
    rtol = _LITERAL_RTOL[m.real]
    reals = [(f"Z_MAX_{i}", v, f"envelope.z_max[{i}]") for i, v in enumerate(env.z_max)]
    reals += [(f"DZ_MAX_{i}", v, f"envelope.dz_max[{i}]") for i, v in enumerate(env.dz_max)]
    reals += [(f"DZ_NOISE_{i}", v, f"envelope.dz_noise[{i}]") for i, v in enumerate(env.dz_noise or [])]
    reals += [(f"X_MAX_{j}", v, f"envelope.x_max[{j}]") for j, v in enumerate(env.x_max)]
    reals += [("DU_MAX", env.du_max, "envelope.du_max")]
    if env.stuck_force is not None:
        reals.append(("STUCK_FORCE", env.stuck_force, "envelope.stuck_force"))
    reals += [(f"OFFSET_MAX_{i}", v, f"envelope.offset_max[{i}]") for i, v in enumerate(env.offset_max or [])]
    if env.offset_rate is not None:
        reals.append(("OFFSET_RATE", env.offset_rate, "envelope.offset_rate"))
    if env.soft_start_samples:  # the rate is the toolkit's rule of the samples (codegen/envelope.py)
        from cpgdesign.codegen.discrete import SOFT_START_TIME_CONSTANTS

        reals.append(("SOFT_START_RATE", SOFT_START_TIME_CONSTANTS / env.soft_start_samples,
                      f"envelope.soft_start_samples ({SOFT_START_TIME_CONSTANTS:g} / samples)"))
    for key, value, where in reals:
        got = _real_define(info, key)
        if got is None:
            raise SpecError(f"{h}: no '#define {NAME}_{key}' ({mp} {where} = {value!r})")
        if not isinstance(got, float) or not _close(got, value, rtol):
            raise SpecError(f"{h}: {NAME}_{key} is {got} but {mp} {where} is {value!r} (edited? generate it again)")
    ints = [("REJECT_LIMIT", env.reject_limit, "envelope.reject_limit"),
            ("FAULT_RAMP", env.fault_ramp_samples, "envelope.fault_ramp_samples")]
    if env.stuck_limit is not None:
        from cpgdesign.codegen.discrete import CONFIRM

        ints += [("STUCK_LIMIT", env.stuck_limit, "envelope.stuck_limit"), ("CONFIRM", CONFIRM, "(the toolkit's) CONFIRM")]
    if env.soft_start_samples is not None:
        ints.append(("SOFT_START", env.soft_start_samples, "envelope.soft_start_samples"))
    if env.offset_arm_samples is not None:
        ints.append(("OFFSET_ARM", env.offset_arm_samples, "envelope.offset_arm_samples"))
    for key, value, where in ints:
        got = _int_define(info, key)
        if got is None:
            raise SpecError(f"{h}: no '#define {NAME}_{key}' ({mp} {where} = {value!r})")
        if got != value:
            raise SpecError(f"{h}: {NAME}_{key} is {got} but {mp} {where} is {value!r} (edited? generate it again)")


def check_envelope_derivation(m: Manifest, doc, label: str) -> None:
    """The manifest's ``envelope`` is codegen's derivation from the design for every bound not ``given``.

    Parameters
    ----------
    m : Manifest
    doc : DesignDocument
        The design GENDIR was generated from (its copy, checked by sha256).
    label : str
        The design's file, for the message.
    """
    from cpgdesign.codegen import CodegenSettings, discrete_controller
    from cpgdesign.codegen.settings import ENVELOPE_OPTIONS

    env, mp = m.document.envelope, m.gendir / "manifest.json"
    recorded = CodegenSettings.from_manifest(m.document)
    given = set(env.given or [])
    keep = {k: getattr(recorded, k) for k in ENVELOPE_OPTIONS if k in given}
    for k in ("sensor_noise", "stuck_limit", "offset_max", "offset_time"):  # a C from before the test: as given
        if getattr(env, k) is None:
            keep[k] = getattr(recorded, k)
    settings = CodegenSettings(real=m.real, dt=m.dt, substeps=m.substeps, u_max=m.u_max, **keep)
    derived = discrete_controller(doc, settings, label).envelope
    pairs = [("z_max", env.z_max, derived.z_max), ("dz_max", env.dz_max, derived.dz_max),
             ("x_max", env.x_max, derived.x_max), ("du_max", [env.du_max], [derived.du_max]),
             ("fault_ramp_s", [env.fault_ramp_s], [derived.fault_ramp_s])]
    if env.sensor_noise is not None:
        pairs += [("sensor_noise", env.sensor_noise, derived.sensor_noise),
                  ("dz_noise", env.dz_noise or [], derived.dz_noise)]
    if env.stuck_force is not None:
        pairs.append(("stuck_force", [env.stuck_force], [derived.stuck_force]))
    if env.offset_max is not None:
        pairs += [("offset_max", env.offset_max, derived.offset_max),
                  ("offset_time", [env.offset_time], [derived.offset_time]),
                  ("offset_rate", [env.offset_rate], [derived.offset_rate])]
    if env.soft_start_periods is not None:
        pairs.append(("soft_start_periods", [env.soft_start_periods], [derived.soft_start_periods]))
    for key, got, want in pairs:
        got, want = np.atleast_1d(np.asarray(got, dtype=float)), np.atleast_1d(np.asarray(want, dtype=float))
        if got.shape != want.shape or not all(_close(a, b, DERIVATION_RTOL) for a, b in zip(got, want)):
            raise SpecError(f"{mp}: envelope.{key} is {got.tolist()} but codegen derives {want.tolist()} from "
                            f"{label} (edited? generate it again, or give the bound as a codegen option)")
    ints = [("reject_limit", env.reject_limit, derived.reject_limit),
            ("fault_ramp_samples", env.fault_ramp_samples, derived.fault_ramp)]
    if env.stuck_limit is not None:
        ints.append(("stuck_limit", env.stuck_limit, derived.stuck_limit))
    if env.soft_start_samples is not None:
        ints.append(("soft_start_samples", env.soft_start_samples, derived.soft_start))
    if env.offset_arm_samples is not None:
        ints.append(("offset_arm_samples", env.offset_arm_samples, derived.offset_arm))
    for key, got, want in ints:
        if got != want:
            raise SpecError(f"{mp}: envelope.{key} is {got} but codegen derives {want} from {label} (edited? "
                            "generate it again, or give the bound as a codegen option)")


def certificate_failures(m: Manifest) -> list[str]:
    """The certificate records that are not true: each a failed check of the run (``verify.json`` ``failed``)."""
    out = []
    d = m.document
    if d.design.verified is not True:
        out.append("manifest: design.verified is false: the C was generated with --force from a design whose "
                   "certificate fails")
    if d.sampled_certified is not True:
        out.append(f"manifest: sampled_certified is {d.sampled_certified!r}: the sampled-data certificate of the "
                   "shipped step does not hold")
    return out


def check_records(m: Manifest, info: HeaderInfo) -> None:
    """The checks of the module notes that need only GENDIR: listed files, design file, build flags, defines."""
    check_listed_files(m)
    check_design_file(m)
    check_build_flags(m)
    check_envelope_defines(m, info)

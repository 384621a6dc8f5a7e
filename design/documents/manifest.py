"""``manifest.json``: what ``cpgdesign codegen`` generated, from which design, with which settings.

``verify`` reads a generated directory only through :class:`ManifestDocument`: the
design copy's and every generated file's sha256 are checked against it before anything
is built (nothing downstream trusts an edited file).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from cpgdesign.design.documents.base import Document, Record, key
from cpgdesign.design.documents.precision import BOUND, C_NUMBERS, EXACT, FIGURE
from cpgdesign.design.documents.design import NAME_SCHEMA
from cpgdesign.design.kinds import KINDS

__all__ = ["ManifestDocument", "DesignReference", "BuildFlags", "EnvelopeRecord", "SampledRecord",
           "FloatRoundingRecord", "FmuReference"]

_SHA = {"pattern": "^[0-9a-f]{64}$"}


@dataclass(frozen=True, kw_only=True)
class DesignReference(Record):
    """The design the code was generated from."""

    file: str = key("file name of the design's copy, next to manifest.json (older manifests: the parent's)")
    sha256: str = key("sha256 of that file's bytes", **_SHA)
    verified: bool = key("the design's verified flag when the code was generated")


@dataclass(frozen=True, kw_only=True)
class FmuReference(Record):
    """The FMI 3.0 co-simulation FMU of ``codegen --fmu`` (docs/fmu.md)."""

    file: str = key("file name of the FMU, next to manifest.json (<name>.fmu)")
    sha256: str = key("sha256 of that file's bytes", **_SHA)
    fmi_version: str = key("FMI version of its modelDescription.xml", enum=["3.0"])
    instantiation_token: str = key("its instantiationToken (from the sha256 of the controller's .h and .c)")
    platforms: list[str] = key("the binaries/ it holds (FMI platform tuples)")


@dataclass(frozen=True, kw_only=True)
class BuildFlags(Record):
    """Compiler flags the Makefile uses."""

    host: str = key("host compile flags")
    cortex_m4: str = key("Cortex-M4F compile flags")
    shared_library: str = key("host shared library the Makefile builds (for ctypes)")


@dataclass(frozen=True, kw_only=True)
class EnvelopeRecord(Record):
    """The bounds compiled into the step (docs/c_api.md): derived from the design orbit unless given."""

    PRECISION: ClassVar = C_NUMBERS  # the header's own numbers (verify re-derives them from design.json)

    z_max: list[float] = key("per DOF: a sample with |z_i| > z_max_i is rejected (6 x the orbit's amplitude)",
                             items={"type": "number", "exclusiveMinimum": 0})
    dz_max: list[float] = key("per DOF: a sample farther than dz_max_i x (rejected in a row + 1) + dz_noise_i "
                              "from the last accepted one is rejected (6 x the orbit's speed x dt)",
                              items={"type": "number", "exclusiveMinimum": 0})
    sensor_noise: list[float] | None = key("per DOF: the sensor noise the jump test allows for (standard deviation, "
                                           "units of z; 5 % of the orbit's amplitude unless given; older manifests: "
                                           "none)", optional=True, items={"type": "number", "minimum": 0})
    dz_noise: list[float] | None = key("per DOF: the jump test's noise allowance, 5 x sensor_noise (older "
                                       "manifests: none)", optional=True, items={"type": "number", "minimum": 0})
    x_max: list[float] = key("per state: a new state with |x_j| > x_max_j raises FAULT (6 x the orbit's peak)",
                             items={"type": "number", "exclusiveMinimum": 0})
    u_max: float = key("output saturation |u_i| <= u_max (as the top-level u_max)", exclusiveMinimum=0)
    du_max: float = key("output slew |u_i(k) - u_i(k-1)| <= du_max per sample (the design's default u_max x "
                        "fastest_rate x dt)",
                        exclusiveMinimum=0)
    reject_limit: int = key("FAULT after more than this many rejected samples of a z_i in a row", minimum=0)
    stuck_limit: int | None = key("FAULT (SENSOR_STUCK) after more than this many repeats in a row of a z_i, counted "
                                  "from a sample with |last u| >= stuck_force (0: off; older manifests: none)",
                                  optional=True, minimum=0)
    stuck_force: float | None = key("the force above which the stuck test starts counting (1/4 of the orbit's "
                                    "largest force)", optional=True, minimum=0)
    offset_max: list[float] | None = key("per DOF: FAULT (SENSOR_OFFSET) when the running mean of z_i leaves "
                                         "|mean| <= offset_max_i (1/2 of the orbit's amplitude unless given; 0: off; "
                                         "older manifests: none)", optional=True, items={"type": "number", "minimum": 0})
    offset_time: float | None = key("time constant (s) of each of the running mean's two first-order stages "
                                    "(10 / omega unless given)", optional=True, exclusiveMinimum=0)
    offset_rate: float | None = key("1 - exp(-dt / offset_time): the stages' gain per sample", optional=True,
                                    minimum=0)
    offset_arm_samples: int | None = key("samples after init or engage before the offset test runs (the soft start, "
                                         "or 20 design periods for an AHO)", optional=True, minimum=0)
    fault_ramp_s: float = key("time (s) the force ramps linearly to 0 after FAULT (1/4 of the design period)",
                              exclusiveMinimum=0)
    fault_ramp_samples: int = key("samples of that ramp, round(fault_ramp_s / dt), at least 1", minimum=1)
    given: list[str] = key("the bounds given as codegen options (the others derived)")
    soft_start_periods: float | None = key("soft start: design periods over which the force is ramped up after "
                                           "<name>_init (0: none; older manifests: none)", optional=True,
                                           minimum=0)
    soft_start_samples: int | None = key("samples of the soft start (0: none)", optional=True, minimum=0)
    engage: str | None = key("what <name>_engage does at switch-on: keep_state (the RIO's state kept, the soft "
                             "start and the slew limit from 0 force; a forced-stable RIO) or init (as <name>_init, "
                             "FAULT excepted); older manifests: init", optional=True, enum=["keep_state", "init"])


@dataclass(frozen=True, kw_only=True)
class SampledRecord(Record):
    """The sampled-data certificate of the generated step (docs/c_api.md): plant and human continuous, zero-order hold."""

    method: str = key("what was computed")
    world: str = key("the plant and human the generated step was closed with")
    dt_certified: list[float] = key("the sample times certified: dt itself, or the two commensurate ones T/N that "
                                    "bracket it", items={"type": "number", "exclusiveMinimum": 0})
    samples_per_period: list[int] = key("N of each certified sample time", items={"type": "integer", "minimum": 1})
    floquet_max_per_dt: list[float | None] = key("largest |multiplier| at each certified sample time (null: no "
                                                 "orbit)")
    tolerance: float | None = key("bound on the error of floquet_max from the plant's integration: recomputed "
                                  "with 2, 4 (up to 16) x the plant's RK4 substeps, twice the change seen plus its "
                                  "geometric tail, the contraction checked against RK4's order, at least 1e-9 (the "
                                  "AHO: at least trivial_defect); null: not bounded", minimum=0, precision=BOUND)
    tolerance_regime: list[str] | None = key("the bound's regime per certified sample time (asymptotic, fast, "
                                             "resolved, unresolved)", optional=True)
    spread: float | None = key("difference of floquet_max across the bracketing sample times", minimum=0,
                               precision=BOUND)
    plant_substeps: int = key("RK4 steps of the plant per sample", minimum=1)
    continuous_floquet_max: float | None = key("the design's continuous-time certificate")
    trivial_defect: float | None = key("AHO: |trivial multiplier - 1| of the N-sample linearization",
                                       precision=BOUND)
    envelope_use: dict[str, float] = key("largest ratio of the sampled orbit to each envelope bound (all < 1: the "
                                         "envelope does not act on the orbit)")
    compensation: dict | None = key("RIO: first harmonic of the held force on the sampled orbit against Theorem 1's "
                                    "delta z_d': error, amplitude_ratio, phase (rad), continuous_error, tolerance")
    tracking_error: float | None = key("RIO kinds: the sampled loop's steady tracking error on its orbit, "
                                       "sum (z_k - z_d)^2 / sum z_d^2 (the scenarios' tracking_error); null: no "
                                       "target (AHO); older files: none", optional=True)
    tracking_max: float | None = key("the largest tracking_error certified (the scenarios' limit); null: no target; "
                                     "older files: none", optional=True)
    problem: str | None = key("why the certificate fails (null: it holds)")


@dataclass(frozen=True, kw_only=True)
class FloatRoundingRecord(Record):
    """The float build's rounding bound (docs/c_api.md, codegen/rounding.py): |u_float - u_double| in steady operation."""

    u_abs: float | None = key("bound on |u_float - u_double| on the sampled orbit in steady operation (force units; "
                              "null: no bound, see problem)", minimum=0)
    u_rel_peak: float | None = key("u_abs / peak_force", minimum=0)
    peak_force: float | None = key("largest |u| on the sampled orbit", minimum=0)
    output_rounding: float | None = key("the part of u_abs from rounding u's own evaluation (at the worst sample)",
                                        minimum=0)
    tail: float | None = key("the part of u_abs from the samples beyond the periods walked (through the monodromy)",
                             minimum=0)
    unit_roundoff: float = key("u of the real type (2^-24)", exclusiveMinimum=0, precision=EXACT)
    libm_ulps: float = key("largest error of a math.h call assumed (ulps)", minimum=0, precision=EXACT)
    sites: int = key("rounding sites of the step with a non-zero error (operations, math.h calls, inexact "
                     "constants, the input z)", minimum=0)
    n_operations: int = key("operations of the emitted step", minimum=0)
    periods: int = key("periods of the sampled orbit walked back block by block before the tail", minimum=0)
    model: str = key("what was computed")
    problem: str | None = key("why there is no bound (null: there is one)")


@dataclass(frozen=True, kw_only=True)
class ManifestDocument(Document):
    """manifest.json of a generated controller directory."""

    FILE: ClassVar[str] = "manifest.json"
    TITLE: ClassVar[str] = "manifest.json"
    DESCRIPTION: ClassVar[str] = "Written by cpgdesign codegen next to the generated C; read by cpgdesign verify."
    PRECISION: ClassVar = C_NUMBERS  # dt, u_max, x0: the C's own numbers; the certificates' figures say FIGURE

    name: str = key("controller name = C prefix", **NAME_SCHEMA)
    controller: str = key("the design's controller kind", enum=list(KINDS))
    schema_version: int = key("manifest.json schema version", const=1)
    real: str = key("C real type", enum=["double", "float"])
    dt: float = key("sample time (s) the step was generated for", exclusiveMinimum=0)
    substeps: int = key("RK4 steps per sample", minimum=1)
    nx: int = key("controller states", minimum=1)
    nz: int = key("measured positions in = forces out", minimum=1)
    u_max: float = key("output saturation |u_i| <= u_max", exclusiveMinimum=0)
    fastest_rate: float = key("largest |eigenvalue| of the controller's Jacobian over its probes (1/s)",
                              precision=FIGURE)
    state_names: list[str] = key("controller state names, in state order")
    x0: list[float] = key("initial state set by <name>_init")
    status_bits: dict[str, int] = key("status bits <name>_step returns")
    envelope: EnvelopeRecord | None = key("the input, state and output bounds of the step (older manifests: "
                                          "none)", optional=True)
    sampled_floquet_max: float | None = key("largest |multiplier| of the closed loop with this discrete step at dt "
                                            "(continuous plant and human, zero-order hold; null: no orbit or no "
                                            "world to close the loop with)", optional=True, write_null=True,
                                            precision=FIGURE)
    sampled_certified: bool | None = key("the sampled-data certificate holds: sampled_floquet_max + tolerance < 1, "
                                         "the orbit inside the envelope, the damping compensation within tolerance "
                                         "(older manifests: none)", optional=True, write_null=True)
    sampled: SampledRecord | None = key("details of the sampled-data certificate", optional=True)
    float_rounding_bound: FloatRoundingRecord | None = key("real = float: the bound on |u_float - u_double| from "
                                                           "the float rounding of the step in the sampled loop "
                                                           "(double builds and older manifests: none)",
                                                           optional=True)
    design: DesignReference = key("the design")
    files: dict[str, str] = key("generated file -> sha256", additionalProperties={"type": "string", **_SHA})
    fmu: FmuReference | None = key("the FMU written by codegen --fmu (none without --fmu)", optional=True)
    build: BuildFlags = key("build flags")
    tools: dict[str, str] = key("tool versions the files were generated with")

    def check(self, fail) -> None:
        if len(self.state_names) != self.nx:
            fail("state_names", f"must have nx = {self.nx} entries (got {len(self.state_names)})")
        if len(self.x0) != self.nx:
            fail("x0", f"must have nx = {self.nx} entries (got {len(self.x0)})")
        env = self.envelope
        if env is not None:
            for k, n in (("z_max", self.nz), ("dz_max", self.nz), ("x_max", self.nx)):
                if len(getattr(env, k)) != n:
                    fail(f"envelope.{k}", f"must have {n} entries (got {len(getattr(env, k))})")
            if env.u_max != self.u_max:
                fail("envelope.u_max", f"must equal u_max = {self.u_max!r} (got {env.u_max!r})")
        if self.float_rounding_bound is not None and self.real != "float":
            fail("float_rounding_bound", f"is for real = float (got real = {self.real!r})")

    @classmethod
    def upgrade(cls, doc: dict) -> dict:
        if "schema_version" not in doc:
            from cpgdesign.design.documents.design import RIODesignDocument, RIOModalDesignDocument, _insert_after

            doc = _insert_after(doc, "controller", "schema_version", 1)
            if doc.get("controller") == RIODesignDocument.CONTROLLER and doc.get("nz", 1) != 1:
                doc["controller"] = RIOModalDesignDocument.CONTROLLER
        return doc

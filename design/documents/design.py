"""``design.json``: the design layer's hand-off to code generation and verification.

Three classes, one per ``controller`` (the discriminator): :class:`RIODesignDocument`
(``"rio"``, the 1-DOF RIO of Theorem 2), :class:`RIOModalDesignDocument`
(``"rio_modal"``, one RIO per mode, Theorem 3) and :class:`AHODesignDocument` (``"aho"``).
:func:`load_design` reads any of them; every reader of a design.json goes through it.

Files without ``schema_version`` (written before version 1) are upgraded on reading: an
n-DOF RIO file said ``controller = "rio"`` with an ``n`` key and per-mode arrays; it is
read as ``"rio_modal"``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar


from cpgdesign.design.documents.base import Document, Record, json_loads, key
from cpgdesign.design.documents.precision import BOUND, C_NUMBERS, SPECTRUM, absolute, by_key
from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import KINDS

__all__ = ["DesignDocument", "RIODesignDocument", "RIOModalDesignDocument", "AHODesignDocument",
           "RIOParams", "RIOModalParams", "AHOParams", "ToleranceMethod", "AHOModal", "PlantMatrices",
           "ScheduledPlant", "load_design", "parse_design", "design_schema", "DESIGN_CLASSES", "NAME_SCHEMA"]

#: ``name``: a C identifier prefix (the spec's ``name`` rule).
NAME_SCHEMA = {"pattern": "^[a-z][a-z0-9_]{0,31}$"}
_COMPLEX = {"items": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}}
_PAIR = {"minItems": 2, "maxItems": 2}


class DesignDocument(Document):
    """Common part of the three design.json kinds."""

    FILE: ClassVar[str] = "design.json"
    CONTROLLER: ClassVar[str] = ""

    @property
    def n_dof(self) -> int:
        """Degrees of freedom the controller measures and actuates."""
        return int(getattr(self, "n", None) or 1)

    @property
    def floquet_certificate(self) -> float | None:
        """The largest closed-loop Floquet multiplier modulus the design certified."""
        return self.floquet_max

    @classmethod
    def upgrade(cls, doc: dict) -> dict:
        if "schema_version" not in doc:
            doc = _insert_after(doc, "controller", "schema_version", 1)
        return doc

    def nlsys(self, dt: float | None = None, substeps: int = 1):
        """The design's controller as a ``control.NonlinearIOSystem`` (python-control).

        Parameters
        ----------
        dt : float, optional
            None: the continuous controller (the design's CasADi model); else the discrete step
            the generated C is emitted from, at sample time ``dt``
            (:func:`cpgdesign.design.models.controller.discrete_step`).
        substeps : int
            RK4 steps per sample (``manifest.json`` ``substeps`` of the C).

        Returns
        -------
        control.NonlinearIOSystem
            Inputs ``z[0]..``, outputs ``u[0]..``, the controller's named states; ``.x0`` is the
            state at switch-on.  The C's safety layer (input screening, bounds, saturation, slew,
            soft start) is not part of it (docs/python.md).
        """
        from cpgdesign.design.models.controller import controller_of, to_nlsys

        return to_nlsys(controller_of(self), dt=dt, substeps=substeps, name=self.name)


def _matrix_shape(rows) -> tuple[int, int] | None:
    """``(rows, columns)`` of a list of equal-length lists, None when ragged."""
    lengths = {len(r) for r in rows}
    if len(lengths) > 1:
        return None
    return (len(rows), lengths.pop() if lengths else 0)


def _shape_text(shape) -> str:
    return "rows of different lengths" if shape is None else str(shape)


def _insert_after(doc: dict, after: str, k: str, v) -> dict:
    out = {}
    for kk, vv in doc.items():
        out[kk] = vv
        if kk == after:
            out[k] = v
    if k not in out:
        out[k] = v
    return out


# ----------------------------------------------------------------------------- RIO, 1 DOF
@dataclass(frozen=True, kw_only=True)
class RIOParams(Record):
    """RIO gains (7)-(8) and (11a)."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    g: float = key("output gain (11a)")
    h: float = key("input gain (nonzero; its sign is absorbed in the orbit's phase)")
    mu: float = key("inhibition strength")
    varpi: float = key("oscillator bandwidth", exclusiveMinimum=0)
    delta: float = key("damping the RIO compensates (Theorem 1)")


@dataclass(frozen=True, kw_only=True)
class Plant1(Record):
    """1-DOF plant (1): m z'' + d z' + k z = v + u."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    m: float = key("mass", exclusiveMinimum=0)
    d: float = key("damping")
    k: float = key("stiffness")


@dataclass(frozen=True, kw_only=True)
class Target1(Record):
    """Human-intended motion (2): z_d = amplitude sin(omega t + phase)."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    amplitude: float = key("amplitude", exclusiveMinimum=0)
    omega: float = key("frequency (rad/s)", exclusiveMinimum=0)
    phase: float = key("phase (rad)")


@dataclass(frozen=True, kw_only=True)
class Human1(Record):
    """Human feedback gains (6)."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    alpha: float = key("velocity feedback gain")
    beta: float = key("position feedback gain")


@dataclass(frozen=True, kw_only=True)
class OrbitRecord(Record):
    """The periodic orbit of the RIO on z_d that the Floquet multipliers are taken on."""

    x0: list[float] = key("initial (p1, p2) of the orbit (p' from the orbit equations)")
    period: float = key("period (s)", exclusiveMinimum=0)
    steps: int = key("RK4 steps per period", minimum=1)
    residual: float = key("shooting residual")


@dataclass(frozen=True, kw_only=True)
class ToleranceMethod(Record):
    """How a Floquet tolerance was obtained: the results at successive resolutions and the rule's check."""

    rule: str = key("the rule, in one line")
    regime: str = key("asymptotic (the last ratio of changes in ratio_range), fast (above it), resolved (every "
                      "change below the floor) or unresolved (not bounded)",
                      enum=["asymptotic", "fast", "resolved", "unresolved"])
    levels: list[int | float] = key("the resolutions, coarsest first: RK4 steps per period, or CVODES tolerances")
    values: list[float | None] = key("floquet_max at each level (null: not computed)")
    ratios: list[float | None] = key("ratios of successive changes of values (null: not finite, or regime resolved, "
                                     "where every change is below the floor and the ratios are noise)", precision=BOUND)
    safety: float = key("safety factor of the bound", minimum=1)
    floor: float = key("rounding floor, relative to max(1, floquet_max)", minimum=0)
    ratio_range: list[float] = key("accepted contraction of the changes per level: (q_min, q_max)", **_PAIR)
    signed: bool = key("the ratio had to be positive (fixed-step RK4), else its magnitude is checked (CVODES)")


@dataclass(frozen=True, kw_only=True)
class RIODesignDocument(DesignDocument):
    """design.json of ``cpgdesign rio design`` for a 1-DOF plant (Theorem 2)."""

    TITLE: ClassVar[str] = "design.json (controller rio)"
    DESCRIPTION: ClassVar[str] = "1-DOF RIO designed by the Theorem 2 procedure, with its certificate."
    CONTROLLER: ClassVar[str] = "rio"

    name: str = key("design name, a C identifier prefix", **NAME_SCHEMA)
    controller: str = key("discriminator", const="rio")
    schema_version: int = key("design.json schema version", const=1)
    params: RIOParams = key("the RIO's gains")
    kappa: float = key("average slope of psi on x_d")
    zeta: float = key("zeta = 1 - mu kappa")
    zeta_interval: list[float] | None = key("interval around 0 on which (27) is Hurwitz (null: none found)", **_PAIR)
    floquet_max: float | None = key("largest |multiplier| of the closed-loop linearization (14)")
    forced_floquet_max: float | None = key("largest |multiplier| of x_d as a solution of (10) alone")
    conditions: dict[str, bool] = key("eq16, eq17, routh, floquet", required=["eq16", "eq17", "routh", "floquet"])
    verified: bool = key("all conditions hold")
    failed: list[str] = key("the conditions that do not hold")
    epsilon: float | None = key("half-width of the Hurwitz interval on the zeta < 0 side")
    floquet_tolerance: float | None = key(
        "bound on the numerical error of floquet_max; the Floquet condition is floquet_max + tol < 1 (RK4 at 2x and "
        "4x, up to 16x, the steps with the same g: twice the change seen plus its geometric tail, the contraction of "
        "the changes checked against RK4's order; at least the rounding floor 1e-9; null: not bounded, nothing "
        "certified)", minimum=0, precision=BOUND)
    floquet_tolerance_method: ToleranceMethod | None = key(
        "how floquet_tolerance was obtained (absent in files written before issue 9)", optional=True)
    multipliers: list[list[float]] = key("closed-loop Floquet multipliers as [re, im]", precision=SPECTRUM,
                                         **_COMPLEX)
    forced_multipliers: list[list[float]] = key("multipliers of x_d alone as [re, im]", precision=SPECTRUM,
                                                **_COMPLEX)
    averaging_floquet_disagreement: bool = key("averaging and Floquet disagree on stability")
    liouville: dict = key("Liouville check of the monodromy: defect (null: below the rounding floor), floor, checkable",
                          precision=by_key(defect=BOUND))
    damping_compensation: dict = key("Theorem 1: first harmonic of u_d against delta z_d'")
    human_power: dict | None = key("the human's mean power on the design orbit z = z_d, with and without the RIO: "
                                   "mean_without = mean(v_o z_d'), mean_with = mean((v_o - u_d) z_d'), ratio, "
                                   "over_compensation (mean_with < 0: the robot does net work on the person's "
                                   "hand); older files: none", optional=True)
    human_limits: dict | None = key("the person's alpha and beta intervals (each alone, the plant at the design's "
                                    "values) on which the loop stays Floquet-stable; alpha_max: the largest rate "
                                    "feedback a person may use; older files or an unstable design: none",
                                    optional=True)
    robust_design: dict | None = key("a spec with [uncertainty]: the robust design's set, search (every candidate "
                                     "delta, varpi with its worst floquet_max over the set), chosen point, box "
                                     "certificate, subjects and human power; the condition robust says whether it "
                                     "is certified over the whole set", optional=True)
    condition_values: dict = key("(16), (17) and the Routh first column at zeta = 0, evaluated")
    choices: dict = key("how each value was chosen (delta, varpi, mu, h: value, source, why and, for a chosen "
                        "delta or varpi, the binding constraint), and the conditions' tolerances")
    choice: dict | None = key("a spec that left delta or varpi out: the search that chose them (floquet_margin, "
                              "binding constraint, every varpi's largest feasible delta and why not larger, the "
                              "trade-off curves delta against floquet_max); older files: none", optional=True)
    switch_on: dict | None = key("a chosen design: its switch-on transient in the continuous model of the switch_on "
                                 "scenario (design/rio/switch_on.py): peak_tracking_deviation, passes, periods; "
                                 "older files: none", optional=True)
    sampled_tracking: dict | None = key("a chosen design: the steady tracking error of its sampled loop predicted at "
                                        "the default sample time (design/analysis/sample_map.py "
                                        "steady_tracking_error): dt, tracking_error, limit; older files: none",
                                        optional=True)
    table_2_1: dict | None = key("a chosen design: thesis Table 2.1's change of the world carried to its load "
                                 "(design/rio/experiments.py): world, peak_ratio, effort_ratio, floquet_max, passes, "
                                 "why; older files: none", optional=True)
    hints: dict | None = key("per failed condition, what would pass (the varpi range and largest delta of (17), "
                             "the largest alpha of (16), the missing Floquet margin); older files: none",
                             optional=True)
    plant: Plant1 = key("the plant (1)")
    target: Target1 = key("the human-intended motion (2)")
    human: Human1 = key("the human model (6)")
    orbit: OrbitRecord | None = key("the periodic orbit (null: not computed)")
    tool: dict = key("the tool that wrote the file: name, version")


# ----------------------------------------------------------------------------- RIO, n DOF modal
@dataclass(frozen=True, kw_only=True)
class RIOModalParams(Record):
    """Per-mode RIO gains (one entry per mode)."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    g: list[float] = key("output gains (11a)")
    h: list[float] = key("input gains")
    mu: list[float] = key("inhibition strengths")
    varpi: list[float] = key("oscillator bandwidths", items={"type": "number", "exclusiveMinimum": 0})
    delta: list[float] = key("damping each RIO compensates")


@dataclass(frozen=True, kw_only=True)
class ModalTarget(Record):
    """z_d in modal coordinates: z_m,i = amplitude_i sin(omega_d t + phase_i)."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    amplitude: list[float] = key("modal amplitudes")
    phase: list[float] = key("modal phases (rad)")
    excited: list[bool] = key("modes z_d excites")


@dataclass(frozen=True, kw_only=True)
class RIOModalDesignDocument(DesignDocument):
    """design.json of ``cpgdesign rio design`` for an n-DOF plant (Theorem 3, one RIO per mode)."""

    TITLE: ClassVar[str] = "design.json (controller rio_modal)"
    DESCRIPTION: ClassVar[str] = ("n-DOF RIO by modal decomposition (thesis 2.21-2.28): the 1-DOF keys as "
                                  "per-mode arrays, plus the modal basis E, M (z_m = E' M z, u = M E u_m).")
    CONTROLLER: ClassVar[str] = "rio_modal"

    name: str = key("design name, a C identifier prefix", **NAME_SCHEMA)
    controller: str = key("discriminator", const="rio_modal")
    schema_version: int = key("design.json schema version", const=1)
    n: int = key("degrees of freedom (= modes)", minimum=1, maximum=64)
    params: RIOModalParams = key("per-mode gains")
    kappa: list[float] = key("per-mode average slope of psi")
    zeta: list[float] = key("per-mode zeta = 1 - mu kappa")
    zeta_interval: list[list[float] | None] = key("per-mode Hurwitz interval of (27)")
    floquet_max: list[float | None] = key("per-mode largest |multiplier|")
    averaging_floquet_disagreement: list[bool] = key("per mode: averaging and Floquet disagree")
    floquet_tolerance: list[float | None] = key("per-mode bound on the error of floquet_max (the 1-DOF rule; null: "
                                                "not bounded)", precision=BOUND)
    floquet_tolerance_method: list[ToleranceMethod] | None = key(
        "per mode: how floquet_tolerance was obtained (the 1-DOF record; absent in files written before issue 9)",
        optional=True)
    forced_floquet_max: list[float | None] = key("per mode: largest |multiplier| of x_d alone")
    closed_loop_floquet_max: float | None = key("largest |multiplier| of the full 6n-state closed loop")
    closed_loop_floquet_tolerance: float | None = key(
        "bound on the error of closed_loop_floquet_max: multiplier_defect + the largest per-mode floquet_tolerance "
        "(the exact full-loop multipliers are the union of the modes'); full_floquet is closed_loop_floquet_max + "
        "this < 1 (absent in files written before issue 9, whose condition was closed_loop_floquet_max < 1)",
        optional=True, precision=BOUND)
    multiplier_defect: float | None = key("full-loop multipliers vs the union of the per-mode ones (must be <= 1e-6)",
                                          precision=absolute(1e-12))
    conditions: dict[str, bool] = key("overall conditions (all modes, full loop, power)")
    mode_conditions: dict[str, list[bool]] = key("per-mode conditions")
    verified: bool = key("all conditions hold")
    failed: list[str] = key("what did not hold")
    E: list[list[float]] = key("modal matrix: E' M E = I", precision=C_NUMBERS)
    M: list[list[float]] = key("mass matrix", precision=C_NUMBERS)
    omega_n: list[float] = key("natural frequencies (rad/s)", precision=C_NUMBERS)
    rho: float = key("Rayleigh coefficient, D = rho K", minimum=0, precision=C_NUMBERS)
    omega_d: float = key("target frequency (rad/s)", exclusiveMinimum=0, precision=C_NUMBERS)
    modal_target: ModalTarget = key("z_d in modal coordinates")
    condition_227: dict = key("(2.27) per mode: ratio, r")
    picked: dict = key("per mode: whether mu and h were picked by the procedure")
    power: dict | None = key("power balance after Theorem 3 (null: not computed)")
    choices: list[dict | None] | None = key("per mode: how delta and varpi were chosen when the spec left them out "
                                            "(the 1-DOF choice of the mode's problem, design.json choice; null: "
                                            "given); older files: none", optional=True)

    def check(self, fail) -> None:
        n = self.n
        for k in ("g", "h", "mu", "varpi", "delta"):
            if len(getattr(self.params, k)) != n:
                fail(f"params.{k}", f"must have {n} entries (one per mode), got {len(getattr(self.params, k))}")
        for k in ("E", "M"):
            shape = _matrix_shape(getattr(self, k))
            if shape != (n, n):
                fail(k, f"must have shape {(n, n)} (got {_shape_text(shape)})")
        if len(self.omega_n) != n:
            fail("omega_n", f"must have {n} entries")
        for k in ("amplitude", "phase", "excited"):
            if len(getattr(self.modal_target, k)) != n:
                fail(f"modal_target.{k}", f"must have {n} entries")

    @property
    def floquet_certificate(self) -> float | None:
        return self.closed_loop_floquet_max

    @classmethod
    def upgrade(cls, doc: dict) -> dict:
        if "schema_version" not in doc and doc.get("controller") == RIODesignDocument.CONTROLLER:
            doc = dict(doc, controller=cls.CONTROLLER)
        return super().upgrade(doc)


# ----------------------------------------------------------------------------- AHO
@dataclass(frozen=True, kw_only=True)
class AHOParams(Record):
    """AHO gains of (3.17) / (3.21) / (3.28)."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    amplitude: float | None = key("alpha of (3.21): oscillation amplitude (entrainment mode)", optional=True)
    mu: float = key("Hopf gain")
    gamma: float = key("frequency adaptation gain")
    eta: float = key("damping adaptation gain")
    kappa: float = key("coupling gain")
    zeta: float | None = key("(3.28d) gain, n DOF only (null for 1 DOF; absent in oscillator mode)",
                             optional=True, write_null=True)
    input: dict | None = key("oscillator mode: the input z = amplitude sin(omega t + phase)", optional=True)


@dataclass(frozen=True, kw_only=True)
class AHOModal(Record):
    """The targeted mode and the modal transform of the entrainment controller."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    t_in: list[list[float]] = key("z_modal = t_in z")
    t_out: list[list[float]] = key("u = t_out u_modal")
    omega: float = key("natural frequency of the targeted mode (rad/s)", exclusiveMinimum=0)
    d: float = key("modal damping of the targeted mode")
    delta: list[float] = key("coupling dampings of the other modes (n - 1 entries)")
    mode_shape: list[float] = key("shape of the targeted mode")


@dataclass(frozen=True, kw_only=True)
class PlantMatrices(Record):
    """An n-DOF plant M z'' + D z' + K z = u as n x n nested lists."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    M: list[list[float]] = key("mass matrix")
    D: list[list[float]] = key("damping matrix")
    K: list[list[float]] = key("stiffness matrix")
    mode_shape: list[float] | None = key("mode the AHO entrains to, if the spec gives it", optional=True)


@dataclass(frozen=True, kw_only=True)
class ScheduledPlant(Record):
    """From time t on the plant has these matrices (the spec's [[plant_schedule]])."""

    PRECISION: ClassVar = C_NUMBERS  # the C is built from these numbers

    t: float = key("switch time (s)")
    M: list[list[float]] = key("mass matrix")
    D: list[list[float]] = key("damping matrix")
    K: list[list[float]] = key("stiffness matrix")


@dataclass(frozen=True, kw_only=True)
class AHODesignDocument(DesignDocument):
    """design.json of ``cpgdesign aho design``: Lemma 1 certificate and orbital multipliers."""

    TITLE: ClassVar[str] = "design.json (controller aho)"
    DESCRIPTION: ClassVar[str] = "Adaptive Andronov-Hopf oscillator: averaged matrix of Lemma 1, Floquet multipliers."
    CONTROLLER: ClassVar[str] = "aho"

    name: str = key("design name, a C identifier prefix", **NAME_SCHEMA)
    controller: str = key("discriminator", const="aho")
    schema_version: int = key("design.json schema version", const=1)
    mode: str = key("oscillator (3.17) or entrainment (3.21 / 3.28)", enum=["oscillator", "entrainment"])
    params: AHOParams = key("the gains (oscillator mode: and the input signal)")
    averaged_matrix: list[list[float]] = key("B of Lemma 1")
    averaged_eigenvalues: list[list[float]] = key("eigenvalues of B as [re, im]", **_COMPLEX)
    floquet_multipliers: list[list[float]] = key("orbital Floquet multipliers as [re, im]", precision=SPECTRUM,
                                                 **_COMPLEX)
    floquet_max: float | None = key("largest |multiplier| apart from the trivial one")
    floquet_tolerance: float | None = key(
        "bound on the numerical error of floquet_max (CVODES at TOL = 1e-12 against runs at TOL/10 and TOL/100, "
        "twice the change seen plus its tail, at least the floor 1e-9); the Floquet condition is floquet_max + tol < 1 "
        "(absent when not bounded, then floquet_tolerance_method.regime is unresolved and nothing is certified, and "
        "in files written before issue 9, whose condition was floquet_max < 1)", optional=True, precision=BOUND)
    floquet_tolerance_method: ToleranceMethod | None = key("how floquet_tolerance was obtained (absent in files "
                                                           "written before issue 9)", optional=True)
    trivial_multiplier_defect: float | None = key("|trivial multiplier - 1| (must be < 1e-6)", precision=absolute(1e-9))
    lemma1: dict = key("the Lemma 1 split: fast/slow states, L0, A1 multipliers (A1_tolerance: the bound on the "
                       "CVODES error of the largest |A1 multiplier|, by the floquet_tolerance rule; a1_stable is "
                       "max + A1_tolerance < 1), B Hurwitz",
                       precision=by_key(A1_multipliers=SPECTRUM, A1_tolerance=BOUND))
    periodicity_residual: float | None = key("|X(T) - X(0)| integrating the nonlinear system")
    liouville_defect: float | None = key("Liouville check of the monodromy", precision=absolute(1e-5))
    conditions: dict[str, bool] = key("orbit, a1_stable, b_hurwitz, floquet, trivial_multiplier (entrainment mode: "
                                      "entrainment, the run from the default initial state)")
    verified: bool = key("all conditions hold")
    gain_sweep: dict | None = key("gain scale at which stability is lost", optional=True)
    n: int | None = key("degrees of freedom (entrainment mode)", optional=True, minimum=1, maximum=64)
    modal: AHOModal | None = key("targeted mode and modal transform (entrainment mode)", optional=True)
    state_names: list[str] | None = key("controller state names (entrainment mode)", optional=True)
    plant: PlantMatrices | None = key("the spec's [plant] (entrainment mode)", optional=True)
    plant_schedule: list[ScheduledPlant] | None = key("the spec's [[plant_schedule]]", optional=True)
    certificate_scope: str | None = key("what the certificate covers: local (Lemma 1 and the multipliers); absent in "
                                        "files written before issue 19", optional=True)
    choices: dict | None = key("how each gain (entrainment: and the default initial estimates y1_0, y2_0, y3_i_0 and "
                               "the horizon t_end) was chosen: {name: {value, source: spec|picked, why}}; absent in "
                               "files written before issue 19", optional=True)
    choice_scales: dict | None = key("entrainment: the scales the rules used (omega, d, m_e, zeta_p, rho_p, amplitude, "
                                     "n) and the rates (fast, slow_target, slow, 1/s)", optional=True)
    entrainment: dict | None = key("entrainment: the run from the default initial state (initial_state, t_end, "
                                   "outcome, entrained, criterion, errors, final_estimates, true_values, reason); "
                                   "conditions.entrainment is its verdict", optional=True,
                                   precision=by_key(errors=BOUND))

    def check(self, fail) -> None:
        k = len(self.averaged_matrix)
        if _matrix_shape(self.averaged_matrix) != (k, k):
            fail("averaged_matrix", f"must be a square matrix (got {_shape_text(_matrix_shape(self.averaged_matrix))})")
        if self.mode == "entrainment":
            for k in ("n", "modal", "state_names"):
                if getattr(self, k) is None:
                    fail(k, "missing (needed in entrainment mode)")
            if self.params.amplitude is None:
                fail("params.amplitude", "missing (needed in entrainment mode: alpha of (3.21))")
            n = self.n
            for k in ("t_in", "t_out"):
                shape = _matrix_shape(getattr(self.modal, k))
                if shape != (n, n):
                    fail(f"modal.{k}", f"must have shape {(n, n)} (got {_shape_text(shape)})")
            if len(self.modal.delta) != n - 1:
                fail("modal.delta", f"must have n - 1 = {n - 1} entries (got {len(self.modal.delta)})")
            plants = ([("plant", self.plant)] if self.plant is not None else []) + \
                [(f"plant_schedule[{i}]", e) for i, e in enumerate(self.plant_schedule or [])]
            for where, p in plants:
                for k in ("M", "D", "K"):
                    shape = _matrix_shape(getattr(p, k))
                    if shape != (n, n):
                        fail(f"{where}.{k}", f"must have shape {(n, n)} (got {_shape_text(shape)})")


#: design.json class by ``controller``: each kind's :attr:`~cpgdesign.design.kinds.ControllerKind.document`, in the
#: registry's order (the classes above are defined by now, so the registry resolves them from this module).
DESIGN_CLASSES: dict[str, type[DesignDocument]] = {name: kind.document for name, kind in KINDS.items()}


def design_schema() -> dict:
    """The JSON Schema of design.json: one of the three kinds, chosen by ``controller``."""
    from cpgdesign.design.documents.base import DRAFT

    subs = []
    for kind, cls in DESIGN_CLASSES.items():
        s = cls.schema(top=False)
        subs.append({"if": {"properties": {"controller": {"const": kind}}, "required": ["controller"]},
                     "then": s})
    return {"$schema": DRAFT, "title": "design.json",
            "description": "Output of cpgdesign rio design / aho design, input of codegen and verify. "
                           "The key controller selects the kind: " + ", ".join(DESIGN_CLASSES) + ".",
            "type": "object", "required": ["controller"],
            "properties": {"controller": {"enum": list(DESIGN_CLASSES)}},
            "allOf": subs}


#: Largest magnitude of a design parameter (``params``): beyond it the controller's products (``varpi^2 p``,
#: ``g psi``) and the certificates' matrices leave the range where their arithmetic means anything (a gain of
#: 1e308 overflowed a linear solve, exit 1, before this bound).
PARAM_MAGNITUDE_MAX = 1e12


def _huge_param(params, path=("params",)):
    """``(path, value)`` of the first number in ``params`` beyond :data:`PARAM_MAGNITUDE_MAX`, or None."""
    if isinstance(params, dict):
        items = params.items()
    elif isinstance(params, list):
        items = enumerate(params)
    else:
        if isinstance(params, bool) or not isinstance(params, (int, float)):
            return None
        if isinstance(params, int) and abs(params) > 2**1023:  # beyond a double: the reader names it so
            return None
        return (path, params) if math.isfinite(params) and abs(params) > PARAM_MAGNITUDE_MAX else None
    for k, v in items:
        found = _huge_param(v, (*path, k))
        if found is not None:
            return found
    return None


def _kind(doc, label: str) -> type[DesignDocument]:
    if not isinstance(doc, dict):
        raise SpecError(f"{label}: must be a JSON object (got {type(doc).__name__})")
    huge = _huge_param(doc.get("params"))
    if huge is not None:
        where = ".".join(str(k) if not isinstance(k, int) else f"[{k}]" for k in huge[0]).replace(".[", "[")
        raise SpecError(f"{label}: {where}: must be at most {PARAM_MAGNITUDE_MAX:g} in magnitude (got {huge[1]!r})")
    kind = doc.get("controller")
    if "controller" not in doc:
        raise SpecError(f"{label}: controller: missing (is this a design.json from 'rio design' or 'aho design'?)")
    if kind == RIODesignDocument.CONTROLLER and "schema_version" not in doc and ("n" in doc or isinstance(
            (doc.get("params") or {}).get("g") if isinstance(doc.get("params"), dict) else None, list)):
        return RIOModalDesignDocument
    if not isinstance(kind, str) or kind not in DESIGN_CLASSES:
        raise SpecError(f"{label}: controller: must be one of {', '.join(map(repr, DESIGN_CLASSES))} (got {kind!r})")
    return DESIGN_CLASSES[kind]


def parse_design(doc: dict, label: str = "design.json") -> DesignDocument:
    """A design.json object (already parsed JSON) as its document class."""
    return _kind(doc, label).parse(doc, label)


def load_design(path) -> DesignDocument:
    """Read a design.json: the document object of its kind (:class:`SpecError` naming file and key if bad)."""
    from pathlib import Path

    p = Path(path)
    # The kind is known only after parsing; Document.read does the reading and its errors (a duplicate key too).
    try:
        raw = json_loads(p.read_bytes().decode("utf-8"))
    except Exception:
        raw = None
    cls = _kind(raw, str(p)) if isinstance(raw, dict) else RIODesignDocument
    return cls.read(p)


def _fields_of(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]

"""The rig: what model (1) leaves out (paper Fig. 10 and Appendix C), for the ``rig`` scenario.

The paper's experiment (Sec. III-C3) drives the arm through an actuator ``E`` cancelled by
its inverse ``E_m^-1``, reads the arm angle with an encoder, computes on a real-time target,
and has a gear-motor ``G`` and a fluid load ``D`` that model (23) reduces to
``m z'' + d z' = v + u``.  :class:`RigSettings` holds what that reduction leaves out, each
with its default and where the default comes from (:data:`RIG_KEYS`); :class:`RigModel`
closes the loop of a scenario with them:

* **computation delay**: ``delay_samples`` samples between the controller's output and the
  amplifier (the output computed from ``z(t_k)`` is applied from ``t_(k+d)`` on), on top of
  the controller's own sample (:mod:`cpgdesign.codegen.discrete`: ``u_k`` comes from the
  state before ``z_k`` enters).  The amplifier is enabled at switch-on: an output computed
  while it was disabled is never applied;
* **actuator**: ``E E_m^-1`` as a first-order lag ``tau' = 2 pi f_a (u_cmd - tau)`` of
  bandwidth ``f_a = actuator_bandwidth`` Hz between the command and the torque ``tau`` on
  the plant (``inf``: no lag, ``tau = u_cmd``);
* **plant**: the scenario's model (1) ``(m, d, k)``, or a higher-order transfer function
  from force to ``z`` (``plant_num`` / ``plant_den``, or the ``full`` model of an
  ``identified.json`` written by ``cpgdesign identify plant``, ``identified``), realized
  in controllable canonical form; relative degree at least 2, so that ``z'`` is a state
  output (the human (6) and the friction feed back ``z'``);
* **Coulomb friction** ``F_c tanh(z' / w)`` opposing the motion, ``F_c = friction``,
  ``w = friction_width``: the discontinuity ``F_c sign(z')`` smoothed over a band of
  ``w`` around ``z' = 0`` so that RK4 integrates it (the RK4 substeps are raised until the
  stiffest rate, here ``F_c / (w m)``, times the substep is at most :data:`RATE_STEP`);
* **encoder**: ``z`` (an angle, rad) quantized to ``q = 2 pi / (encoder_counts gear_ratio)``
  (counts per revolution of the motor shaft, the gear between motor and arm; 0: no
  quantization), ``z_q = q round(z / q)``;
* **sensor noise**: white Gaussian, standard deviation ``noise_std`` (rad), added to the
  quantized reading, from ``numpy.random.default_rng(noise_seed)`` (the same sequence in
  every run of a scenario: reproducible);
* **sensor faults** (off by default): from ``t = sensor_fault_start`` on, the reading is off
  by ``sensor_offset + sensor_drift (t - sensor_fault_start)`` (rad), an offset and a drift
  to exercise the controller's offset test.

The human of the rig scenario is the idealised human (6) of ``physical_load`` for the rig:
the feedforward ``v_o`` moves *the rig* along ``z_d`` (friction and a higher-order plant
included: ``v_o = P(s)^-1 z_d + F_c tanh(z_d' / w)``, ``P`` the plant from force to ``z``), and
``u_d`` is the force the rig actually applies on the design orbit: the RIO's steady output
through the delay and the lag (harmonic by harmonic).  So ``z = z_d`` would solve the rig's
loop if the controller stayed on its orbit, and what the human feels is what the rig adds.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import tomllib
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.integrate import rk4_step
from cpgdesign.design.documents.base import Document, key
from cpgdesign.design.errors import SpecError

from .cosim import PLANT_SUBSTEPS, LoopResult, Scenario, batched, sample_grid

__all__ = ["RigSettings", "RigPlant", "RigModel", "IdentifiedPlantDocument", "RIG_KEYS", "RATE_STEP", "SIGNED_KEYS", "load_rig",
           "rig_settings"]

#: The human's ``gamma`` at the RK4 stage times of the last few runs (:meth:`RigModel._stage_values`).
_STAGE_CACHE: dict = {}
_STAGE_CACHE_SIZE = 4

#: Largest ``rate * h`` of an RK4 substep ``h`` (``rate`` the rig's stiffest: a plant pole, the
#: actuator's ``2 pi f_a`` or the friction's ``F_c / (w m)``); RK4 is accurate to about 1e-4
#: per step there and stable up to 2.78.
RATE_STEP = 0.25

#: ``[rig]`` keys: ``key -> (default, unit, source)``; the defaults are :class:`RigSettings`'.
RIG_KEYS = {
    "actuator_bandwidth": (50.0, "Hz", "assumption: the paper takes E constant (E_m = 3.13) over its identification "
                           "band, chirp up to 50 rad/s = 8 Hz (Appendix C, thesis sec. 6.4.1), so E's bandwidth is "
                           "above 8 Hz; 50 Hz, a torque-mode servo amplifier seen through the motor, is ours; inf: "
                           "no lag"),
    "delay_samples": (1, "samples", "issue 9: one sample of computation on the real-time target (Speedgoat, paper "
                      "Sec. III-A): the output computed from z(t_k) is applied at t_(k+1)"),
    "encoder_counts": (10000, "counts per motor revolution", "Harmonic Drive FHA-17C (the paper's motor, Sec. III-A): "
                       "incremental encoder of 2500 pulses per revolution (FHA-C manual, signal period 360/2500 deg), "
                       "x 4 by quadrature; 0: no quantization"),
    "gear_ratio": (100.0, "motor revolutions per arm revolution", "paper Sec. III-A: Harmonic Drive FHA-17C-100, "
                   "gear ratio 1:100 (the encoder is on the motor)"),
    "noise_std": (0.0, "rad", "an optical incremental encoder has no analog noise, its error is the quantization: 0 "
                  "(set it for a potentiometer or an analog sensor)"),
    "noise_seed": (0, "", "numpy default_rng seed of the noise (reproducible)"),
    "sensor_offset": (0.0, "rad", "a sensor fault to exercise the controller's offset test (docs/c_api.md): a constant "
                      "added to the reading from sensor_fault_start on; 0: none"),
    "sensor_drift": (0.0, "rad/s", "a sensor fault: a reading error growing at this rate from sensor_fault_start on; "
                     "0: none"),
    "sensor_fault_start": (0.0, "s", "when sensor_offset and sensor_drift begin"),
    "friction": (1.0, "N m", "assumption (ours): model (23) is linear and the paper identifies no Coulomb friction; "
                 "1 N m at the arm, 6 % of the 15.9 N m damping torque of the experiment (Sec. III-C3)"),
    "friction_width": (0.01, "rad/s", "ours: tanh smoothing band, 1.6 % of the target's peak speed a omega = 0.62 "
                       "rad/s"),
    "plant_num": (None, "", "numerator, force to z, descending powers (with plant_den); default: the scenario's "
                  "model (1)"),
    "plant_den": (None, "", "denominator of plant_num"),
    "identified": (None, "", "an identified.json of cpgdesign identify plant (its full model, force to z or z'), "
                   "path relative to the TOML file; instead of plant_num / plant_den"),
    "margins": (True, "", "compute the margin report (about 20-60 s)"),
}


#: ``[rig]`` keys that take any finite number (a signed sensor error).
SIGNED_KEYS = ("sensor_offset", "sensor_drift")


def _number(label: str, key: str, value, *, integer: bool = False, positive: bool = False, allow_inf: bool = False,
            signed: bool = False):
    """``value`` checked as a number of ``[rig].key`` (a one-line :class:`SpecError` otherwise)."""
    what = "an integer" if integer else "a number"
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ok and integer:
        ok = isinstance(value, int)
    if ok:
        ok = (math.isfinite(value) or (allow_inf and value == math.inf)) and (
            signed or (value > 0 if positive else value >= 0))
    if not ok:
        if signed:
            raise SpecError(f"{label}: [rig].{key}: must be a finite number (got {value!r})")
        bound = "> 0" if positive else ">= 0"
        raise SpecError(f"{label}: [rig].{key}: must be {what} {bound}{' (or inf)' if allow_inf else ''} "
                        f"(got {value!r})")
    return int(value) if integer else float(value)


def _coefficients(label: str, key: str, value) -> tuple:
    """A list of finite numbers, leading one nonzero."""
    ok = isinstance(value, list) and len(value) > 0 and all(
        isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in value)
    if not ok or float(value[0]) == 0.0:
        raise SpecError(f"{label}: [rig].{key}: must be a list of finite numbers, the leading one nonzero "
                        f"(got {value!r})")
    return tuple(float(c) for c in value)


@dataclass(frozen=True)
class RigSettings:
    """The rig's effects (module notes); defaults and their sources in :data:`RIG_KEYS`.

    Attributes
    ----------
    actuator_bandwidth : float
        Hz (``inf``: no actuator lag).
    delay_samples : int
    encoder_counts : int
        Counts per motor revolution (0: no quantization).
    gear_ratio : float
    noise_std : float
        rad.
    noise_seed : int
    sensor_offset, sensor_drift, sensor_fault_start : float
        The reading's error ``sensor_offset + sensor_drift (t - sensor_fault_start)`` from
        ``sensor_fault_start`` (s) on (rad, rad/s; signed).
    friction, friction_width : float
        Coulomb friction ``F_c`` (N m) and its tanh band ``w`` (rad/s).
    plant : tuple or None
        ``(num, den)`` from force to ``z`` (descending powers), or None: model (1) of the scenario.
    plant_source : str
        Where ``plant`` came from.
    margins : bool
        Compute the margin report.
    """

    actuator_bandwidth: float = RIG_KEYS["actuator_bandwidth"][0]
    delay_samples: int = RIG_KEYS["delay_samples"][0]
    encoder_counts: int = RIG_KEYS["encoder_counts"][0]
    gear_ratio: float = RIG_KEYS["gear_ratio"][0]
    noise_std: float = RIG_KEYS["noise_std"][0]
    noise_seed: int = RIG_KEYS["noise_seed"][0]
    sensor_offset: float = RIG_KEYS["sensor_offset"][0]
    sensor_drift: float = RIG_KEYS["sensor_drift"][0]
    sensor_fault_start: float = RIG_KEYS["sensor_fault_start"][0]
    friction: float = RIG_KEYS["friction"][0]
    friction_width: float = RIG_KEYS["friction_width"][0]
    plant: tuple | None = None
    plant_source: str = "model (1) of the scenario"
    margins: bool = True

    @classmethod
    def ideal(cls, **changes) -> "RigSettings":
        """Every effect off (no lag, no delay, no quantization, no noise, no friction): model (1) alone."""
        return dataclasses.replace(cls(actuator_bandwidth=math.inf, delay_samples=0, encoder_counts=0, noise_std=0.0,
                                       friction=0.0), **changes)

    @property
    def quantum(self) -> float:
        """Encoder step in ``z`` (rad): ``2 pi / (encoder_counts gear_ratio)``; 0 without quantization."""
        return 0.0 if self.encoder_counts == 0 else 2 * math.pi / (self.encoder_counts * self.gear_ratio)

    @property
    def lag_rate(self) -> float:
        """``2 pi f_a`` (1/s); inf without a lag."""
        return 2 * math.pi * self.actuator_bandwidth

    def to_dict(self) -> dict:
        """The settings as ``verify.json`` ``rig.settings`` (inf written as null, with the quantum)."""
        out = {k: getattr(self, k) for k in RIG_KEYS if k not in ("plant_num", "plant_den", "identified")}
        out["actuator_bandwidth"] = None if math.isinf(self.actuator_bandwidth) else self.actuator_bandwidth
        out["plant"] = None if self.plant is None else {"num": list(self.plant[0]), "den": list(self.plant[1])}
        out["plant_source"] = self.plant_source
        out["quantum"] = self.quantum
        return out


@dataclass(frozen=True, kw_only=True)
class IdentifiedPlantDocument(Document):
    """What the rig reads of an ``identified.json`` (``cpgdesign identify plant``): the output and the models."""

    FILE: ClassVar[str] = "identified.json"
    TITLE: ClassVar[str] = "identified.json (as the rig reads it)"
    OPEN: ClassVar[bool] = True

    output: str = key("the identified output", enum=["z", "zdot"])
    transfer_functions: dict = key("the models; the rig takes full.num and full.den (force to the output)")

    def check(self, fail) -> None:
        full = self.transfer_functions.get("full")
        if not isinstance(full, dict) or "num" not in full or "den" not in full:
            fail("transfer_functions.full", "must have num and den")


def _identified_plant(label: str, path: Path) -> tuple:
    """``(num, den)`` force to ``z`` of an identified.json's ``transfer_functions.full``."""
    try:
        doc = IdentifiedPlantDocument.read(path)
    except SpecError as exc:
        raise SpecError(f"{label}: [rig].identified: {exc}") from None
    full = doc.transfer_functions["full"]
    num = _coefficients(label, "identified", full["num"])
    den = _coefficients(label, "identified", full["den"])
    return (num, den + (0.0,)) if doc.output == "zdot" else (num, den)


def rig_settings(table, label: str = "[rig]", base: Path | None = None) -> RigSettings:
    """:class:`RigSettings` from a ``[rig]`` table (missing keys take their defaults).

    Parameters
    ----------
    table : dict
    label : str
        The file, for the messages.
    base : Path, optional
        Directory ``identified`` is relative to.

    Raises
    ------
    SpecError
        An unknown key or a bad value; one line naming ``[rig].<key>``.
    """
    if not isinstance(table, dict):
        raise SpecError(f"{label}: [rig]: must be a table (got {type(table).__name__})")
    unknown = sorted(set(table) - set(RIG_KEYS))
    if unknown:
        raise SpecError(f"{label}: [rig].{unknown[0]}: unknown key (known: {', '.join(RIG_KEYS)})")
    kw = {}
    for name, integer, positive, allow_inf in (("actuator_bandwidth", False, True, True),
                                             ("delay_samples", True, False, False),
                                             ("encoder_counts", True, False, False),
                                             ("gear_ratio", False, True, False), ("noise_std", False, False, False),
                                             ("noise_seed", True, False, False), ("friction", False, False, False),
                                             ("friction_width", False, True, False),
                                             ("sensor_offset", False, False, False),
                                             ("sensor_drift", False, False, False),
                                             ("sensor_fault_start", False, False, False)):
        if name in table:
            kw[name] = _number(label, name, table[name], integer=integer, positive=positive, allow_inf=allow_inf,
                               signed=name in SIGNED_KEYS)
    if "margins" in table:
        if not isinstance(table["margins"], bool):
            raise SpecError(f"{label}: [rig].margins: must be true or false (got {table['margins']!r})")
        kw["margins"] = table["margins"]
    has_tf = "plant_num" in table or "plant_den" in table
    if has_tf and "identified" in table:
        raise SpecError(f"{label}: [rig].identified: give either identified or plant_num / plant_den, not both")
    if has_tf:
        for name in ("plant_num", "plant_den"):
            if name not in table:
                raise SpecError(f"{label}: [rig].{name}: missing (plant_num and plant_den go together)")
        kw["plant"] = (_coefficients(label, "plant_num", table["plant_num"]),
                       _coefficients(label, "plant_den", table["plant_den"]))
        kw["plant_source"] = "[rig].plant_num / plant_den"
    elif "identified" in table:
        if not isinstance(table["identified"], str) or not table["identified"]:
            raise SpecError(f"{label}: [rig].identified: must be a file name (got {table['identified']!r})")
        path = (base or Path(".")) / table["identified"]
        kw["plant"] = _identified_plant(label, path)
        kw["plant_source"] = f"identified.json {path} (transfer_functions.full)"
    if "plant" in kw:
        num, den = kw["plant"]
        which = "identified" if "identified" in table else "plant_den"
        if len(den) - len(num) < 2:
            raise SpecError(f"{label}: [rig].{which}: the plant from force to z must have relative degree >= 2 "
                            f"(z' a state output; got numerator degree {len(num) - 1}, denominator {len(den) - 1})")
    return RigSettings(**kw)


def load_rig(path) -> RigSettings:
    """The ``[rig]`` table of a TOML file (``--rig``) as :class:`RigSettings`.

    Raises
    ------
    SpecError
        No file, not TOML, no ``[rig]`` table, or a bad table (:func:`rig_settings`).
    """
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text())
    except OSError as exc:
        raise SpecError(f"--rig: cannot read {p} ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{p}: not TOML ({exc})") from None
    if "rig" not in doc:
        raise SpecError(f"{p}: [rig]: no [rig] table in the file")
    return rig_settings(doc["rig"], str(p), p.parent)


# ----------------------------------------------------------------------------- the plant
@dataclass(frozen=True)
class RigPlant:
    """A linear plant from force to ``z``: ``x' = A x + B f``, ``z = c_z x``, ``z' = c_v x``."""

    A: np.ndarray
    B: np.ndarray
    c_z: np.ndarray
    c_v: np.ndarray
    source: str

    @classmethod
    def model1(cls, m: float, d: float, k: float) -> "RigPlant":
        """Model (1) with the state ``(z, z')``."""
        return cls(A=np.array([[0.0, 1.0], [-k / m, -d / m]]), B=np.array([0.0, 1.0 / m]), c_z=np.array([1.0, 0.0]),
                   c_v=np.array([0.0, 1.0]), source=f"model (1): m = {m:g}, d = {d:g}, k = {k:g}")

    @classmethod
    def transfer_function(cls, num, den, source: str = "transfer function") -> "RigPlant":
        """Controllable canonical form of ``num / den`` (relative degree >= 2)."""
        den = np.asarray(den, dtype=float)
        num = np.asarray(num, dtype=float) / den[0]
        den = den / den[0]
        n = den.size - 1
        A = np.zeros((n, n))
        A[:-1, 1:] = np.eye(n - 1)
        A[-1] = -den[1:][::-1]
        B = np.zeros(n)
        B[-1] = 1.0
        c_z = np.zeros(n)
        c_z[:num.size] = num[::-1]
        return cls(A=A, B=B, c_z=c_z, c_v=c_z @ A, source=source)

    @property
    def n(self) -> int:
        """States."""
        return self.B.size

    def response(self, s: complex) -> complex:
        """``P(s)``, force to ``z``."""
        return complex(self.c_z @ np.linalg.solve(s * np.eye(self.n) - self.A, self.B))

    def rate(self) -> float:
        """Largest pole modulus (1/s)."""
        return float(np.abs(np.linalg.eigvals(self.A)).max())

    def inverse_gain(self) -> float:
        """``c_v B``: ``z''`` per unit force at once (``1/m`` for model (1); 0 for a relative degree above 2)."""
        return float(abs(self.c_v @ self.B))


# ----------------------------------------------------------------------------- the loop
class RigModel:
    """A scenario's rig: :class:`RigSettings` with its plant, closing the loop (module notes).

    Parameters
    ----------
    settings : RigSettings
    plant : RigPlant
    x0 : ndarray
        Initial plant state (for model (1) ``(z, z')``).
    period : float, optional
        Period of the human's feedforward (s): when it is a whole number of samples, the
        feedforward is evaluated over one period and repeated (:meth:`gammas`).
    """

    def __init__(self, settings: RigSettings, plant: RigPlant, x0, period: float | None = None):
        self.settings = settings
        self.plant = plant
        self.x0 = np.asarray(x0, dtype=float)
        self.period = period
        self.reference: Scenario | None = None
        self._steps: dict = {}
        self._gammas: dict = {}

    @property
    def lag(self) -> bool:
        """True when the actuator lag is a state."""
        return math.isfinite(self.settings.actuator_bandwidth)

    def substeps(self, dt: float) -> int:
        """RK4 substeps per sample: :data:`~.cosim.PLANT_SUBSTEPS`, more when a rate times the substep exceeds
        :data:`RATE_STEP`."""
        s = self.settings
        rates = [self.plant.rate()]
        if self.lag:
            rates.append(s.lag_rate)
        if s.friction > 0:
            rates.append(s.friction / s.friction_width * self.plant.inverse_gain())
        return max(PLANT_SUBSTEPS, int(math.ceil(max(rates) * dt / RATE_STEP - 1e-9)))

    def actuator_response(self, s: complex, dt: float) -> complex:
        """Command to torque: ``exp(-s d dt) / (1 + s / (2 pi f_a))`` (the delay and the lag)."""
        lag = 1.0 / (1.0 + s / self.settings.lag_rate) if self.lag else 1.0
        return complex(np.exp(-s * self.settings.delay_samples * dt) * lag)

    def step_function(self, dt: float) -> ca.Function:
        """``(xr, u_cmd, g, p) -> xr(t_k + dt)``: RK4 substeps of the rig, ``u_cmd`` held.

        ``xr = (x, tau)``; ``g`` the human's feedforward ``gamma`` at the RK4 stage times
        ``t_k + j h / 2``, ``j = 0 .. 2 substeps`` (:meth:`gammas`); ``p = (alpha, beta)``.
        """
        if dt in self._steps:
            return self._steps[dt]
        P, s = self.plant, self.settings
        n_sub = self.substeps(dt)
        h = dt / n_sub
        nx = P.n + (1 if self.lag else 0)
        xr, u, g, p = ca.SX.sym("xr", nx), ca.SX.sym("u"), ca.SX.sym("g", 2 * n_sub + 1), ca.SX.sym("p", 2)
        A, B, cz, cv = (ca.DM(v) for v in (P.A, P.B, P.c_z, P.c_v))

        def rhs(t_off, x):  # t_off: time from t_k, a multiple of h / 2 (the stage's gamma)
            xp = x[:P.n]
            z, zdot = ca.dot(cz, xp), ca.dot(cv, xp)
            force = p[0] * zdot + p[1] * z + g[int(round(t_off / (h / 2)))] + (x[P.n] if self.lag else u)
            if s.friction > 0:
                force = force - s.friction * ca.tanh(zdot / s.friction_width)
            dx = ca.mtimes(A, xp) + B * force
            return ca.vertcat(dx, s.lag_rate * (u - x[P.n])) if self.lag else dx

        x = xr
        for i in range(n_sub):
            x = rk4_step(rhs, i * h, x, h)  # the toolkit's one RK4 step
        f = ca.Function("rig_step", [xr, u, g, p], [x], ["xr", "u", "g", "p"], ["xr_next"])
        self._steps[dt] = f
        return f

    def gammas(self, sc: Scenario, t: np.ndarray, dt: float, assist: np.ndarray) -> np.ndarray:
        """The human's ``gamma`` (6) at the RK4 stage times of the samples ``t`` (N, 2 substeps + 1).

        ``assist`` (N,) blends the feedforward with and without ``u_d`` as
        :func:`~.cosim.simulate_sampled` does; zeros without a human.  With a :attr:`period` of
        ``L`` whole samples the values of one period are computed once per scenario and
        repeated (sample ``k`` takes those of ``k mod L``).
        """
        n_sub = self.substeps(dt)
        j = np.arange(2 * n_sub + 1) * (dt / n_sub / 2)
        if sc.feedforward is None:
            return np.zeros((t.size, j.size))
        blend = sc.feedforward_without is not None and np.any(assist != 1.0)
        k = np.rint(t / dt).astype(int)
        L = None if self.period is None else self.period / dt
        if L is not None and abs(L - round(L)) < 1e-9 and t.size >= round(L):
            L = int(round(L))
            key = (id(sc), dt)
            if key not in self._gammas:
                self._gammas[key] = (sc, self._stage_values(sc, np.arange(L) * dt, j, with_without=True))
            g, g0 = self._gammas[key][1]
            g, g0 = g[k % L], g0[k % L]
        else:
            g, g0 = self._stage_values(sc, t, j, with_without=blend)
        return assist[:, None] * g + (1.0 - assist[:, None]) * g0 if blend else g

    @staticmethod
    def _stage_values(sc: Scenario, t: np.ndarray, j: np.ndarray, with_without: bool):
        """``gamma`` with (and without) ``u_d`` at the times ``t_k + j``, each (N, len(j)), read-only; kept for the
        last few (feedforward, times) by content: the margin searches build the scenario again for every rig."""
        def digest(f):
            return None if f is None else hashlib.blake2b(f.serialize().encode(), digest_size=16).digest()

        key = (digest(sc.feedforward), digest(sc.feedforward_without) if with_without else None,
               hashlib.blake2b(t.tobytes() + j.tobytes(), digest_size=16).digest())
        if key not in _STAGE_CACHE:
            if len(_STAGE_CACHE) >= _STAGE_CACHE_SIZE:
                _STAGE_CACHE.pop(next(iter(_STAGE_CACHE)))
            values = RigModel._evaluate_stages(sc, t, j, with_without)
            for v in values:
                v.flags.writeable = False
            _STAGE_CACHE[key] = values
        return _STAGE_CACHE[key]

    @staticmethod
    def _evaluate_stages(sc: Scenario, t: np.ndarray, j: np.ndarray, with_without: bool):
        ts = (t[:, None] + j[None, :]).ravel()
        ff = batched(sc.feedforward, ts.size, "cpgdesign_feedforward")
        g = np.asarray(ff.map(ts.size)(ts[None, :])[2], dtype=float).reshape(t.size, j.size)
        if not with_without or sc.feedforward_without is None:
            return g, g
        ff0 = batched(sc.feedforward_without, ts.size, "cpgdesign_feedforward")
        g0 = np.asarray(ff0.map(ts.size)(ts[None, :])[2], dtype=float).reshape(t.size, j.size)
        return g, g0

    def measure(self, z: float, noise: float) -> float:
        """The encoder's reading of ``z`` plus the noise sample."""
        q = self.settings.quantum
        return (q * round(z / q) if q > 0 else z) + noise

    def noise(self, N: int) -> np.ndarray:
        """The run's noise samples (the same for every run: ``default_rng(noise_seed)``)."""
        if self.settings.noise_std == 0:
            return np.zeros(N)
        return self.settings.noise_std * np.random.default_rng(self.settings.noise_seed).standard_normal(N)

    def sensor_error(self, t: np.ndarray) -> np.ndarray:
        """The sensor fault at the sample times ``t``: ``sensor_offset + sensor_drift (t - t_0)`` from
        ``t_0 = sensor_fault_start`` on, 0 before."""
        s = self.settings
        on = t >= s.sensor_fault_start
        return np.where(on, s.sensor_offset + s.sensor_drift * (t - s.sensor_fault_start), 0.0)

    def initial(self) -> tuple[np.ndarray, deque]:
        """The rig's state at ``t = 0``: ``xr = (x0, tau = 0)`` and the delay line (zeros)."""
        xr = np.concatenate([self.x0, [0.0]]) if self.lag else self.x0.copy()
        return xr, deque([0.0] * self.settings.delay_samples)

    def run(self, sc: Scenario, dt: float, k0: int, N: int, step=None, u=None, xr=None, line=None,
            noise=None) -> tuple[dict, np.ndarray, deque]:
        """``N`` samples from sample ``k0``: the controller ``step(z) -> (u, status)`` or the outputs ``u``.

        Parameters
        ----------
        sc : Scenario
        dt : float
        k0, N : int
        step : callable, optional
        u : array_like (N,), optional
            Recorded controller outputs (instead of ``step``).
        xr : ndarray, optional
            Rig state at ``k0`` (default: :meth:`initial`).
        line : deque, optional
            The delay line at ``k0`` (the last ``delay_samples`` gated outputs; modified).
        noise : ndarray (N,), optional
            The reading's error per sample; default: :meth:`noise` (from the run's start) plus
            :meth:`sensor_error`.

        Returns
        -------
        trace : dict
            ``t, xr, u_c, status, z_meas, tau`` per sample (``xr`` before the sample's step).
        xr : ndarray
            State after the last sample.
        line : deque
        """
        f = self.step_function(dt)
        if xr is None or line is None:
            xr, line = self.initial()
        t = (k0 + np.arange(N)) * dt
        p = sc.in_force(t + dt / 2, lambda ph: (ph.alpha, ph.beta, ph.assist))
        gam = self.gammas(sc, t, dt, p[:, 2])
        noise = self.noise(N) + self.sensor_error(t) if noise is None else noise
        X = np.full((N, xr.size), np.nan)
        U, ZM, TAU = np.full(N, np.nan), np.full(N, np.nan), np.full(N, np.nan)
        st = np.zeros(N, dtype=int)
        cz = self.plant.c_z
        # the step evaluated through a CasADi buffer (no conversions per call: about 100 x faster than f(...))
        buf, evaluate = f.buffer()
        args = [np.zeros(xr.size), np.zeros(1), np.zeros(gam.shape[1]), np.zeros(2)]
        out = np.zeros(xr.size)
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a))
        buf.set_res(0, memoryview(out))
        for k in range(N):
            X[k] = xr
            ZM[k] = self.measure(float(cz @ xr[:self.plant.n]), noise[k])
            if u is None:
                uk, st[k] = step(np.array([ZM[k]]))
                U[k] = float(np.ravel(uk)[0])
            else:
                U[k] = float(u[k])
            line.append(p[k, 2] * U[k])  # the amplifier's gate when the output is computed
            u_cmd = line.popleft()
            TAU[k] = xr[-1] if self.lag else u_cmd
            args[0][:], args[1][0], args[2][:], args[3][:] = xr, u_cmd, gam[k], p[k, :2]
            evaluate()
            xr = out.copy()
            if not np.all(np.isfinite(xr)):
                break
        return {"t": t, "xr": X, "u_c": U, "status": st, "z_meas": ZM, "tau": TAU}, xr, line

    def result(self, sc: Scenario, trace: dict) -> LoopResult:
        """The :class:`~.cosim.LoopResult` of a :meth:`run` (``u``: the torque on the plant at ``t_k``)."""
        xp = trace["xr"][:, :self.plant.n]
        z, zdot = (xp @ self.plant.c_z)[:, None], (xp @ self.plant.c_v)[:, None]
        t = trace["t"]
        return LoopResult(t=t, z=z, zdot=zdot, u=trace["tau"][:, None], v=sc.human_force(t, z, zdot),
                          status=trace["status"], u_c=trace["u_c"][:, None], z_meas=trace["z_meas"][:, None])

    def simulate_sampled(self, sc: Scenario, step, dt: float) -> LoopResult:
        """The rig's closed loop with ``step(z) -> (u, status)`` (:func:`~.cosim.simulate_sampled` of a rig)."""
        N = sample_grid(sc.t_end, dt).size
        trace, _, _ = self.run(sc, dt, 0, N, step=step)
        return self.result(sc, trace)

    def simulate_forced(self, sc: Scenario, u, dt: float) -> LoopResult:
        """The rig driven by recorded controller outputs ``u`` (N, 1) (:func:`~.cosim.simulate_forced` of a rig)."""
        u = np.asarray(u, dtype=float).reshape(-1)
        trace, _, _ = self.run(sc, dt, 0, u.size, u=u)
        return self.result(sc, trace)

    def without_controller(self, sc: Scenario, dt: float) -> np.ndarray:
        """``z`` (N, 1) of the rig with no controller force (the human's feedforward without ``u_d``)."""
        N = sample_grid(sc.t_end, dt).size
        sc0 = dataclasses.replace(sc, feedforward=sc.feedforward_without)
        trace, _, _ = self.run(sc0, dt, 0, N, u=np.zeros(N))
        return self.result(sc0, trace).z

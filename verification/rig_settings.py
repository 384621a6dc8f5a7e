"""The ``[rig]`` table of the ``rig`` scenario: :class:`RigSettings`, its keys with their defaults and sources, and
the readers (the effects themselves: :mod:`.rig`).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from cpgdesign.design.documents.base import Document, key
from cpgdesign.design.errors import SpecError

__all__ = ["RigSettings", "IdentifiedPlantDocument", "RIG_KEYS", "SIGNED_KEYS", "load_rig", "rig_settings"]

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
    "margins": (True, "", "compute the margin report (about 2-10 s)"),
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

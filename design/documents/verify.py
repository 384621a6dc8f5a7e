"""``verify.json``: the result of co-simulating generated C with the design's plant and human."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from cpgdesign.design.documents.base import Document, key

__all__ = ["VerifyDocument"]

_METRIC = "null when the run produced no finite value"


@dataclass(frozen=True, kw_only=True)
class VerifyDocument(Document):
    """verify.json of ``cpgdesign verify GENDIR``."""

    FILE: ClassVar[str] = "verify.json"
    TITLE: ClassVar[str] = "verify.json"
    DESCRIPTION: ClassVar[str] = ("Written by cpgdesign verify: the generated C in closed loop with the design's "
                                  "plant and human model, against the toolkit's own controllers.")

    # --- contract keys
    pass_: bool = key("every check passed")
    target: str = key("where the C ran (frama-c: the proof on every input, no loop run)",
                      enum=["host", "qemu-cortex-m4", "fmu", "frama-c"])
    scenario: str = key("scenario name")
    max_rel_error: float | None = key("generated C vs the toolkit's discrete-time controller, one step from the "
                                      "C's own state, same inputs; " + _METRIC)
    discretization_error: float | None = key("closed loop with the generated C vs the continuous-time closed "
                                             "loop; " + _METRIC)
    tracking_error: float | None = key("sum |z - z_d|^2 / sum |z_d|^2 over the last 10 periods; " + _METRIC)
    effort_ratio: float | None = key("mean v^2 with the controller / mean v_o^2 without it, last 10 periods; "
                                     + _METRIC)
    # --- additions
    schema_version: int = key("verify.json schema version", const=1, default=1)
    name: str | None = key("controller name", optional=True)
    controller: str | None = key("controller kind", optional=True)
    real: str | None = key("C real type", optional=True, enum=["double", "float"])
    dt: float | None = key("sample time (s)", optional=True)
    t_end: float | None = key("simulated time (s)", optional=True)
    samples: int | None = key("controller samples", optional=True)
    scenario_description: str | None = key("what the scenario is", optional=True)
    scenario_source: str | None = key("where the scenario comes from (paper/thesis figure or table)", optional=True)
    design: str | None = key("the design.json the run used", optional=True)
    build_warnings: str | None = key("compiler warnings (empty: none)", optional=True)
    build_error: str | None = key("the build failure, if the C did not build", optional=True)
    status_counts: dict | None = key("how often each status bit was returned", optional=True)
    one_step: dict | None = key("one-step comparison details", optional=True)
    replay_rel_error: float | None = key("open-loop replay of the C's inputs through the toolkit's controller",
                                         optional=True, write_null=True)
    discretization_force_error: float | None = key("force of the sampled loop vs the continuous one",
                                                   optional=True, write_null=True)
    discretization_phase_drift: float | None = key("phase drift removed before discretization_error (rad)",
                                                   optional=True)
    power_ratio: float | None = key("mean human power with / without the controller", optional=True,
                                    write_null=True)
    windows: dict | None = key("metrics per evaluation window", optional=True)
    switch_on: dict | None = key("switch-on metrics (physical_load, switch_on)", optional=True)
    switch_on_running: dict | None = key("switch-on metrics with the controller running from t = 0", optional=True)
    switch_on_peak_force: float | None = key("largest force in the first period after switch-on", optional=True)
    switch_on_peak_ratio: float | None = key("switch_on_peak_force / steady force amplitude", optional=True)
    rig: dict | None = key("rig scenario: the [rig] settings used, the predicted reduction of the human's force "
                           "amplitude next to the crude model's and the paper's, each effect alone, the loop's "
                           "multiplier estimate and the margins (longest delay, lowest actuator bandwidth, coarsest "
                           "encoder)", optional=True)
    envelope_drive: dict | None = key("the envelope driven on the host library after the run: a glitch and a NaN "
                                      "(rejected, the next sample accepted), a stuck sensor (FAULT with "
                                      "SENSOR_STUCK), an offset (FAULT with SENSOR_OFFSET), a burst (FAULT at "
                                      "REJECT_LIMIT + 1), "
                                      "the fault ramp (linear to 0), init clearing FAULT, and the samples where the "
                                      "C differs from the toolkit's step", optional=True)
    offset_margin: float | None = key("the largest |running mean of z_i| / OFFSET_MAX_i of the run (the offset "
                                      "test fires at 1; null: no offset test)", optional=True)
    sanitizer: dict | None = key("ASan/UBSan harness run", optional=True)
    qemu: dict | None = key("QEMU Cortex-M4F run", optional=True)
    fmu: dict | None = key("FMI 3.0 FMU run with FMPy (verify --target fmu)", optional=True)
    proof: dict | None = key("Frama-C EVA on the generated C (verify --target frama-c): steps, and per input model "
                             "(finite; nonfinite: NaN and both infinities too) the alarms, the output assertion's "
                             "status, the properties by status, the assumptions, Frama-C's version and command",
                             optional=True)
    thresholds: dict | None = key("the limits the checks used", optional=True)
    timings_s: dict | None = key("wall time of each part (s)", optional=True)
    failed: list[str] = key("the checks that failed", default=())

    #: JSON key of a field whose Python name differs (``pass`` is a keyword).
    JSON_NAMES: ClassVar[dict] = {"pass_": "pass"}

    @property
    def passed(self) -> bool:
        """Alias of the ``pass`` key."""
        return self.pass_

"""verify's one-line summary and the causes it names: the status bits first, the sanitizer only for its own faults.

Sources of the asserted numbers:

* the C in double performs the toolkit's step bit for bit, guards included
  (:meth:`~cpgdesign.codegen.discrete.DiscreteController.step_state`, ``tests/codegen/codegen_soft_start_test.py``):
  one step from the C's whole state differs by exactly 0, also at FAULT and rejected steps;
* the envelope of the generated C (manifest.json ``envelope``, the toolkit's ``Envelope``: ``z_max``,
  ``reject_limit``, ``fault_ramp``): more than ``reject_limit`` rejected samples in a row latch FAULT and the force ramps
  to 0 over ``fault_ramp`` samples, each of those steps returning FAULT (docs/c_api.md);
* the status bit values are the manifest's ``status_bits`` (``INPUT_REJECTED`` 1, ``BAD_ARGUMENT`` 16);
* the counts in the summary-line test (14149 FAULT, 2308 SATURATED, 16457 nonzero-status steps) are
  issue 19's measured switch_on run of the first-time user's design, used as labels only.
"""

from __future__ import annotations

import numpy as np
import pytest

from cpgdesign.cli.commands.verify import summary_line
from cpgdesign.codegen import CodegenSettings, discrete_controller
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.documents import VerifyDocument, load_design
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController, SanitizerReport
from cpgdesign.verification.metrics import one_step_error
from cpgdesign.verification.report import status_phrase
from cpgdesign.verification.run import sanitizer_failures

GENDIR = GENERATED / "physical_load" / "double"
#: The double one-step limit of verify (verification/run.py module notes): 1e-12 for the bundled designs.
LIMIT = 1e-12
#: verify's consistency limit in double (VerifySettings.consistency_max).
CONSISTENCY = 1e-9


@pytest.fixture(scope="module")
def faulted(tmp_path_factory):
    """The physical-load C fed its target, then ``reject_limit + 5`` samples beyond ``z_max`` (FAULT latched),
    then the target again (the force ramps down, the latch holds): its outputs, statuses and states."""
    m = read_manifest(GENDIR)
    dc = discrete_controller(load_design(GENDIR / "design.json"), CodegenSettings.from_manifest(m.document),
                             str(GENDIR / "design.json"))
    env = dc.envelope
    t = np.arange(3000) * m.dt
    z = (np.pi / 8) * np.sin(np.pi / 2 * t)[:, None]
    bad = slice(1000, 1000 + int(env.reject_limit) + 5)
    z[bad] = 10 * np.asarray(env.z_max)
    host = HostController(m, tmp_path_factory.mktemp("build"))
    u, st = host.run(z)
    return {"dc": dc, "z": z, "u": u, "status": st, "states": host.states, "full": host.full_states,
            "bits": m.status_bits, "bad": bad}


def test_the_run_latches_fault_after_the_rejected_samples(faulted):
    st, bits, bad = faulted["status"], faulted["bits"], faulted["bad"]
    assert np.all(st[:bad.start] == 0)
    assert np.all(st[bad.stop:] & bits["FAULT"])  # latched until init
    assert np.any(st[bad] & bits["INPUT_REJECTED"])


def test_one_step_from_the_whole_state_is_exact_at_fault_steps(faulted):
    f = faulted
    one = one_step_error(f["dc"], f["z"], f["states"], f["u"], f["status"], full_states=f["full"])
    assert one["replayed_from"] == "full_state"
    assert one["max_rel_error"] == 0.0 and one["status_mismatch"] == 0
    assert one["status_steps"] == int(np.sum(f["status"] != 0)) > 0


def test_one_step_from_x_alone_differs_only_at_the_status_steps(faulted):
    """The sanitizer harness records x alone: the FAULT ramp is not decided by x, and the message says so."""
    f = faulted
    one = one_step_error(f["dc"], f["z"], f["states"], f["u"], f["status"])
    assert one["replayed_from"] == "x"
    assert one["max_rel_error"] > LIMIT  # the ramp's output is not the bare step's
    assert one["at_status_zero"] == 0.0
    clean = SanitizerReport(clean=True, returncode=0, stderr="", null_status=f["bits"]["BAD_ARGUMENT"],
                            nan_status=f["bits"]["INPUT_REJECTED"], warnings="")
    failed = sanitizer_failures(clean, 0.0, one, CONSISTENCY, LIMIT, f["bits"])
    assert len(failed) == 1, failed
    assert "nonzero-status steps only" in failed[0] and "not clean" not in failed[0]
    assert "clean" in failed[0] and "the cause is the status" in failed[0]


@pytest.mark.parametrize("case, expected", [
    ("asan", "sanitizer: harness not clean (exit 99: ==7==ERROR: AddressSanitizer: heap-buffer-overflow)"),
    ("ctypes", "sanitizer: its outputs differ from ctypes' (relative 0.001 > 1e-09)"),
    ("one_step", "sanitizer: one-step error 0.001 > 1e-12"),
    ("null", "sanitizer: the null-pointer guard answered 0, not BAD_ARGUMENT (16)"),
    ("nan", "sanitizer: a NaN input was answered 0, not INPUT_REJECTED (1)"),
])
def test_each_sanitizer_cause_has_its_own_message(case, expected):
    bits = {"INPUT_REJECTED": 1, "BAD_ARGUMENT": 16, "FAULT": 32}
    rep = SanitizerReport(clean=case != "asan", returncode=99 if case == "asan" else 0,
                          stderr="==7==ERROR: AddressSanitizer: heap-buffer-overflow\n" if case == "asan" else "",
                          null_status=0 if case == "null" else 16, nan_status=0 if case == "nan" else 1, warnings="")
    err = 1e-3 if case == "one_step" else 0.0
    one = {"max_rel_error": err, "at_status_zero": err, "status_steps": 0, "replayed_from": "x"}
    assert sanitizer_failures(rep, 1e-3 if case == "ctypes" else 0.0, one, CONSISTENCY, LIMIT, bits) == [expected]


def test_a_clean_sanitizer_run_fails_nothing():
    rep = SanitizerReport(clean=True, returncode=0, stderr="", null_status=16, nan_status=1, warnings="")
    one = {"max_rel_error": 0.0, "at_status_zero": 0.0, "status_steps": 0, "replayed_from": "x"}
    assert sanitizer_failures(rep, 0.0, one, CONSISTENCY, LIMIT, {"INPUT_REJECTED": 1, "BAD_ARGUMENT": 16}) == []


def _document(passed: bool, counts: dict, failed: list) -> VerifyDocument:
    return VerifyDocument.parse({"pass": passed, "target": "host", "scenario": "switch_on", "name": "ftu",
                                 "max_rel_error": 0.0, "discretization_error": 0.0012, "tracking_error": 1.4e-6,
                                 "effort_ratio": 0.59, "status_counts": counts, "failed": failed}, "verify.json")


def test_the_summary_names_the_status_bits_before_anything_else():
    counts = {"nonzero_steps": 16457, "INPUT_REJECTED": 0, "NONFINITE_STATE": 0, "NONFINITE_OUTPUT": 0,
              "SATURATED": 2308, "BAD_ARGUMENT": 0, "FAULT": 14149}
    line = summary_line(_document(False, counts, [f"status: {status_phrase(counts)}"]))
    head = "verify ftu [host, switch_on]: FAIL; status: FAULT 14149, SATURATED 2308 (16457 nonzero-status steps); "
    assert line.startswith(head), line
    assert line.index("FAULT") < line.index("max_rel_error") < line.index("failed:")


def test_the_summary_of_a_clean_run_says_no_bit_was_set():
    counts = {"nonzero_steps": 0, "INPUT_REJECTED": 0, "SATURATED": 0, "FAULT": 0}
    line = summary_line(_document(True, counts, []))
    assert line.startswith("verify ftu [host, switch_on]: pass; status: no bit set; max_rel_error 0"), line


def test_status_bits_beyond_the_named_three_follow_them():
    """A sensor bit added after FAULT (a later status bit such as a stuck-sensor flag) is named too, after FAULT, SATURATED, INPUT_REJECTED."""
    counts = {"nonzero_steps": 5, "INPUT_REJECTED": 2, "SATURATED": 0, "FAULT": 3, "SENSOR_STUCK": 1}
    assert status_phrase(counts) == "FAULT 3, INPUT_REJECTED 2, SENSOR_STUCK 1 (5 nonzero-status steps)"
    assert status_phrase(None) == "not run"


# ----------------------------------------------------------------------------- the rig names what breaks it
def _attribution(failing: dict) -> dict:
    """An attribution table (verification/rig_margins.py ``_EFFECTS``) with the default rig's effects on
    (the higher-order plant off, as in the [rig] defaults), ``failing`` the failed lines of some."""
    from cpgdesign.verification.rig_margins import _EFFECTS

    return {name: ({"off": True} if name == "higher-order plant" else {"failed": list(failing.get(name, []))})
            for name in _EFFECTS}


HOLDS = {"multiplier": 0.11, "holds": True, "fault": False}


def test_the_rig_names_the_effect_that_breaks_it_alone():
    from cpgdesign.verification.rig import RigSettings
    from cpgdesign.verification.rig_margins import breaking_effects

    lag = ["tracking_error[last 10 periods] 0.002 > 0.001"]
    out = breaking_effects(None, None, None, RigSettings(), ["tracking_error[last 10 periods] 0.003 > 0.001"], HOLDS,
                           [], _attribution({"actuator lag": lag}))
    assert out == ["rig: actuator lag alone breaks it (tracking_error[last 10 periods] 0.002 > 0.001)"]


def test_the_rig_says_when_the_design_does_not_fit_the_plant_or_only_the_combination_breaks_it():
    from cpgdesign.verification.rig import RigSettings
    from cpgdesign.verification.rig_margins import breaking_effects

    failed = ["tracking_error[last 10 periods] 0.003 > 0.001"]
    crude = breaking_effects(None, None, None, RigSettings(), failed, HOLDS, ["tracking_error[x] 0.002 > 0.001"],
                             _attribution({}))
    assert len(crude) == 1 and "crude model (23) with every effect off fails already" in crude[0]
    combined = breaking_effects(None, None, None, RigSettings(), failed, HOLDS, [], _attribution({}))
    assert len(combined) == 1 and "no effect alone breaks it" in combined[0] and "combination" in combined[0]
    assert breaking_effects(None, None, None, RigSettings(), [], HOLDS, [], _attribution({})) == []


def test_a_rig_loop_that_does_not_hold_names_the_effect_whose_multiplier_exceeds_one(monkeypatch):
    from cpgdesign.verification import rig_margins
    from cpgdesign.verification.rig import RigSettings

    rs = RigSettings(actuator_bandwidth=0.3)

    def estimate(defn, doc, dc, settings, start=None):  # only the lag at 0.3 Hz is unstable
        lag = settings.actuator_bandwidth == 0.3
        return {"multiplier": 1.019 if lag else 0.2, "holds": not lag, "fault": False}

    monkeypatch.setattr(rig_margins, "multiplier_estimate", estimate)
    out = rig_margins.breaking_effects(None, None, None, rs, [], {"multiplier": 1.0099, "holds": False, "fault": False},
                                       [], _attribution({}))
    assert out == ["rig: the loop does not hold at the [rig] settings (multiplier 1.01): actuator lag alone breaks "
                   "it (multiplier 1.019)"]

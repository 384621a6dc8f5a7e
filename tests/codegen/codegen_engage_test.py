"""``<name>_engage``, the switch-on of the generated C, against its header's description and the toolkit's copy.

Sources of the asserted facts:

* the policy: ``<NAME>_ENGAGE_KEEPS_STATE`` is 1 exactly when the design's forced multiplier (``forced_floquet_max``
  of design.json: physical_load 1.037, thesis_sec26 0.842, two_dof_rayleigh below 1 in both modes) is below 1
  (:func:`cpgdesign.design.rio.switch_on.engage_keeps_state`); the AHO is switched on from its initial state;
* the state after the call: the header's text (kept state with the soft start and the last output at 0, or
  ``<name>_init``'s state; nothing while FAULT is latched), read from the C's whole state through ctypes, and
  :meth:`~cpgdesign.codegen.discrete.DiscreteController.engage_state`, the toolkit's copy the verification replays.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cpgdesign.codegen import CodegenSettings, discrete_controller
from cpgdesign.codegen.discrete import STATUS_BITS
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.rio.switch_on import engage_keeps_state
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController

FAULT = STATUS_BITS["FAULT"]
EXAMPLES = ("physical_load", "thesis_sec26", "two_dof_rayleigh", "thesis_fig33")


def _setup(example, real, tmp_path):
    gendir = GENERATED / example / real
    m = read_manifest(gendir)
    doc = json.loads((GENERATED / example / "design.json").read_text())
    dc = discrete_controller(doc, CodegenSettings.from_manifest(m.document))
    return m, doc, dc, HostController(m, tmp_path / f"{example}-{real}")


def _drive(c, dc, doc, n):
    """``n`` samples of the design's target motion (every DOF), the force not applied: the C stepped open loop."""
    omega = float(doc["target"]["omega"]) if "target" in doc else float(doc.get("omega_d") or 1.0)
    amp = np.atleast_1d(np.asarray(doc["target"]["amplitude"], dtype=float)) if "target" in doc else np.ones(dc.nz)
    t = np.arange(n) * dc.dt
    z = np.sin(omega * t)[:, None] * (amp if amp.size == dc.nz else np.full(dc.nz, amp[0]))[None, :]
    for zk in z:
        c.step(zk)
    return z


@pytest.mark.parametrize("example", EXAMPLES)
def test_the_engage_policy_is_the_forced_multiplier_s(example, tmp_path):
    m, doc, dc, _ = _setup(example, "double", tmp_path)
    expected = doc["controller"] in ("rio", "rio_modal") and engage_keeps_state(doc.get("forced_floquet_max"))
    assert dc.engage_keeps_state == expected == m.engage_keeps_state
    assert m.document.envelope.engage == ("keep_state" if expected else "init")
    define = f"#define {dc.name.upper()}_ENGAGE_KEEPS_STATE {1 if expected else 0}"
    assert define in m.header.read_text()
    if example == "physical_load":  # forced multiplier 1.037: driven by z alone it drifts, so it restarts
        assert not expected and doc["forced_floquet_max"] > 1
    if example == "thesis_sec26":
        assert expected and doc["forced_floquet_max"] < 1


@pytest.mark.parametrize("real", ("double", "float"))
@pytest.mark.parametrize("example", EXAMPLES)
def test_engage_does_what_the_header_says_and_the_toolkit_copies(example, real, tmp_path):
    m, doc, dc, c = _setup(example, real, tmp_path)
    _drive(c, dc, doc, 1500)
    before = c.full_state()
    assert (before.soft > 0 or dc.envelope.soft_start == 0) and np.any(before.x != dc.x0)
    c.engage()
    after = c.full_state()
    if dc.engage_keeps_state:
        assert np.array_equal(after.x, before.x) and np.array_equal(after.z_good, before.z_good)
        assert np.array_equal(after.held, before.held) and np.array_equal(after.valid, before.valid)
        assert after.soft == 0 and not after.u_last.any() and after.fault == 0
    else:
        c.init()
        assert after.equals(c.full_state())  # as <name>_init
    assert after.equals(_as_real(dc.engage_state(before), real))
    if dc.envelope.soft_start:  # the first force after the switch is the soft start's factor 1 - exp(0) = 0
        u, st = c.step(np.zeros(dc.nz) if not dc.engage_keeps_state else before.z_good)
        assert st == 0 and not u.any()


def _as_real(s, real):
    if real == "float":  # the toolkit's state in double; the C's x stored in float
        s = s.copy()
        s.x = s.x.astype(np.float32).astype(float)
    return s


@pytest.mark.parametrize("example", ("physical_load", "thesis_sec26"))
def test_engage_leaves_a_latched_fault_alone(example, tmp_path):
    m, doc, dc, c = _setup(example, "double", tmp_path)
    _drive(c, dc, doc, 200)
    for _ in range(dc.envelope.reject_limit + 1):  # out of range samples in a row: FAULT
        _, st = c.step(np.full(dc.nz, math.inf))
    assert st & FAULT
    latched = c.full_state()
    c.engage()
    assert c.full_state().equals(latched) and dc.engage_state(latched).equals(latched)
    _, st = c.step(np.zeros(dc.nz))
    assert st == FAULT  # only <name>_init clears it
    c.init()
    _, st = c.step(np.zeros(dc.nz))
    assert not st & FAULT

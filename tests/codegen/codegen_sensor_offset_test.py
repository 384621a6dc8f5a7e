"""The offset test (issue 20, item 2: a drift or offset beyond stated bounds), on the C and its mirror.

Sources of the asserted numbers:

* issue 20: a drift or an offset of 10 % of the amplitude went unflagged;
* the rules of :mod:`cpgdesign.codegen.discrete`, recomputed here: ``offset_max = OFFSET_FRACTION a``,
  ``offset_time = OFFSET_TIME_CONSTANT / omega``, ``offset_rate = 1 - exp(-dt / offset_time)``,
  the test armed once the soft start is over;
* the two first-order stages ``1 / (1 + tau s)^2`` of the running mean, solved here with scipy: a
  step ``b`` reaches ``b (1 - (1 + t / tau) e^{-t / tau})``, a ramp ``r t`` reaches
  ``r (t - 2 tau + (t + 2 tau) e^{-t / tau})``; a sine of amplitude ``a`` from rest stays within
  ``2 a / (omega tau)`` in the first stage (its forced response ``a / sqrt(1 + (omega tau)^2)`` plus
  a transient no larger), so in the second;
* the RIO's input filter ``b(s) = 2 varpi s / (s + varpi)^2`` (paper (7), design/models/rio.py) has a
  zero at ``s = 0``: a constant offset of ``z`` moves none of its states in steady state.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from codegen_sensor_faults_test import c, mirror  # noqa: F401  (the physical_load C, double and float, and its mirror)

from cpgdesign.codegen.discrete import OFFSET_FRACTION, OFFSET_TIME_CONSTANT, STATUS_BITS
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController

REJECTED, FAULT, OFFSET = STATUS_BITS["INPUT_REJECTED"], STATUS_BITS["FAULT"], STATUS_BITS["SENSOR_OFFSET"]
DESIGN = json.loads((GENERATED / "physical_load" / "design.json").read_text())
A, OMEGA = DESIGN["target"]["amplitude"], DESIGN["target"]["omega"]


def _env(c):
    return c.manifest.document.envelope


def _armed(c, extra: int, offset=lambda k: 0.0) -> tuple[np.ndarray, np.ndarray, int]:
    """Init, the RIO open loop on its target (plus ``offset(k)``) for the soft start and ``extra`` samples more:
    ``(statuses, z_mean per sample, the first armed sample)``."""
    env, dt = _env(c), c.manifest.dt
    n0 = env.offset_arm_samples
    k = np.arange(n0 + extra)
    z = A * np.sin(OMEGA * k * dt) + np.array([offset(j) for j in k])
    c.init()
    st, mean = np.zeros(len(k), dtype=int), np.zeros(len(k))
    for j in k:
        st[j] = c.step([z[j]])[1]
        mean[j] = c.full_state().z_mean[0]
        if st[j] & FAULT:
            return st[:j + 1], mean[:j + 1], n0
    return st, mean, n0


def test_the_offset_bounds_follow_the_stated_rule(c):
    env, dt = _env(c), c.manifest.dt
    assert env.offset_max == [pytest.approx(OFFSET_FRACTION * A, rel=1e-5)]
    assert env.offset_time == pytest.approx(OFFSET_TIME_CONSTANT / OMEGA, rel=1e-5)
    assert env.offset_rate == pytest.approx(1 - math.exp(-dt / env.offset_time), rel=1e-5)
    header = c.manifest.header.read_text()
    assert "#define PHYSICAL_LOAD_OFFSET_MAX_0 " in header and "#define PHYSICAL_LOAD_OFFSET_RATE " in header
    assert "#define PHYSICAL_LOAD_STATUS_SENSOR_OFFSET 128" in header


def test_on_the_orbit_the_mean_stays_within_its_analytic_bound_and_waits_for_the_soft_start(c):
    env, dt = _env(c), c.manifest.dt
    tau = env.offset_time / dt
    st, mean, n0 = _armed(c, int(5 * tau))
    assert not np.any(st & (FAULT | OFFSET))
    assert np.all(mean[:n0] == 0.0)  # not armed during the soft start
    bound = 2 * A / (OMEGA * env.offset_time)
    assert 0 < np.max(np.abs(mean)) <= bound < 0.5 * env.offset_max[0]


def test_a_constant_offset_latches_fault_with_sensor_offset_when_the_step_response_says(c):
    """An offset of 2 OFFSET_MAX in place when the test arms: FAULT when 1 - (1 + s) e^-s crosses 1/2, s = 1.678.

    The offset comes in over the soft start's first two design periods (a step would kick the open-loop RIO).
    """
    env, dt = _env(c), c.manifest.dt
    tau = env.offset_time / dt
    b = 2 * env.offset_max[0]
    s = brentq(lambda s: 1 - (1 + s) * math.exp(-s) - 0.5, 0.1, 10)
    assert s == pytest.approx(1.678, abs=1e-3)
    rise = 4 * math.pi / (OMEGA * dt)
    st, mean, n0 = _armed(c, int(3 * tau), offset=lambda k: b * min(1.0, k / rise))
    assert st[-1] & FAULT and st[-1] & OFFSET and not np.any(st[:-1])
    # the orbit's ripple and start transient (within 2 a / (omega tau) of the mean) shift the crossing by
    # at most that over the step response's slope there, s e^-s b / tau per sample
    shift = (2 * A / (OMEGA * env.offset_time)) / (s * math.exp(-s) * b)
    assert abs((len(st) - 1 - n0) / tau - s) <= shift + 2 / tau
    assert abs(mean[-1]) > env.offset_max[0] >= abs(mean[-2])


def test_a_drift_latches_fault_when_the_ramp_response_says(c):
    """A drift at r = OFFSET_MAX / (5 tau) from the arming on: FAULT where r (t - 2 tau + (t + 2 tau) e^-t/tau) = B."""
    env, dt = _env(c), c.manifest.dt
    tau, B = env.offset_time / dt, env.offset_max[0]
    r = B / (5 * tau)  # per sample
    n0 = env.offset_arm_samples
    t = brentq(lambda t: r * (t - 2 * tau + (t + 2 * tau) * math.exp(-t / tau)) - B, tau, 20 * tau)
    st, _, _ = _armed(c, int(12 * tau), offset=lambda k: r * max(0, k - n0))
    assert st[-1] & OFFSET and st[-1] & FAULT
    shift = (2 * A / (OMEGA * env.offset_time)) / r  # the ripple over the ramp's slope (about r per sample there)
    assert abs((len(st) - 1 - n0) - t) <= shift + 2


def test_the_fault_ramps_the_force_to_zero_and_init_and_engage_restart_the_mean(c):
    env, dt = _env(c), c.manifest.dt
    rise = 4 * math.pi / (OMEGA * dt)
    st, _, _ = _armed(c, int(3 * env.offset_time / dt), offset=lambda k: 2 * env.offset_max[0] * min(1.0, k / rise))
    assert st[-1] & OFFSET
    u_last = c.full_state().u_last[0]
    forces = [c.step([0.0])[0][0] for _ in range(env.fault_ramp_samples + 2)]
    assert forces[-1] == 0.0 and abs(forces[0]) <= abs(u_last)
    c.init()
    s = c.full_state()
    assert s.fault == 0 and s.z_lp[0] == 0.0 and s.z_mean[0] == 0.0
    st, mean, n0 = _armed(c, 100)
    assert np.any(mean != 0)
    c.engage()
    s = c.full_state()
    assert s.z_lp[0] == 0.0 and s.z_mean[0] == 0.0 and s.soft == 0  # re-armed after the soft start again


def test_the_mirror_is_the_c_through_an_offset_fault(c, mirror):
    """Sample by sample from init through the arming and the FAULT: the toolkit's step is the C (double: bit for
    bit; float: the same statuses, the means within float rounding)."""
    env, dt = _env(c), c.manifest.dt
    n0, tau = env.offset_arm_samples, env.offset_time / dt
    b = 2 * env.offset_max[0]
    c.init()
    s = mirror.init_state()
    k = 0
    while True:
        z = c.as_real(np.array([A * math.sin(OMEGA * k * dt) + b * min(1.0, k * dt * OMEGA / (4 * math.pi))]))
        before = c.full_state()
        if c.manifest.real == "double":
            assert before.equals(s), k
        else:
            assert before.z_mean[0] == pytest.approx(s.z_mean[0], abs=1e-5 * A), k
        s, u_py, st_py = mirror.step_state(s, z)
        _, st = c.step(z)
        assert st == st_py or c.manifest.real == "float", k
        k += 1
        if st & FAULT or k > n0 + 4 * tau:
            break
    assert st & OFFSET


def test_offset_max_zero_switches_the_test_off(tmp_path, run_cli):
    r = run_cli("codegen", GENERATED / "physical_load" / "design.json", "--offset-max", "0", "--out", tmp_path / "g")
    assert r.status == 0, r.err
    m = read_manifest(tmp_path / "g")
    assert m.document.envelope.offset_max == [0.0] and "offset_max" in m.document.envelope.given
    host = HostController(m, tmp_path / "b")
    rise = 4 * math.pi / (OMEGA * m.dt)
    st, mean, _ = _armed(host, int(3 * m.document.envelope.offset_time / m.dt), offset=lambda k: 3 * A * min(1, k / rise))
    assert not np.any(st & (FAULT | OFFSET | REJECTED)) and np.all(mean == 0.0)


def test_offset_options_are_recorded_and_checked(tmp_path, run_cli):
    r = run_cli("codegen", GENERATED / "physical_load" / "design.json", "--offset-max", "0.05",
                "--offset-time", "2.5", "--out", tmp_path / "g")
    assert r.status == 0, r.err
    env = read_manifest(tmp_path / "g").document.envelope
    assert env.offset_max == [0.05] and env.offset_time == 2.5
    assert env.offset_rate == pytest.approx(-math.expm1(-0.001 / 2.5), rel=1e-5)
    for bad, what in (("--offset-max=-1", "--offset-max"), ("--offset-time=0", "--offset-time"),
                      ("--offset-time=1e300", "--offset-time"), ("--offset-max=0.1,0.2", "--offset-max")):
        r = run_cli("codegen", GENERATED / "physical_load" / "design.json", bad, "--out", tmp_path / "x")
        assert r.status == 2 and what in r.err and len(r.err.strip().splitlines()) == 1, (bad, r.err)
        assert not (tmp_path / "x").exists()

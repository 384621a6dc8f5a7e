"""Sensor faults (issue 20, item 2): a stuck sensor and an implausible first sample after init, on the C and its mirror.

Sources of the asserted numbers:

* issue 20: a sensor frozen for 0.5 s was never detected (85 % deviation), and an in-range glitch
  on the first sample after init (z = 2.0 on physical_load) became the jump test's reference, so
  the correct samples after it were rejected and FAULT latched 16-19 ms after switch-on;
* the rules of :mod:`cpgdesign.codegen.discrete`, recomputed here: ``stuck_limit =
  ceil(STUCK_PHASE / (omega dt))``, counted from a sample with ``|u_last| >= stuck_force =
  STUCK_FORCE_FRACTION x`` the orbit's largest force; ``CONFIRM`` samples before the reference
  is trusted;
* an encoder's dwell at a turning point of ``a sin(omega t)``: within one count ``q`` of the peak
  for ``2 sqrt(2 q / a) / omega`` (the parabola ``a (1 - (omega t)^2 / 2)``), shorter than the
  stuck limit for a 2048-count encoder on the joint of physical_load (0.16 s against 0.32 s).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from cpgdesign.codegen import CodegenSettings, discrete_controller
from cpgdesign.codegen.discrete import CONFIRM, STATUS_BITS, STUCK_PHASE
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.documents import load_design
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController

REJECTED, FAULT, STUCK = STATUS_BITS["INPUT_REJECTED"], STATUS_BITS["FAULT"], STATUS_BITS["SENSOR_STUCK"]
DESIGN = json.loads((GENERATED / "physical_load" / "design.json").read_text())
A, OMEGA = DESIGN["target"]["amplitude"], DESIGN["target"]["omega"]


@pytest.fixture(scope="module", params=["double", "float"])
def c(request, tmp_path_factory):
    host = HostController(read_manifest(GENERATED / "physical_load" / request.param), tmp_path_factory.mktemp("b"))
    assert host.warnings == ""
    return host


@pytest.fixture(scope="module")
def mirror():
    m = read_manifest(GENERATED / "physical_load" / "double")
    return discrete_controller(load_design(GENERATED / "physical_load" / "design.json"),
                               CodegenSettings.from_manifest(m.document))


def _target(n: int, dt: float, t0: float = 0.0) -> np.ndarray:
    return (A * np.sin(OMEGA * (t0 + np.arange(n) * dt)))[:, None]


def _settled(c: HostController) -> tuple[np.ndarray, int]:
    """Init, then the RIO open loop on its target past the soft start (its force on): the inputs and the next index."""
    env = c.manifest.document.envelope
    n = env.soft_start_samples + 4 * int(round(2 * math.pi / OMEGA / c.manifest.dt))
    z = _target(n + 20000, c.manifest.dt)
    c.init()
    for k in range(n):
        assert c.step(z[k])[1] == 0, k
    return z, n


def test_the_stuck_limit_and_force_follow_the_stated_rule(c):
    env = c.manifest.document.envelope
    assert env.stuck_limit == math.ceil(STUCK_PHASE / (OMEGA * c.manifest.dt) - 1e-9)
    assert (env.stuck_limit + 1) * c.manifest.dt < 0.5  # a sensor frozen for 0.5 s is caught
    header = (c.manifest.header).read_text()
    assert f"#define PHYSICAL_LOAD_STUCK_LIMIT {env.stuck_limit} " in header
    assert f"#define PHYSICAL_LOAD_CONFIRM {CONFIRM} " in header


def test_a_sensor_frozen_while_the_force_is_on_latches_fault_with_sensor_stuck(c):
    env = c.manifest.document.envelope
    z, k = _settled(c)
    while abs(c.full_state().u_last[0]) < env.stuck_force:  # to a sample with the force on
        assert c.step(z[k])[1] == 0
        k += 1
    frozen = z[k]
    sts = [c.step(frozen)[1] for _ in range(env.stuck_limit + 2)]
    # the first is a new sample; then stuck_limit repeats are counted and the next one latches
    assert all(s == 0 for s in sts[:env.stuck_limit + 1]), sts[:5]
    assert sts[env.stuck_limit + 1] == FAULT | STUCK
    assert c.step(z[k + 1])[1] == FAULT  # latched: a moving sample does not clear it
    c.init()
    assert c.step(z[0])[1] == 0


def test_a_quantized_encoder_on_the_orbit_is_not_stuck(c):
    """A 2048-count encoder on the joint: its samples repeat at every turning point for up to the dwell of the
    module notes, below the stuck limit: no FAULT over 3 periods with the force on."""
    env = c.manifest.document.envelope
    q = 2 * math.pi / 2048
    dwell = 2 * math.sqrt(2 * q / A) / OMEGA
    assert dwell < env.stuck_limit * c.manifest.dt  # the premise: 0.16 s < 0.32 s
    z, k = _settled(c)
    n = 3 * int(round(2 * math.pi / OMEGA / c.manifest.dt))
    repeats = 0
    for j in range(k, k + n):
        zq = q * np.round(z[j] / q)
        u, st = c.step(zq)
        assert not st & FAULT, j
        repeats = max(repeats, int(c.full_state().stuck[0]))
    assert repeats > 0  # the encoder did repeat with the test counting


def test_a_glitch_on_the_first_sample_after_init_does_not_become_the_reference(c):
    """z = 2.0 (in range, z_max 2.36) on the first sample, then the true motion: the next sample re-seeds the
    reference (INPUT_REJECTED once), and nothing else is rejected or faulted."""
    env = c.manifest.document.envelope
    assert 2.0 < env.z_max[0]
    z = _target(2000, c.manifest.dt, t0=0.3)
    c.init()
    sts = [c.step(np.array([2.0]))[1]] + [c.step(zk)[1] for zk in z]
    assert sts[0] == 0 and sts[1] == REJECTED
    assert all(s == 0 for s in sts[2:]), [i for i, s in enumerate(sts) if s][:5]
    assert c.full_state().z_good[0] == pytest.approx(z[-1, 0], rel=1e-6)


def test_a_sensor_that_never_agrees_after_init_faults(c):
    env = c.manifest.document.envelope
    c.init()
    sts = [c.step(np.array([(-1) ** k * 1.0]))[1] for k in range(env.reject_limit + 3)]
    assert all(s & REJECTED for s in sts[1:env.reject_limit + 1])
    assert sts[env.reject_limit + 1] & FAULT


def test_the_mirror_is_the_c_through_a_glitched_start_and_a_stuck_sensor(c, mirror):
    """The toolkit's step from init equals the C (double: bit for bit; float: the step's rounding) on the
    sequences above: a first-sample glitch, the orbit, then a frozen sample until FAULT."""
    env = mirror.envelope
    n = env.soft_start + 4000
    z = np.vstack([[[2.0]], _target(n, c.manifest.dt, t0=0.3)])
    z = np.vstack([z, np.repeat(z[-1:], env.stuck_limit + 3, axis=0)])
    c.init()
    state = mirror.init_state()
    for k, zk in enumerate(z):
        zr = c.as_real(zk)
        u, st = c.step(zr)
        state, u_py, st_py = mirror.step_state(state, zr)
        assert st == st_py, k
        tol = 0.0 if c.manifest.real == "double" else 1e-4 * max(1.0, float(np.abs(u_py).max()))
        assert np.all(np.abs(u - u_py) <= tol), k
        if c.manifest.real == "float":  # the float C and the double mirror drift apart: keep them together
            state = c.full_state()
    assert st & FAULT


def test_stuck_limit_option(tmp_path, run_cli):
    design = GENERATED / "physical_load" / "design.json"
    r = run_cli("codegen", design, "--stuck-limit", "0", "--out", tmp_path / "off")
    assert r.status == 0, r.err
    env = json.loads((tmp_path / "off" / "manifest.json").read_text())["envelope"]
    assert env["stuck_limit"] == 0 and "stuck_limit" in env["given"]
    for bad in ("-1", "1.5", str(2**31)):
        r = run_cli("codegen", design, "--stuck-limit", bad, "--out", tmp_path / "bad")
        assert r.status == 2 and "--stuck-limit" in r.err and len(r.err.strip().splitlines()) == 1, (bad, r.err)
        assert not (tmp_path / "bad").exists()


def test_a_copied_state_has_every_member_and_shares_no_array():
    """ControllerState.copy names its members: it must cover every member of STATE_FIELDS (the C struct's), each
    equal and none shared with the original."""
    from cpgdesign.codegen.discrete import STATE_FIELDS, ControllerState

    rng = np.random.default_rng(3)
    s = ControllerState(x=rng.standard_normal(4), z_good=rng.standard_normal(2), u_last=rng.standard_normal(2),
                        held=np.array([1, 2]), valid=np.array([3, 1]), fault=1, ramp=7, soft=11,
                        z_prev=rng.standard_normal(2), stuck=np.array([4, 0]), z_lp=rng.standard_normal(2),
                        z_mean=rng.standard_normal(2))
    c = s.copy()
    assert {f.name for f in dataclasses.fields(ControllerState)} == {k for k, *_ in STATE_FIELDS}
    assert c.equals(s)
    for key, _, length, _ in STATE_FIELDS:
        if length is not None:
            assert getattr(c, key) is not getattr(s, key), key
            getattr(c, key)[0] += 1
    assert not c.equals(s) and s.x[0] != c.x[0]

"""The generated step's envelope: input screening, state bounds, latched FAULT with its force ramp, output limits.

The C of the checked-in ``generated/<example>/{double,float}`` is built for the host
(:func:`cpgdesign.verification.build.build_host_library`) and driven through
:class:`cpgdesign.verification.drivers.HostController`, and through the ASan/UBSan
harness (:class:`cpgdesign.verification.drivers.SanitizedHarness`).  Where a number is
asserted its source is named:

* the glitch criteria are the issue's: after one bad sample of ``z``, ``|u|`` stays
  within 1.5 x its steady peak (at most one sample over), and the output is back on the
  undisturbed run within 1 % (of that peak) a few (3) periods later;
* the steady peak is the undisturbed run's own largest ``|u|`` over the period before the
  glitch; the period is the design's (``target.omega``, ``omega_d``, ``modal.omega``);
* the bounds are the design orbit's, through the rules of :mod:`cpgdesign.codegen.discrete`
  (``Z_MARGIN``, ``DZ_MARGIN``, ``X_MARGIN``, ``REJECT_PHASE``, ``FAULT_RAMP_PERIODS``)
  and :mod:`cpgdesign.codegen.controllers` (``RIO_U_MAX_FACTOR``), recomputed here from
  ``design.json`` and the design layer's orbit;
* the toolkit's step (:meth:`cpgdesign.codegen.discrete.DiscreteController.step_state`)
  from the C's whole state equals the C bit for bit in double (the same IEEE operations
  in the same order), and within one step's rounding ``n 2^-24`` in float (the bound of
  ``tests/codegen/codegen_c_test.py``).

The RIO is driven open loop by its design target (the issue's setting: the C does not
know whether the loop is closed); the AHO, whose force vanishes open loop on the natural
oscillation, in its ``fig33`` scenario's closed loop before the plant switch.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from cpgdesign.codegen import CodegenSettings, discrete_controller, generate
from cpgdesign.codegen.controllers import RIO_U_MAX_FACTOR, STATED_DIGITS, continuous_controller
from cpgdesign.codegen.discrete import (DZ_MARGIN, FAULT_RAMP_PERIODS, REJECT_PHASE, STATUS_BITS, X_MARGIN,
                                        Z_MARGIN)
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.analysis.orbit import rio_orbit
from cpgdesign.design.errors import SpecError
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.cosim import simulate_sampled
from cpgdesign.verification.drivers import HostController, SanitizedHarness
from cpgdesign.verification.scenarios import build_scenario

REALS = ("double", "float")
EXAMPLES = ("thesis_sec26", "physical_load", "two_dof_rayleigh", "thesis_fig33")
GLITCHES = (1e3, 1e6, 1e30, math.nan, math.inf)
REJECTED, FAULT, SATURATED = STATUS_BITS["INPUT_REJECTED"], STATUS_BITS["FAULT"], STATUS_BITS["SATURATED"]
#: Constants codegen derives are emitted at STATED_DIGITS significant digits (codegen/controllers.py).
STATED_REL = 0.5 * 10.0 ** (1 - STATED_DIGITS)
#: The issue's criteria.
PEAK_RATIO, BACK_WITHIN, BACK_AFTER_PERIODS = 1.5, 0.01, 3


def _doc(example: str) -> dict:
    return json.loads((GENERATED / example / "design.json").read_text())


def _omega(doc: dict) -> float:
    """The design's frequency (rad/s)."""
    if doc["controller"] == "rio":
        return doc["target"]["omega"]
    if doc["controller"] == "rio_modal":
        return doc["omega_d"]
    return doc["modal"]["omega"]


def _target(doc: dict, t: np.ndarray) -> np.ndarray:
    """The RIO's design target z_d at the times t, (N, nz)."""
    if doc["controller"] == "rio":
        return (doc["target"]["amplitude"] * np.sin(doc["target"]["omega"] * t))[:, None]
    mt = doc["modal_target"]
    zm = np.where(mt["excited"], mt["amplitude"], 0.0) * np.sin(doc["omega_d"] * t[:, None] + np.array(mt["phase"]))
    return zm @ np.array(doc["E"]).T


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    """``host(example, real)``: a HostController of the checked-in C (built once per module)."""
    build = tmp_path_factory.mktemp("build")
    cache = {}

    def _get(example: str, real: str) -> HostController:
        if (example, real) not in cache:
            c = HostController(read_manifest(GENERATED / example / real), build)
            assert c.warnings == "", c.warnings
            cache[example, real] = c
        return cache[example, real]

    return _get


def _run(c: HostController, z: np.ndarray, glitch_at: int | None = None, value: float = 0.0):
    """Open loop from init; ``z[glitch_at, 0]`` replaced by ``value``. Returns ``(u, status)``."""
    c.init()
    u = np.empty_like(z)
    st = np.empty(len(z), dtype=int)
    for k, zk in enumerate(z):
        if k == glitch_at:
            zk = zk.copy()
            zk[0] = value
        u[k], st[k] = c.step(zk)
    return u, st


def _closed_loop(c: HostController, example: str, t_end: float, glitch_at: int | None = None, value: float = 0.0):
    """The AHO in the closed loop of ``fig33`` up to ``t_end`` (before its plant switch at 30 s)."""
    sc = dataclasses.replace(build_scenario("fig33", _doc(example)), t_end=t_end)
    c.init()
    k = [0]

    def step(z):
        z = np.array(z, dtype=float)
        if k[0] == glitch_at:
            z[0] = value
        k[0] += 1
        return c.step(z)

    res = simulate_sampled(sc, step, c.manifest.dt)
    return res.u_c, res.status


@pytest.fixture(scope="module")
def undisturbed(host):
    """``undisturbed(example, real)``: ``(z or t_end, u, glitch sample, period in samples)`` of the run without
    a glitch (``z`` for the open-loop RIO, the closed loop's ``t_end`` for the AHO)."""
    cache = {}

    def _get(example: str, real: str):
        if (example, real) not in cache:
            c, doc = host(example, real), _doc(example)
            dt = c.manifest.dt
            P = int(round(2 * math.pi / _omega(doc) / dt))
            if doc["controller"] == "aho":
                kg = int(round(15.0 / dt))  # the run ends before the plant switch at 30 s
                z = (kg + (BACK_AFTER_PERIODS + 1) * P) * dt  # the closed loop's t_end
                u, st = _closed_loop(c, example, z)
            else:
                kg = 2 * P  # two design periods in: the open-loop RIO is on its way to the orbit
                t = np.arange(kg + (BACK_AFTER_PERIODS + 1) * P) * dt
                z = _target(doc, t)
                u, st = _run(c, z)
            assert not st.any(), "the undisturbed run must not touch the envelope"
            cache[example, real] = (z, u, kg, P)
        return cache[example, real]

    return _get


# ----------------------------------------------------------------------------- one glitch
@pytest.mark.parametrize("value", GLITCHES, ids=lambda v: f"{v:g}")
@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("example", EXAMPLES)
def test_one_glitch_is_rejected_and_leaves_no_trace(host, undisturbed, example, real, value):
    c = host(example, real)
    z, u0, kg, P = undisturbed(example, real)
    if np.ndim(z) == 0:  # the AHO: its closed loop
        u, st = _closed_loop(c, example, z, kg, value)
    else:
        u, st = _run(c, z, kg, value)
    assert st[kg] == REJECTED  # the glitch sample, and only it
    assert not np.delete(st, kg).any()
    steady = np.abs(u0[kg - P:kg]).max()
    over = np.abs(u[kg:]).max(axis=1) > PEAK_RATIO * steady
    assert over.sum() <= 1, over.sum()
    later = slice(kg + BACK_AFTER_PERIODS * P, None)
    assert np.abs(u[later] - u0[later]).max() <= BACK_WITHIN * steady


# ----------------------------------------------------------------------------- the C and the toolkit
def _glitchy(c: HostController, doc: dict, n_reject: int) -> tuple[np.ndarray, int]:
    """A sequence that exercises every path: each glitch kind, a finite jump, a dropout long enough
    to fault (``n_reject`` + 1 NaN in a row), the fault ramp; returns ``z`` and the sample of a re-init."""
    dt = c.manifest.dt
    m = c.manifest
    t = np.arange(3000) * dt
    if doc["controller"] == "aho":
        shape = np.linalg.solve(np.array(doc["modal"]["t_in"]), np.eye(m.nz))[:, 0]
        z = doc["params"]["amplitude"] * np.outer(np.sin(doc["modal"]["omega"] * t), shape)
    else:
        z = _target(doc, t)
    z = z.copy()
    for k, v in zip((100, 200, 300, 400, 500), GLITCHES):
        z[k, 0] = v
    z[600, -1] = -1e6
    env = m.document.envelope
    z[700, 0] += 10 * (env.dz_max[0] + (env.dz_noise or [0.0])[0])  # in range, but a jump
    z[800:801 + n_reject, 0] = math.nan  # one more than the limit: FAULT
    return z, 2000


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("example", EXAMPLES)
def test_toolkit_step_from_the_c_state_equals_the_c(host, example, real):
    """One step of the toolkit from the C's whole state, on a glitchy sequence: double exactly, float to n 2^-24."""
    c, doc = host(example, real), _doc(example)
    dc = discrete_controller(doc, CodegenSettings.from_manifest(c.manifest.document))
    z, reinit = _glitchy(c, doc, dc.envelope.reject_limit)
    u, st = c.run(z, reinit=reinit)
    full = c.full_states
    assert st[100] == st[200] == st[300] == st[400] == st[500] == st[600] == st[700] == REJECTED
    k_fault = 800 + dc.envelope.reject_limit  # the first rejected sample over the limit
    assert np.all(st[800:k_fault] == REJECTED) and st[k_fault] == REJECTED | FAULT
    assert np.all(st[k_fault + 1:reinit] == FAULT)
    assert not st[reinit:].any()  # init cleared FAULT
    zr = c.as_real(z)
    tol = 0.0 if real == "double" else dc.step_function.n_instructions() * 2.0**-24
    sx = np.abs(c.states).max(axis=0)
    su = max(np.abs(u).max(), 1e-300)
    for k in range(len(z)):
        start = dc.init_state() if k == reinit else full[k]
        if k == reinit and real == "float":
            start.x = c.as_real(start.x)
        nxt, u_py, st_py = dc.step_state(start, zr[k])
        assert st_py == st[k], k
        if real == "double":
            assert nxt.equals(full[k + 1]) and np.array_equal(u_py, u[k]), k
        else:
            assert (np.abs(nxt.x - full[k + 1].x) <= tol * sx).all() and (np.abs(u_py - u[k]) <= tol * su).all(), k
            assert np.array_equal(nxt.held, full[k + 1].held) and nxt.fault == full[k + 1].fault
            assert nxt.ramp == full[k + 1].ramp


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("example", EXAMPLES)
def test_sanitizer_harness_runs_the_glitchy_sequence_clean(host, tmp_path, example, real):
    c, doc = host(example, real), _doc(example)
    z, reinit = _glitchy(c, doc, c.manifest.document.envelope.reject_limit)
    u_host, st_host = c.run(z, reinit=reinit)
    harness = SanitizedHarness(c.manifest, tmp_path)
    u, st = harness.run(z, reinit=reinit)
    assert harness.report.clean, harness.report.stderr
    assert harness.warnings == ""
    np.testing.assert_array_equal(u, u_host)
    np.testing.assert_array_equal(st, st_host)
    np.testing.assert_array_equal(harness.states, c.states)


# ----------------------------------------------------------------------------- the envelope's rules
@pytest.mark.parametrize("example", ["thesis_sec26", "physical_load"])
def test_rio_envelope_is_the_design_orbit_with_its_margins(example):
    """z range, jump, state bounds, u_max, reject limit and ramp from x_d of (10) on the target (design layer)."""
    doc = _doc(example)
    env = json.loads((GENERATED / example / "double" / "manifest.json").read_text())["envelope"]
    p, tg, dt = doc["params"], doc["target"], 0.001
    a, w = tg["amplitude"], tg["omega"]
    orb = rio_orbit(p["h"], p["mu"], p["varpi"], a, w)
    pk, xk = np.abs(orb.x[:, 0]).max(), np.abs(orb.x[:, 1]).max()
    # derived constants are emitted at STATED_DIGITS significant digits: relative 5e-6 at most
    assert env["z_max"] == pytest.approx([Z_MARGIN * a], rel=STATED_REL)
    assert env["dz_max"] == pytest.approx([DZ_MARGIN * a * w * dt], rel=STATED_REL)
    # the state bound is the RIO's proven bound (codegen/state_bound.py); independently, the L1 norms of the
    # critically damped filter p'' + 2 varpi p' + varpi^2 p = w (impulse responses t e^-varpi t and
    # (1 - varpi t) e^-varpi t: 1/varpi^2 and 2/(e varpi)) with |w| <= 2 varpi (mu + |h| z_max):
    c = p["mu"] + abs(p["h"]) * env["z_max"][0]
    analytic = np.array([2 * c / p["varpi"]] * 2 + [4 * c / math.e] * 2)
    assert np.all(np.array(env["x_max"]) >= 1.01 * analytic * (1 - 1e-5))  # RK4's stages only add to it
    np.testing.assert_allclose(env["x_max"], 1.01 * analytic, rtol=0.01)
    assert np.all(np.array(env["x_max"]) > [pk, pk, xk, xk])  # it covers the closed-loop orbit
    u_orbit = 2 * abs(p["g"]) * np.tanh(xk)  # u = g l' Psi(pdot), l = (1, -1), on (pdot, -pdot)
    assert env["u_max"] == pytest.approx(RIO_U_MAX_FACTOR * u_orbit, rel=STATED_REL)
    assert env["u_max"] < 2 * abs(p["g"])  # below the RIO's intrinsic bound: SATURATED means something
    assert env["reject_limit"] == math.floor(REJECT_PHASE / (w * dt))
    assert env["fault_ramp_s"] == pytest.approx(FAULT_RAMP_PERIODS * 2 * math.pi / w, rel=1e-12)
    assert env["fault_ramp_samples"] == round(env["fault_ramp_s"] / dt)
    assert env["given"] == []


def test_aho_envelope_covers_the_plant_schedule():
    """thesis_fig33: (1, 2, 4) then (1, 5, 16): omega 2 then 4, d 2 then 5 (the schedule's own orbits)."""
    env = json.loads((GENERATED / "thesis_fig33" / "float" / "manifest.json").read_text())["envelope"]
    alpha, dt = _doc("thesis_fig33")["params"]["amplitude"], 0.001
    assert env["z_max"] == pytest.approx([Z_MARGIN * alpha], rel=STATED_REL)
    assert env["dz_max"] == pytest.approx([DZ_MARGIN * alpha * 4.0 * dt], rel=STATED_REL)  # the faster plant
    assert env["x_max"] == pytest.approx([X_MARGIN * alpha] * 2 + [X_MARGIN * 4.0, X_MARGIN * 5.0], rel=STATED_REL)
    assert env["reject_limit"] == math.floor(REJECT_PHASE / (4.0 * dt))
    assert env["fault_ramp_s"] == pytest.approx(FAULT_RAMP_PERIODS * 2 * math.pi / 2.0, rel=1e-12)


def test_options_override_the_derived_bounds_and_the_manifest_reproduces_them(tmp_path):
    s = CodegenSettings(z_max=2.0, dz_max=(0.5,), x_max=1.0, du_max=3.0, reject_limit=4, fault_ramp=0.1)
    generate(GENERATED / "thesis_sec26" / "design.json", tmp_path, s)
    m = read_manifest(tmp_path)
    env = m.document.envelope
    assert (env.z_max, env.dz_max, env.x_max, env.du_max) == ([2.0], [0.5], [1.0] * 4, 3.0)
    assert (env.reject_limit, env.fault_ramp_s, env.fault_ramp_samples) == (4, 0.1, 100)
    assert sorted(env.given) == sorted(["z_max", "dz_max", "x_max", "du_max", "reject_limit", "fault_ramp"])
    header = (tmp_path / "thesis_sec26.h").read_text()
    assert "#define THESIS_SEC26_REJECT_LIMIT 4" in header and "given with --z-max" in header
    dc = discrete_controller(_doc("thesis_sec26"), CodegenSettings.from_manifest(m.document))
    assert dc.envelope.z_max.tolist() == [2.0] and dc.envelope.fault_ramp == 100


@pytest.mark.parametrize("settings,message", [
    ({"z_max": (1.0, 2.0)}, r"^--z-max: needs one value or 1 \(one per DOF\); got 2"),
    ({"x_max": (1.0, 2.0)}, r"^--x-max: needs one value or 4 \(one per state\); got 2"),
])
def test_an_override_of_the_wrong_length_names_the_option(settings, message):
    with pytest.raises(SpecError, match=message):
        discrete_controller(_doc("thesis_sec26"), CodegenSettings(**settings))


def test_state_bounds_below_the_initial_state_are_refused():
    # thesis_fig33's initial state is (0, 1, 2, 0) (the x0 table of generated/thesis_fig33/float/thesis_fig33.c):
    # x_max 1.5 does not contain x[2] = 2
    with pytest.raises(SpecError, match=r"--x-max \[1\.5, 1\.5, 1\.5, 1\.5\] does not contain the initial state "
                                        r"\[0\.0, 1\.0, 2\.0, 0\.0\]"):
        discrete_controller(_doc("thesis_fig33"), CodegenSettings(x_max=1.5))
    assert discrete_controller(_doc("thesis_fig33"), CodegenSettings(x_max=2.0)).envelope.x_max.tolist() == [2.0] * 4


@pytest.mark.parametrize("settings,message", [
    ({"z_max": -1.0}, r"^--z-max: must be > 0"),
    ({"dz_max": math.nan}, r"^--dz-max: must be finite"),
    ({"du_max": 0.0}, r"^--du-max: must be > 0"),
    ({"reject_limit": -1}, r"^--reject-limit: must be in"),
    ({"reject_limit": 1.5}, r"^--reject-limit: must be an integer"),
    ({"fault_ramp": math.inf}, r"^--fault-ramp: must be finite"),
    ({"x_max": ()}, r"^--x-max: must not be empty"),
])
def test_envelope_settings_check_themselves(settings, message):
    with pytest.raises(SpecError, match=message):
        CodegenSettings(**settings)


# ----------------------------------------------------------------------------- FAULT
def _settle(c: HostController, doc: dict, n: int = 1500) -> np.ndarray:
    """Run the design motion from init (the RIO open loop on its target, the AHO on its natural
    oscillation) so that the last output is not zero; returns the last z."""
    t = np.arange(n) * c.manifest.dt
    if doc["controller"] == "aho":
        shape = np.linalg.solve(np.array(doc["modal"]["t_in"]), np.eye(c.manifest.nz))[:, 0]
        z = doc["params"]["amplitude"] * np.outer(np.cos(doc["modal"]["omega"] * t), shape)
    else:
        z = _target(doc, t + 0.3)
    c.init()
    for zk in z:
        u, st = c.step(zk)
        assert st == 0
    return z[-1]


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("example", EXAMPLES)
def test_state_outside_its_bounds_latches_fault_and_ramps_the_force_to_zero(host, example, real):
    c, doc = host(example, real), _doc(example)
    env = c.manifest.document.envelope
    z = _settle(c, doc)
    before = c.full_state()
    assert np.abs(before.u_last).max() > 0
    x = before.x.copy()
    x[0] = 2.0 * env.x_max[0]  # pushed outside its bound
    c.set_state(x)
    N = env.fault_ramp_samples
    assert N * c.manifest.dt == pytest.approx(env.fault_ramp_s, abs=c.manifest.dt / 2)  # the configured time
    us, sts = [], []
    held = x.copy()
    held[0] = 0.0  # set to 0 by the first step (the header's contract: the state within its bounds), then frozen
    for _ in range(N + 10):
        u, st = c.step(z)
        us.append(u)
        sts.append(st)
        assert np.array_equal(c.state(), c.as_real(held))  # frozen
    us = np.array(us)
    assert all(s == FAULT for s in sts)
    # the ramp: linear from the last output to 0 over N samples, u_j = u_last (N - 1 - j) / N
    j = np.arange(N)[:, None]
    expected = before.u_last[None, :] * (N - 1 - j) / N
    np.testing.assert_allclose(us[:N], expected, rtol=1e-6, atol=1e-6 * np.abs(before.u_last).max())
    assert np.all(us[N - 1:] == 0.0)
    steps = np.abs(np.diff(np.vstack([before.u_last, us[:N]]), axis=0))
    # no step: 1/N of the last output per sample (1e-3: float rounding of the differences)
    assert steps.max() <= np.abs(before.u_last).max() / N * (1 + 1e-3)
    c.init()  # init clears the latch
    u, st = c.step(z)
    assert st == 0
    if doc["controller"] == "aho":  # its force from the state at the sample's end (docs/c_api.md): y2 barely moved
        assert np.all(np.abs(u) <= 1e-2 * c.manifest.u_max)
    else:
        assert np.all(u == 0.0)


@pytest.mark.parametrize("real", REALS)
def test_more_than_reject_limit_rejected_samples_fault(host, real):
    c, doc = host("physical_load", real), _doc("physical_load")
    limit = c.manifest.document.envelope.reject_limit
    z = _settle(c, doc)
    for k in range(limit):
        u, st = c.step(np.array([math.nan]))
        assert st == REJECTED, k
    u, st = c.step(np.array([math.nan]))  # one more than the limit
    assert st == REJECTED | FAULT
    N = c.manifest.document.envelope.fault_ramp_samples
    assert np.allclose(u, c.full_state().u_last * (N - 1) / N)  # the first sample of the ramp
    u, st = c.step(z)  # a good sample does not clear FAULT
    assert st == FAULT


def test_a_jump_in_range_is_rejected_and_the_allowance_grows_with_the_held_samples(host):
    c, doc = host("thesis_sec26", "double"), _doc("thesis_sec26")
    env = c.manifest.document.envelope
    dz, noise = env.dz_max[0], env.dz_noise[0]
    z = _settle(c, doc)
    good = c.full_state().z_good[0]
    u, st = c.step(np.array([good + 1.01 * (dz + noise)]))  # in range (6), but past the jump allowance
    assert st == REJECTED and c.full_state().z_good[0] == good
    u, st = c.step(np.array([good + 1.9 * dz + noise]))  # 1 held: 2 dz + dz_noise allowed
    assert st == 0 and c.full_state().z_good[0] == good + 1.9 * dz + noise


def test_soft_start_checks_the_first_sample_against_the_range_only(host):
    """Switched on mid-motion: the first z (far from 0) is accepted; out of range it is not."""
    c = host("physical_load", "double")
    env = c.manifest.document.envelope
    c.init()
    u, st = c.step(np.array([0.9 * env.z_max[0]]))
    assert st == 0 and np.all(u == 0.0)  # the RIO at rest: no force yet
    c.init()
    u, st = c.step(np.array([1.1 * env.z_max[0]]))
    assert st == REJECTED and c.full_state().valid[0] == 0


# ----------------------------------------------------------------------------- output limits
@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("example", ["thesis_sec26", "two_dof_rayleigh"])
def test_saturated_fires_when_the_orbit_force_exceeds_a_lowered_u_max(tmp_path, example, real):
    doc = _doc(example)
    u_orbit = continuous_controller(doc).orbit.u_peak  # the design orbit's force peak
    u_max = 0.5 * u_orbit
    generate(GENERATED / example / "design.json", tmp_path, CodegenSettings(real=real, u_max=u_max))
    c = HostController(read_manifest(tmp_path), tmp_path / "build")
    P = int(round(2 * math.pi / _omega(doc) / c.manifest.dt))
    z = _target(doc, np.arange(30 * P) * c.manifest.dt)
    u, st = _run(c, z)
    assert np.any(st & SATURATED) and set(np.unique(st)) <= {0, SATURATED}
    assert np.abs(u).max() <= c.as_real([u_max])[0]


def test_slew_limit_bounds_the_change_of_the_force(host):
    """A last output far from the step's force: the change is limited to du_max and flagged SATURATED."""
    c, doc = host("thesis_sec26", "double"), _doc("thesis_sec26")
    du = c.manifest.document.envelope.du_max
    z = _settle(c, doc)
    st0 = c.full_state()
    u_free, _ = c.step(z)
    pushed = dataclasses.replace(st0, u_last=st0.u_last - 10 * du)
    c.set_full_state(pushed)
    u, st = c.step(z)
    assert st == SATURATED and u[0] == (st0.u_last[0] - 10 * du) + du and u[0] < u_free[0]
    # the toolkit's step from the same state: the same, exactly (double)
    dc = discrete_controller(doc, CodegenSettings.from_manifest(c.manifest.document))
    nxt, u_py, st_py = dc.step_state(pushed, z)
    assert st_py == st and np.array_equal(u_py, u) and nxt.equals(c.full_state())


@pytest.mark.parametrize("real", REALS)
def test_rio_on_a_bench_stays_inside_its_envelope(host, real):
    """physical_load outside the closed loop (issue 19): driven open loop by exactly z_d for 300 s (its forced
    multiplier 1.037, design.json, makes the RIO leave x_d for a larger oscillation), and as the issue's CMake
    consumer fed z = 0.3 sin 2t for 20 s (status 40 then: FAULT as soon as the state left 6 x the orbit).  The
    state stays within the proven bound, so no FAULT; so do random inputs anywhere in the range the screen
    lets through (|z| <= Z_MAX, jumps <= DZ_MAX)."""
    c, doc = host("physical_load", real), _doc("physical_load")
    assert doc["forced_floquet_max"] > 1  # the setting the issue measured
    env = c.manifest.document.envelope
    x_max, zmax, dzmax = np.array(env.x_max), env.z_max[0], env.dz_max[0]
    dt = c.manifest.dt
    t = np.arange(int(round(300.0 / dt))) * dt
    orb = rio_orbit(doc["params"]["h"], doc["params"]["mu"], doc["params"]["varpi"], doc["target"]["amplitude"],
                    doc["target"]["omega"])
    old_bound = X_MARGIN * np.abs(orb.x[:, 1]).max()  # the rate bound before: 6 x the orbit's peak
    rng = np.random.default_rng(7)
    ramped = np.empty(20000)  # sweeps at the jump limit between random turns, reflected at the range limit
    zk, direction = 0.0, 1.0
    for k in range(ramped.size):
        direction = -direction if rng.random() < 2e-3 or abs(zk) > 0.99 * zmax else direction
        zk = float(np.clip(zk + direction * 0.99 * dzmax, -0.999 * zmax, 0.999 * zmax))
        ramped[k] = zk
    peaks = []
    for z in (_target(doc, t), 0.3 * np.sin(2 * t[:20000])[:, None], ramped[:, None]):
        _, st = c.run(z)
        assert not np.any(st & FAULT)
        peak = np.abs(c.states).max(axis=0)
        assert np.all(peak <= x_max)
        peaks.append(peak[2])
    assert max(peaks) > old_bound  # the old bound would have faulted

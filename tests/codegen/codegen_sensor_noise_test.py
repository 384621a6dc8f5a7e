"""The input screen for real sensors (issue 20, item 1): the jump test's allowance for the stated sensor noise.

Sources of the asserted numbers:

* issue 20's targets: on the rig scenario with white sensor noise of 1, 3 and 5 % of the
  amplitude the shipped physical_load C rejects under 1 % of the samples, latches no FAULT and
  tracks within 1.5 x of the same loop with the screen off (a C generated from the same design
  with ``--dz-max 2 --sensor-noise 0``, run here);
* the rules of :mod:`cpgdesign.codegen.discrete`, recomputed here: the default sensor noise
  ``SENSOR_NOISE_FRACTION`` x the orbit's amplitude, ``dz_noise = NOISE_SIGMAS sigma``, and the
  jump test ``|z - z_good| <= dz_max (held + 1) + dz_noise``, against the C;
* one glitch of 10 stated noise levels is rejected in its sample, and a burst of more than
  ``reject_limit`` latches FAULT (issue 20).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpgdesign.codegen import CodegenSettings, generate
from cpgdesign.codegen.controllers import stated
from cpgdesign.codegen.discrete import NOISE_SIGMAS, SENSOR_NOISE_FRACTION, STATUS_BITS, discrete_controller
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController
from cpgdesign.verification.run import closed_loop

REJECTED, FAULT = STATUS_BITS["INPUT_REJECTED"], STATUS_BITS["FAULT"]
SHIPPED = GENERATED / "physical_load" / "double"
DESIGN = json.loads((GENERATED / "physical_load" / "design.json").read_text())
A, OMEGA = DESIGN["target"]["amplitude"], DESIGN["target"]["omega"]


@pytest.fixture(scope="module")
def screen_off(tmp_path_factory):
    out = tmp_path_factory.mktemp("off") / "c"
    generate(GENERATED / "physical_load" / "design.json", out, CodegenSettings(dz_max=2.0, sensor_noise=0.0))
    return out


@pytest.fixture(scope="module")
def shipped_host(tmp_path_factory):
    c = HostController(read_manifest(SHIPPED), tmp_path_factory.mktemp("build"))
    assert c.warnings == ""
    return c


def _rig(tmp_path, frac: float):
    p = tmp_path / f"rig_{frac:g}.toml"
    p.write_text(f"[rig]\nnoise_std = {frac * A!r}\n")
    return p


@pytest.mark.parametrize("frac", [0.01, 0.03, 0.05])
def test_rig_with_sensor_noise_rejects_under_one_percent_and_tracks_as_unscreened(tmp_path, screen_off, frac):
    rig = _rig(tmp_path, frac)
    res, win = closed_loop(SHIPPED, scenario="rig", rig=rig, build_dir=tmp_path / "b1")
    off, win_off = closed_loop(screen_off, scenario="rig", rig=rig, build_dir=tmp_path / "b2")
    rejected = np.mean((res.status & REJECTED) != 0)
    assert rejected < 0.01, rejected
    assert not np.any(res.status & FAULT)
    assert not np.any(off.status & REJECTED)  # the screen is off there
    track, track_off = win["last 10 periods"]["tracking_error"], win_off["last 10 periods"]["tracking_error"]
    assert track <= 1.5 * track_off, (track, track_off)


def test_the_default_noise_and_allowance_follow_the_stated_rule():
    env = read_manifest(SHIPPED).document.envelope
    assert env.sensor_noise == [stated(SENSOR_NOISE_FRACTION * A)]
    assert env.dz_noise == [stated(NOISE_SIGMAS * env.sensor_noise[0])]
    header = (SHIPPED / "physical_load.h").read_text()
    assert f"#define PHYSICAL_LOAD_DZ_NOISE_0 {env.dz_noise[0]!r}" in header


def _orbit_samples(n: int, dt: float) -> np.ndarray:
    """The design target z_d = A sin(omega t), the RIO open loop's input (from t = 0.3 s)."""
    return (A * np.sin(OMEGA * (0.3 + np.arange(n) * dt)))[:, None]


def test_a_glitch_of_ten_noise_levels_is_rejected_in_its_sample_and_a_burst_faults(shipped_host):
    c = shipped_host
    env = c.manifest.document.envelope
    sigma = env.sensor_noise[0]
    z = _orbit_samples(2000 + env.reject_limit + 5, c.manifest.dt)
    c.init()
    for zk in z[:1500]:
        assert c.step(zk)[1] == 0
    _, st = c.step(z[1500] + 10 * sigma)  # one glitch of 10 stated noise levels
    assert st & REJECTED
    assert c.step(z[1501])[1] == 0  # the next good sample is accepted
    # a burst farther than the held value's allowance ever grows within the limit, (reject_limit + 1) dz_max
    # + dz_noise: rejected, held, then FAULT one past the limit (alternating signs: no step to accept)
    big = 1.01 * ((env.reject_limit + 1) * env.dz_max[0] + env.dz_noise[0]) + A * OMEGA * c.manifest.dt * 100
    for k in range(env.reject_limit):
        assert c.step(z[1502 + k] + (-1) ** k * big)[1] == REJECTED, k
    assert c.step(z[1502 + env.reject_limit] + big)[1] & FAULT


_MIRROR = {}


def _mirror(c: HostController):
    """The toolkit's step with the C's manifest settings (built once)."""
    if "dc" not in _MIRROR:
        from cpgdesign.design.documents import load_design

        _MIRROR["dc"] = discrete_controller(load_design(GENERATED / "physical_load" / "design.json"),
                                            CodegenSettings.from_manifest(c.manifest.document))
    return _MIRROR["dc"]


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(jump=st.floats(-0.5, 0.5), at=st.integers(1, 800))
def test_the_jump_test_is_the_stated_rule_in_c_and_in_the_mirror(shipped_host, jump, at):
    """A sample off the orbit by ``jump`` is rejected exactly when ``|z - z_good| > dz_max + dz_noise``; the
    toolkit's step (the C's Python mirror) agrees with the C on every sample."""
    c = shipped_host
    dc = _mirror(c)
    env = dc.envelope
    z = _orbit_samples(at + 2, c.manifest.dt)
    z[at] += jump
    c.init()
    state = dc.init_state()
    for k, zk in enumerate(z):
        u, status = c.step(zk)
        state, u_py, status_py = dc.step_state(state, zk)
        assert status == status_py and np.array_equal(u, u_py), k
    jumped = abs(float(z[at, 0]) - float(z[at - 1, 0])) > env.dz_max[0] + env.dz_noise[0]
    outside = abs(float(z[at, 0])) > env.z_max[0]
    c.init()
    for k in range(at + 1):
        _, status = c.step(z[k])
    assert bool(status & REJECTED) == (jumped or outside)


def test_sensor_noise_option_is_recorded_and_checked(tmp_path, run_cli):
    res = run_cli("codegen", GENERATED / "physical_load" / "design.json", "--sensor-noise", "0.002",
                  "--out", tmp_path / "c")
    assert res.status == 0, res.err
    env = json.loads((tmp_path / "c" / "manifest.json").read_text())["envelope"]
    assert env["sensor_noise"] == [0.002] and env["dz_noise"] == [stated(NOISE_SIGMAS * 0.002)]
    assert "sensor_noise" in env["given"]
    for bad, says in (("-1", "--sensor-noise: must be >= 0"), ("nan", "--sensor-noise: must be finite"),
                      ("0.1,0.2", "--sensor-noise: needs one value or 1")):
        r = run_cli("codegen", GENERATED / "physical_load" / "design.json", "--sensor-noise", bad,
                    "--out", tmp_path / bad)
        assert r.status == 2 and says in r.err and "\n" not in r.err.strip(), (bad, r.err)
        assert not (tmp_path / bad).exists()
    assert math.isclose(NOISE_SIGMAS, 5.0)

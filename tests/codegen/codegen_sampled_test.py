"""The sampled-data certificate (codegen/sampled.py) against independent computations.

Sources of the asserted numbers:

* the continuous-time certificate of each bundled design (``design.json`` ``floquet_max``,
  ``closed_loop_floquet_max``: the monodromy of (14) / the full loop / Lemma 1, computed by
  the design layer with its own orbit and integrator): the sampled loop's multiplier must
  tend to it as ``dt -> 0``, at first order in ``dt`` (a zero-order hold and a one-sample
  output delay are ``O(dt)`` perturbations), so the Richardson extrapolation
  ``2 f(dt/2) - f(dt)`` lands on it;
* Theorem 1's compensation as recorded by the design (``damping_compensation.error``): the
  sampled error tends to it as ``dt -> 0``;
* the generated C itself, in a long closed loop with the verification's plant and human
  (``verification/cosim.py``, a different integration of the same world): the decay rate of
  a perturbation over whole periods is the largest multiplier;
* the exit codes and manifest keys of docs/commands.md (codegen: 3 when the certificate
  fails, the longest rate that holds with ``--dt auto``).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpgdesign.cli.commands.codegen import run_codegen
from cpgdesign.cli.status import ExitCode
from cpgdesign.codegen.discrete import discrete_controller
from cpgdesign.codegen.generate import generate
from cpgdesign.codegen.sampled import RATES_HZ, sampled_certificate, sampled_world
from cpgdesign.codegen.settings import CodegenSettings
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design import load_design

from conftest import assert_bad_input


def _doc(name):
    return load_design(GENERATED / name / "design.json")


def _cert(name, dt, **settings):
    doc = _doc(name)
    return sampled_certificate(doc, discrete_controller(doc, CodegenSettings(dt=dt, **settings)))


@pytest.mark.parametrize("name, key", [("physical_load", "floquet_max"), ("two_dof_rayleigh", "closed_loop_floquet_max")])
def test_sampled_multiplier_tends_to_the_continuous_certificate_at_first_order(name, key):
    cont = getattr(_doc(name), key)
    f1, f2 = (_cert(name, dt).floquet_max for dt in (0.002, 0.001))
    assert abs(f2 - cont) < abs(f1 - cont)  # closer at the shorter dt
    richardson = 2 * f2 - f1  # first-order error removed
    assert abs(richardson - cont) < 0.2 * abs(f2 - cont) + 1e-6


def test_sampled_compensation_tends_to_the_design_s_theorem1_error():
    doc = _doc("physical_load")
    errs = [_cert("physical_load", dt).compensation["error"] for dt in (0.002, 0.001)]
    cont = doc.damping_compensation["error"]
    assert errs[1] < errs[0]
    assert errs[1] / errs[0] == pytest.approx(0.5, abs=0.05)  # first order in dt
    assert _cert("physical_load", 0.001).compensation["continuous_error"] == pytest.approx(cont, rel=1e-6)


def test_a_dt_not_commensurate_with_the_period_is_bracketed():
    doc = _doc("thesis_sec26")
    world = sampled_world(doc)
    c = _cert("thesis_sec26", 0.001)
    T = world.period
    assert len(c.points) == 2
    lo, hi = sorted(p.dt for p in c.points)
    assert lo <= 0.001 <= hi and hi - lo < 0.001**2 / T * 1.01
    assert {p.samples for p in c.points} == {math.floor(T / 0.001), math.ceil(T / 0.001)}
    assert c.floquet_max == max(p.floquet_max for p in c.points)
    assert c.spread < 1e-5  # across a 1e-7 s bracket the multiplier barely moves


def test_the_aho_trivial_multiplier_stays_near_one():
    c = _cert("thesis_fig33", 0.001)
    (p,) = c.points
    assert p.trivial_defect < 5e-3
    assert c.floquet_max == pytest.approx(_doc("thesis_fig33").floquet_max, abs=0.01)


def _manifest(d):
    return json.loads((d / "manifest.json").read_text())


def test_codegen_exits_3_on_a_dt_that_loses_the_certificate(tmp_path):
    design = GENERATED / "physical_load" / "design.json"
    out = tmp_path / "refused"
    assert run_codegen(design, out, dt=0.005) == ExitCode.NOT_VERIFIED
    assert not out.exists()  # nothing written
    forced = tmp_path / "forced"
    assert run_codegen(design, forced, dt=0.005, force=True) == ExitCode.NOT_VERIFIED
    m = _manifest(forced)
    assert m["sampled_certified"] is False and "compensation" in m["sampled"]["problem"]


def test_codegen_accepts_a_long_dt_the_sampled_loop_holds(tmp_path):
    # dt * rho beyond the old rule of thumb (0.5): AHO fig33 rho = 4 1/s at dt = 0.15 s; RIO physical_load
    # rho = 37.3 1/s at dt = 0.02 s with the compensation tolerance opened (its multiplier is 0.158 there)
    assert run_codegen(GENERATED / "thesis_fig33" / "design.json", tmp_path / "aho", dt=0.15) == ExitCode.OK
    m = _manifest(tmp_path / "aho")
    assert m["sampled_certified"] is True and m["fastest_rate"] * m["dt"] > 0.5
    # at 50 Hz the RIO loop holds (multiplier < 1) but its force is a sample late on a heavily damped load: the
    # steady tracking error (0.13) is what refuses it, not a rule of thumb on dt * rho
    assert run_codegen(GENERATED / "physical_load" / "design.json", tmp_path / "rio", dt=0.02,
                       compensation_tol=1.0, force=True) == ExitCode.NOT_VERIFIED
    m = _manifest(tmp_path / "rio")
    assert m["sampled_certified"] is False and m["sampled_floquet_max"] < 1
    assert m["sampled"]["tracking_error"] > m["sampled"]["tracking_max"] == 1e-3
    assert "tracking error" in m["sampled"]["problem"]


@pytest.mark.parametrize("name", ["physical_load", "two_dof_rayleigh", "thesis_fig33"])
def test_dt_auto_takes_the_longest_usual_rate_that_holds(tmp_path, name):
    out = tmp_path / name
    assert run_codegen(GENERATED / name / "design.json", out, dt="auto") == ExitCode.OK
    m = _manifest(out)
    rate = round(1 / m["dt"])
    assert rate in RATES_HZ and m["sampled_certified"] is True
    assert (out / "sampled.png").stat().st_size > 0
    slower = [r for r in RATES_HZ if r < rate]
    if slower:  # the next longer dt does not hold (an independent certificate at that rate)
        assert not _cert(name, 1.0 / max(slower)).certified


def _loop(c, sc, point, x0, dt, periodic=True):
    """The C in the verification's closed loop from the sampled orbit's state ``x0`` (plant and controller).

    The envelope's memory is the orbit's sample before: the last one of the period (``periodic``), or, on
    the AHO's invariant circle, the first sample's own values (the jump and slew checks then see a change
    of one sample's size at most)."""
    from cpgdesign.codegen.discrete import ControllerState
    from cpgdesign.verification.cosim import simulate_sampled

    n = sc.n
    z_prev, u_prev = (point.states[:n, -2], point.forces[:, -1]) if periodic else (x0[:n], point.forces[:, 0])
    c.init()
    c.set_full_state(ControllerState(x=x0[2 * n:], z_good=z_prev, u_last=u_prev,
                                     held=np.zeros(n, dtype=int), valid=np.ones(n, dtype=int)))
    res = simulate_sampled(dataclasses.replace(sc, xp0=x0[:2 * n]), c.step, dt)
    return np.column_stack([res.z, res.zdot])


@pytest.mark.requires_tools("gcc")
@pytest.mark.parametrize("name, periods", [("thesis_sec26", 8), ("two_dof_rayleigh", 12)])
def test_perturbation_decay_of_the_generated_c_matches_the_sampled_multiplier(tmp_path, name, periods):
    """A perturbation along the dominant eigenvector decays in the C's loop by the sampled multiplier per period."""
    from cpgdesign.verification.build import read_manifest
    from cpgdesign.verification.drivers import HostController
    from cpgdesign.verification.scenarios import build_scenario

    doc = _doc(name)
    world = sampled_world(doc)
    n = int(round(world.period / 0.001))
    dt = world.period / n  # commensurate: the orbit repeats every n samples
    settings = CodegenSettings(dt=dt, soft_start=0)
    cert = sampled_certificate(doc, discrete_controller(doc, settings))
    (point,) = cert.points
    lam, vec = np.linalg.eig(point.monodromy)
    i = int(np.argmax(np.abs(lam)))
    v = vec[:, i] / np.abs(vec[:, i]).max()
    x0 = point.states[:, 0]
    gen = tmp_path / "gen"
    generate(GENERATED / name / "design.json", gen, settings)
    c = HostController(read_manifest(gen), tmp_path / "build")
    sc = dataclasses.replace(build_scenario("nominal", doc), t_end=(periods + 0.5) * world.period)
    ref = _loop(c, sc, point, x0, dt)
    eps = 1e-6 * np.abs(x0).max()
    # M^k (a + j b) = lam^k (a + j b): the runs from x0 + eps a and x0 + eps b combine into eps lam^k v, whose
    # plant part shrinks by exactly |lam| per period (a complex pair rotates; the combination does not)
    resp = (_loop(c, sc, point, x0 + eps * np.real(v), dt) - ref).astype(complex)
    if np.iscomplexobj(vec) and abs(lam[i].imag) > 0:
        resp = resp + 1j * (_loop(c, sc, point, x0 + eps * np.imag(v), dt) - ref)
    d = np.array([np.linalg.norm(resp[k * n]) for k in range(1, periods + 1)])
    rate = (d[-1] / d[0]) ** (1.0 / (periods - 1))
    assert np.abs(ref[n * periods] - x0[:2 * sc.n]).max() < 1e-6 * np.abs(x0).max()  # the C stays on the orbit
    assert d[-1] > 1e-13  # above rounding
    assert rate == pytest.approx(abs(lam[i]), rel=0.01)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=st.one_of(st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not 0 < v < 2.0),
                       st.floats(min_value=1e-300, max_value=2e-6),
                       st.text(min_size=1, max_size=12).filter(lambda s: s.strip().lower() != "auto")))
def test_bad_dt_is_exit_2_naming_it_and_writes_nothing(run_cli, tmp_path, value):
    """Any --dt that is not a usable sample time: not a number, <= 0, beyond Nyquist or too short to certify."""
    if isinstance(value, str):
        try:
            float(value)
            return  # a number in text form: covered by the float strategies
        except ValueError:
            pass
    out = tmp_path / "out"
    res = run_cli("codegen", GENERATED / "physical_load" / "design.json", "--dt", str(value), "--out", out)
    assert_bad_input(res, "--dt", out)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not 0 <= v <= 10))
def test_bad_compensation_tol_is_exit_2_naming_it(run_cli, tmp_path, value):
    out = tmp_path / "out"
    res = run_cli("codegen", GENERATED / "physical_load" / "design.json", "--compensation-tol", str(value),
                  "--out", out)
    assert_bad_input(res, "--compensation-tol", out)


@pytest.mark.requires_tools("gcc")
def test_aho_perturbation_decay_of_the_generated_c_matches_the_sampled_multiplier(tmp_path):
    """The AHO (thesis Fig. 3.4, 3 DOF, its slow mode 0.982): a perturbation along the dominant non-trivial
    eigenvector of the N-sample linearization on the invariant circle decays in the C's loop by that multiplier
    per N samples (the trivial direction, a phase shift along the circle, is not excited)."""
    from cpgdesign.verification.build import read_manifest
    from cpgdesign.verification.drivers import HostController
    from cpgdesign.verification.scenarios import build_scenario

    name, periods, dt = "thesis_fig34", 16, 0.001
    doc = _doc(name)
    settings = CodegenSettings(dt=dt)
    (point,) = sampled_certificate(doc, discrete_controller(doc, settings)).points
    lam, vec = np.linalg.eig(point.monodromy)
    trivial = int(np.argmin(np.abs(lam - 1)))
    i = max((j for j in range(lam.size) if j != trivial), key=lambda j: abs(lam[j]))
    v = vec[:, i] / np.abs(vec[:, i]).max()
    x0, n = point.states[:, 0], point.samples
    gen = tmp_path / "gen"
    generate(GENERATED / name / "design.json", gen, settings)
    c = HostController(read_manifest(gen), tmp_path / "build")
    sc = dataclasses.replace(build_scenario("nominal", doc), t_end=(periods + 0.5) * n * dt)
    ref = _loop(c, sc, point, x0, dt, periodic=False)
    eps = 1e-6 * np.abs(x0).max()
    resp = (_loop(c, sc, point, x0 + eps * np.real(v), dt, periodic=False) - ref).astype(complex)
    if abs(lam[i].imag) > 0:
        resp = resp + 1j * (_loop(c, sc, point, x0 + eps * np.imag(v), dt, periodic=False) - ref)
    d = np.array([np.linalg.norm(resp[k * n]) for k in range(1, periods + 1)])
    rate = (d[-1] / d[0]) ** (1.0 / (periods - 1))
    assert abs(lam[trivial] - 1) < 1e-3 and d[-1] > 1e-13
    assert rate == pytest.approx(abs(lam[i]), rel=0.01)


# ----------------------------------------------------------------------------- the sampled loop's tracking
def test_the_certified_tracking_error_is_what_verify_measures(tmp_path):
    """The certificate's steady tracking error on the sampled orbit against ``verify --scenario nominal``'s
    ``tracking_error`` on the shipped C (an independent run: the perturbed start, settled, the last 10 periods)."""
    from cpgdesign.design.analysis.sample_map import steady_tracking_error
    from cpgdesign.verification.run import verify

    m = _manifest(GENERATED / "physical_load" / "double")
    r = verify(GENERATED / "physical_load" / "double", scenario="nominal", build_dir=tmp_path,
               with_without=False).document.to_dict()
    assert m["sampled"]["tracking_error"] == pytest.approx(r["tracking_error"], rel=0.02)
    # the design layer's prediction (its own discrete step, no envelope) is the certificate's to its substeps
    assert steady_tracking_error(_doc("physical_load"), m["dt"]) == pytest.approx(m["sampled"]["tracking_error"],
                                                                                    rel=0.02)


def test_codegen_refuses_a_design_whose_sampled_loop_tracks_off_the_limit(run_cli, write_spec, tmp_path):
    """The heavily damped load of tests/design/design_rio_choose_test.py HEAVY_DAMPING with the largest feasible delta
    given: every continuous condition holds, the C at 1 ms tracks 1.0016e-3 in verify --scenario nominal."""
    spec = write_spec("""
        name = "heavy"
        [plant]
        m = 0.8427
        d = 25.58
        k = 0.0
        [target]
        amplitude = 0.2412
        omega = 2.234
        [human]
        alpha = 0.63
        beta = -0.72
        [rio]
        delta = 24.2968
        varpi = 14.5869
    """)
    assert run_cli("rio", "design", str(spec), "--out", str(tmp_path / "d")).status == ExitCode.OK
    out = tmp_path / "c"
    r = run_cli("codegen", str(tmp_path / "d" / "design.json"), "--out", str(out))
    assert r.status == ExitCode.NOT_VERIFIED and not out.exists()
    assert "steady tracking error at dt = 0.001 s is 0.001" in r.err and "> 0.001" in r.err

"""The co-simulated plant's compiled step (:mod:`cpgdesign.design.analysis.batch`) is the virtual machine's, bit for bit.

A verification run maps the plant-and-human RK4 step over every sample; above
:data:`~cpgdesign.design.analysis.batch.COMPILE_WORK` instructions it is generated to C and compiled
once per machine.  The affine plant of a scenario must not depend on which route ran it, and the
phase lookup by comparison (:meth:`Scenario.phase_indices`, :meth:`Scenario.in_force`) must be the
rule the per-sample loops applied.
"""

from __future__ import annotations

import numpy as np
import pytest

from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification import cosim, run
from cpgdesign.verification.settings import VerifySettings


@pytest.fixture(scope="module")
def switch_on(tmp_path_factory):
    """The physical_load switch_on scenario (two phases: assist off, then on) and its sample grid."""
    s = run._prepare(GENERATED / "physical_load" / "double",
                     VerifySettings(scenario="switch_on", build_dir=tmp_path_factory.mktemp("b")), None)
    t = cosim.sample_grid(s.scenario.t_end, s.manifest.dt)
    return s.scenario, t, s.manifest.dt


def test_the_compiled_plant_step_is_the_virtual_machines_bit_for_bit(switch_on, monkeypatch):
    sc, t, dt = switch_on
    from cpgdesign.design.analysis import batch

    assert t.size * cosim.plant_step_function(sc, dt).n_instructions() > batch.COMPILE_WORK  # the compiled route
    fast = cosim.affine_plant(sc, t, dt)
    ff_fast = sc.reference(t)
    monkeypatch.setattr(batch, "COMPILE_WORK", float("inf"))  # the virtual machine
    slow = cosim.affine_plant(sc, t, dt)
    sc._references.clear()
    ff_slow = sc.reference(t)
    for a, b in zip(ff_fast, ff_slow):  # the human's feedforward over the run, compiled and not
        assert np.array_equal(a, b)
    for a, b in ((fast.A, slow.A), (fast.B, slow.B), (fast.r, slow.r)):
        assert np.array_equal(a, b)
    assert np.abs(fast.r).max() > 0  # the human's feedforward moves the plant


def test_the_phase_in_force_is_the_last_one_started(switch_on):
    sc, t, dt = switch_on
    assert len(sc.phases) >= 2
    times = np.concatenate([t[::97] + dt / 2, [ph.t for ph in sc.phases], [-1.0, sc.t_end + 1.0]])
    idx = sc.phase_indices(times)

    def in_force(x):  # the rule as the loops wrote it: the last phase in the list that has started, else the first
        cur = sc.phases[0]
        for ph in sc.phases:
            if ph.t <= x:
                cur = ph
        return cur

    assert [sc.phases[i] for i in idx] == [in_force(x) for x in times] == [sc.phase_at(x) for x in times]
    assert set(idx) == set(range(len(sc.phases)))
    vectors = sc.in_force(times, lambda ph: ph.vector())
    assert vectors.shape == (times.size, sc.phases[0].vector().size)
    assert np.array_equal(vectors, np.array([in_force(x).vector() for x in times]))


def _python_loop(s, sc):
    """The scenario closed one Python call per sample (the loop simulate_sampled runs for an FMU), its struct trace."""
    from cpgdesign.verification.drivers import HostController
    from cpgdesign.verification.loop import host_loop

    return host_loop(sc, HostController(s.manifest, s.settings.build_dir), s.manifest.dt, in_c=False)


@pytest.mark.parametrize("gendir, scenario", [("physical_load/float", "switch_on"),
                                              ("two_dof_rayleigh/double", "nominal")])
def test_the_loop_in_c_is_the_python_loop_bit_for_bit(tmp_path, gendir, scenario):
    """verification/loop.py's closed loop against the Python one: the same plant states, forces, statuses and
    controller structs at every sample, the switch-on (engage) included; and a recorded force sequence drives
    the plant through the same states (simulate_forced, what the QEMU run uses)."""
    s = run._prepare(GENERATED / gendir, VerifySettings(scenario=scenario, build_dir=tmp_path), None)
    loop = run._host_loop(s, s.scenario)
    assert len(loop.full_states) == loop.loop.t.size + 1  # the C loop's trace: the struct after init and after each step
    py, full = _python_loop(s, s.scenario)
    for key in ("z", "zdot", "u", "u_c", "status"):
        assert np.array_equal(getattr(loop.loop, key), getattr(py, key)), key
    assert loop.full_states._snapshots == full._snapshots
    forced = cosim.simulate_forced(s.scenario, py.u_c, s.manifest.dt)
    assert np.array_equal(forced.z, py.z) and np.array_equal(forced.zdot, py.zdot)
    if scenario == "switch_on":
        assert s.scenario.reset_sample(s.manifest.dt) is not None


def test_without_a_c_compiler_the_python_loop_runs_with_numpys_arithmetic(tmp_path, monkeypatch):
    """No gcc for the loop library: the same run in Python (plant steps A x + B u + r in numpy), which agrees with
    the C loop to rounding."""
    from cpgdesign.verification import loop as cloop

    s = run._prepare(GENERATED / "physical_load" / "double", VerifySettings(scenario="nominal", build_dir=tmp_path),
                     None)
    in_c = run._host_loop(s, s.scenario).loop
    monkeypatch.setattr(cloop, "library", lambda: None)
    in_py = run._host_loop(s, s.scenario).loop
    assert np.allclose(in_py.z, in_c.z, rtol=0, atol=1e-12) and np.array_equal(in_py.status, in_c.status)


def _soft_by_the_step_rule(status, reinit, n, arm, rate, skip):
    """The soft start's counter and factor sample by sample, as the C's step updates them (the reference)."""
    import math

    soft, c = [], 0
    for k, s in enumerate(status):
        if k == reinit:
            c = 0
        soft.append(c)
        if not s & skip:
            c = min(c + 1, max(n, arm))
    return soft, [1.0 - math.exp(-float(c) * rate) if c < n else 1.0 for c in soft]


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=200, deadline=None)
@given(status=st.lists(st.one_of(st.just(0), st.integers(0, 255)), min_size=1, max_size=60),
       reinit=st.one_of(st.none(), st.integers(0, 70)), n=st.integers(0, 12), arm=st.integers(0, 20),
       rate=st.floats(1e-3, 2.0))
def test_the_soft_start_counter_is_the_steps_rule(status, reinit, n, arm, rate):
    from types import SimpleNamespace

    from cpgdesign.codegen.discrete import STATUS_BITS
    from cpgdesign.verification.metrics import _NOT_COUNTED, soft_start_gains

    dc = SimpleNamespace(envelope=SimpleNamespace(soft_start=n, soft_start_rate=rate, offset_arm=arm))
    soft, gains = soft_start_gains(dc, status, reinit)
    ref_soft, ref_gains = _soft_by_the_step_rule(status, reinit, n, arm, rate,
                                                 sum(STATUS_BITS[b] for b in _NOT_COUNTED))
    assert soft.tolist() == ref_soft
    assert (gains is None) == (n == 0) and (gains is None or gains.tolist() == ref_gains)


@pytest.mark.parametrize("gendir", ["physical_load/float", "two_dof_rayleigh/double", "thesis_fig33/float"])
def test_a_fed_sequence_in_c_is_the_python_feed_bit_for_bit(tmp_path, monkeypatch, gendir):
    """HostController.run in C (verification/loop.py feed) against its Python loop: the same outputs, statuses and
    structs, through glitches, NaN and an infinity, an engage and a re-init."""
    from cpgdesign.verification import loop as cloop
    from cpgdesign.verification.build import read_manifest
    from cpgdesign.verification.drivers import HostController

    m = read_manifest(GENERATED / gendir)
    rng = np.random.default_rng(7)
    z = 0.2 * np.sin(np.arange(3000) * 0.01)[:, None] + 1e-3 * rng.standard_normal((3000, m.nz))
    z[500], z[900, 0], z[1400, -1] = 5.0, np.nan, np.inf
    runs = []
    for lib in (cloop.library, lambda: None):
        monkeypatch.setattr(cloop, "library", lib)
        host = HostController(m, tmp_path)
        u, st = host.run(z, reinit=2000, engage=1200)
        runs.append((u, st, host.states, [host.full_states[k] for k in range(len(z) + 1)]))
    (u1, s1, x1, f1), (u2, s2, x2, f2) = runs
    assert np.array_equal(u1, u2) and np.array_equal(s1, s2) and np.array_equal(x1, x2)
    assert all(a.equals(b) for a, b in zip(f1, f2)) and len(f1) == len(f2) == len(z) + 1
    assert np.any(s1 != 0)  # the glitches were seen

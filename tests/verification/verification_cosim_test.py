"""The co-simulated plant's compiled step (:mod:`cpgdesign.design.analysis.batch`) is the virtual machine's, bit for bit.

A verification run maps the plant-and-human RK4 step over every sample; above
:data:`~cpgdesign.verification.cosim.COMPILE_WORK` instructions it is generated to C and compiled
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
    assert t.size * cosim.plant_step_function(sc, dt).n_instructions() > cosim.COMPILE_WORK  # the compiled route
    fast = cosim.affine_plant(sc, t, dt)
    monkeypatch.setattr(cosim, "COMPILE_WORK", float("inf"))  # the virtual machine
    slow = cosim.affine_plant(sc, t, dt)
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

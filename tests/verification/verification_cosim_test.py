"""The co-simulated plant's compiled step (:mod:`cpgdesign.design.analysis.batch`) is the virtual machine's, bit for bit.

A verification run maps the plant-and-human RK4 step over every sample; above
:data:`~cpgdesign.verification.cosim.COMPILE_WORK` instructions it is generated to C and compiled
once per machine.  The affine plant of a scenario must not depend on which route ran it, and the
phase lookup by comparison (:meth:`Scenario.phase_indices`) must be :meth:`Scenario.phase_at`'s.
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


def test_phase_indices_are_phase_at(switch_on):
    sc, t, dt = switch_on
    assert len(sc.phases) >= 2
    times = np.concatenate([t[::97] + dt / 2, [ph.t for ph in sc.phases], [-1.0, sc.t_end + 1.0]])
    idx = sc.phase_indices(times)
    assert [sc.phases[i] for i in idx] == [sc.phase_at(x) for x in times]
    assert set(idx) == set(range(len(sc.phases)))

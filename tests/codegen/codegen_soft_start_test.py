"""The generated C's soft start: its length, its ramp, its counter, and the C against its mirror.

Sources of the asserted numbers:

* the soft start's definition (docs/c_api.md, :mod:`cpgdesign.codegen.discrete`): ``N =
  round(T_s 2 pi / (omega dt))`` samples for ``--soft-start T_s`` design periods
  (``omega`` the design's ``target.omega``), and the force of sample ``k`` after init is
  the controller's output times ``1 - exp(-10 k / N)`` while ``k < N``, not multiplied
  from ``k = N`` on; recomputed here from ``design.json`` with :mod:`math`;
* open loop the controller's state does not depend on its output (``x' = f(x, z)``), so
  the same C generated with and without the soft start, fed the same ``z``, has the same
  states bit for bit, and the outputs differ by the factor alone: exactly in double (the
  C's one multiplication ``u_raw x gain``, repeated here in Python's IEEE double), within
  a few float roundings in float;
* :meth:`~cpgdesign.codegen.discrete.DiscreteController.step_state` from the C's whole
  state (the counter ``soft`` included) equals the C bit for bit in double and within
  one step's rounding ``n 2^-24`` in float (the bound of ``tests/codegen/codegen_c_test.py``);
* the static-analysis expectations are the deviations file's (as
  ``tests/codegen/codegen_static_analysis_test.py``, whose checks are run here on soft-start
  builds of other lengths than the checked-in ``generated/`` tree's default);
* the default is 10 design periods for the RIO kinds and none for the AHO (the checked-in C).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import codegen_static_analysis_test as static
from cpgdesign.codegen import CodegenSettings, discrete_controller, generate
from cpgdesign.codegen.discrete import SOFT_START_PERIODS, SOFT_START_TIME_CONSTANTS, STATUS_BITS
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController

REALS = ("double", "float")
#: Short soft starts (design periods), so that a run of N_SAMPLES covers the ramp and its end.
SOFT = {"physical_load": 0.25, "thesis_sec26": 0.5}
N_SAMPLES = 3000
FAULT, REJECTED = STATUS_BITS["FAULT"], STATUS_BITS["INPUT_REJECTED"]


def _doc(example: str) -> dict:
    return json.loads((GENERATED / example / "design.json").read_text())


def _samples(example: str, periods: float, dt: float = 0.001) -> int:
    """The documented length: round(periods 2 pi / (omega dt)) samples (at least one)."""
    return max(1, round(periods * 2 * math.pi / (_doc(example)["target"]["omega"] * dt)))


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    """``gen(example, real, soft)``: ``(gendir, HostController)`` of the example generated with ``--soft-start soft``."""
    build = tmp_path_factory.mktemp("build")
    cache = {}

    def _get(example: str, real: str, soft: float):
        if (example, real, soft) not in cache:
            out = tmp_path_factory.mktemp(f"{example}_{real}_{soft:g}")
            generate(GENERATED / example / "design.json", out, CodegenSettings(real=real, soft_start=soft))
            c = HostController(read_manifest(out), build)
            assert c.warnings == "", c.warnings
            cache[example, real, soft] = (out, c)
        return cache[example, real, soft]

    return _get


def _target(example: str, n: int) -> np.ndarray:
    doc = _doc(example)
    t = np.arange(n) * 0.001
    return (doc["target"]["amplitude"] * np.sin(doc["target"]["omega"] * t))[:, None]


@pytest.mark.parametrize("example", list(SOFT))
def test_length_and_rate_are_the_documented_formula(gen, example):
    out, c = gen(example, "double", SOFT[example])
    n = _samples(example, SOFT[example])
    env = c.manifest.document.envelope
    assert env.soft_start_samples == n and env.soft_start_periods == SOFT[example]
    header = (out / f"{c.manifest.name}.h").read_text()
    NAME = c.manifest.name.upper()
    assert f"#define {NAME}_SOFT_START {n} " in header
    rate = float(header.split(f"#define {NAME}_SOFT_START_RATE ", 1)[1].split()[0])
    assert rate == SOFT_START_TIME_CONSTANTS / n
    assert discrete_controller(_doc(example), CodegenSettings(soft_start=SOFT[example])).envelope.soft_start == n


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("example", list(SOFT))
def test_ramp_multiplies_the_output_from_zero_and_ends_at_its_length(gen, example, real):
    _, c = gen(example, real, SOFT[example])
    _, c0 = gen(example, real, 0.0)
    n = _samples(example, SOFT[example])
    z = _target(example, N_SAMPLES)
    u, st = c.run(z)
    u0, st0 = c0.run(z)
    assert not st.any() and not st0.any()
    np.testing.assert_array_equal(c.states, c0.states)  # the output does not feed the state open loop
    arm = c.manifest.document.envelope.offset_arm_samples  # the counter is the offset test's clock too
    assert arm >= n and [f.soft for f in c.full_states] == [min(k, arm) for k in range(N_SAMPLES + 1)]
    assert u[0, 0] == 0.0  # the first force after init
    rate = SOFT_START_TIME_CONSTANTS / n  # <NAME>_SOFT_START_RATE (its literal is this double's repr)
    gain = np.array([1.0 - math.exp(-float(k) * rate) for k in range(n)])
    expected = u0[:n, 0] * gain
    if real == "double":
        np.testing.assert_array_equal(u[:n, 0], expected)
    else:  # exp, the subtraction, the product of k and the rate and the final product, each rounded once
        assert np.abs(u[:n, 0] - expected).max() <= 8 * 2.0**-24 * np.abs(u0).max()
    assert u[n - 1, 0] != u0[n - 1, 0]  # the last sample of the ramp is still multiplied ...
    np.testing.assert_array_equal(u[n:], u0[n:])  # ... and from N on the output is the controller's


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("example", list(SOFT))
def test_toolkit_step_from_the_c_state_equals_the_c_with_the_soft_start(gen, example, real):
    """A NaN dropout that latches FAULT inside the ramp (the counter stops), then init (it restarts)."""
    _, c = gen(example, real, SOFT[example])
    dc = discrete_controller(_doc(example), CodegenSettings.from_manifest(c.manifest.document))
    n, limit = dc.envelope.soft_start, dc.envelope.reject_limit
    z = _target(example, N_SAMPLES).copy()
    z[300, 0] = math.nan  # one rejected sample: counted
    z[400:401 + limit, 0] = math.nan  # one more than the limit: FAULT at 400 + limit
    reinit = 1500
    u, st = c.run(z, reinit=reinit)
    full = c.full_states
    k_fault = 400 + limit
    assert st[300] == REJECTED and st[k_fault] == REJECTED | FAULT and k_fault < n
    assert full[k_fault + 1].soft == full[k_fault].soft == k_fault  # the faulting sample does not count
    assert full[reinit].soft == k_fault and full[reinit + 1].soft == 1 and u[reinit, 0] == 0.0
    zr = c.as_real(z)
    tol = 0.0 if real == "double" else dc.step_function.n_instructions() * 2.0**-24
    sx, su = np.abs(c.states).max(axis=0), np.abs(u).max()
    for k in range(N_SAMPLES):
        start = dc.init_state() if k == reinit else full[k]
        if k == reinit and real == "float":
            start.x = c.as_real(start.x)
        nxt, u_py, st_py = dc.step_state(start, zr[k])
        assert st_py == st[k] and nxt.soft == full[k + 1].soft, k
        if real == "double":
            assert nxt.equals(full[k + 1]) and np.array_equal(u_py, u[k]), k
        else:
            assert (np.abs(nxt.x - full[k + 1].x) <= tol * sx).all() and (np.abs(u_py - u[k]) <= tol * su).all(), k


@pytest.mark.parametrize("example", list(SOFT))
def test_soft_start_zero_is_the_step_without_it(gen, example):
    """--soft-start 0: no exp call, and the output is the bare step's."""
    out, c = gen(example, "double", 0.0)
    name = c.manifest.name
    assert "exp(" not in (out / f"{name}.c").read_text()
    assert c.manifest.document.envelope.soft_start_samples == 0
    dc = discrete_controller(_doc(example), CodegenSettings(soft_start=0))
    z = _target(example, N_SAMPLES)
    u, st = c.run(z)
    _, u_bare = dc.step_function.mapaccum("bare", N_SAMPLES)(dc.x0, z.T)  # u = h(x, z): no factor
    np.testing.assert_array_equal(u, np.asarray(u_bare, dtype=float).T)


def test_bad_soft_start_is_refused_by_name():
    from cpgdesign.design.errors import SpecError

    for bad in (-1.0, math.nan, math.inf, 1001.0, "2", True):
        with pytest.raises(SpecError, match=r"^--soft-start: "):
            CodegenSettings(soft_start=bad)


@pytest.mark.requires_tools("cppcheck")
@pytest.mark.parametrize("real", REALS)
def test_misra_findings_of_a_soft_start_build_are_the_documented_deviations(gen, tmp_path, real):
    out, _ = gen("physical_load", real, SOFT["physical_load"])
    static.test_misra_findings_are_the_documented_deviations(out, tmp_path)


@pytest.mark.requires_tools("clang-tidy")
@pytest.mark.parametrize("real", REALS)
def test_clang_tidy_clean_on_a_soft_start_build(gen, tmp_path, real):
    out, _ = gen("physical_load", real, SOFT["physical_load"])
    static.test_clang_tidy_bugprone_cert_clean(out, tmp_path)


@pytest.mark.parametrize("real", REALS)
def test_gcc_analyzer_clean_on_a_soft_start_build(gen, tmp_path, real):
    out, _ = gen("physical_load", real, SOFT["physical_load"])
    static.test_gcc_analyzer_clean(out, tmp_path)


@pytest.mark.parametrize("example, periods", [("physical_load", SOFT_START_PERIODS),
                                              ("two_dof_rayleigh", SOFT_START_PERIODS), ("thesis_fig33", 0.0)])
def test_the_default_soft_start_is_the_matched_one_for_the_rio_and_none_for_the_aho(example, periods):
    """Each kind's default soft start (design/kinds.py `soft_start_periods`): the checked-in C has it (its manifest
    and its macro)."""
    m = json.loads((GENERATED / example / "double" / "manifest.json").read_text())
    env, doc = m["envelope"], _doc(example)
    omega = doc["target"]["omega"] if "target" in doc else doc.get("omega_d")
    assert env["soft_start_periods"] == periods
    assert env["soft_start_samples"] == (round(periods * 2 * math.pi / (omega * m["dt"])) if periods else 0)
    header = (GENERATED / example / "double" / f"{m['name']}.h").read_text()
    assert f"#define {m['name'].upper()}_SOFT_START {env['soft_start_samples']}" in header

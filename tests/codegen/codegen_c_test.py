"""Generated C: strict compile, Cortex-M4F float build, symbols, and the C against the CasADi step.

Every bundled example (``generated/<example>/design.json``) is generated in double and
float, compiled on the host with the strict flags by the verification layer
(:func:`cpgdesign.verification.build.build_host_library`; the build must succeed with an
empty compiler stderr, i.e. warning-free, which is what ``-Werror`` enforced) and loaded
with its ctypes driver (:class:`cpgdesign.verification.drivers.HostController`); its
``step`` is compared with the toolkit's discrete-time controller
(:func:`cpgdesign.codegen.discrete_controller`) on the same inputs.  The object-file
checks (symbols, the Cortex-M4F disassembly) still call the compilers directly: their
point is the compiler invocation and its object.

Tolerances
----------
* double, free running over ``N`` samples: ``1e-12`` of each signal's peak.  The C
  performs CasADi's SX operations in CasADi's order, so only ``libm`` versus CasADi's
  elementary functions could differ (by an ulp).
* float, one step from the reference state (the state rounded to float): the step is
  ``n`` floating-point operations of unit roundoff ``2^-24``, so its error is at most
  about ``n 2^-24`` of the signal's scale (first-order worst case).
* float, free running: the controllers have a neutral direction (the RIO's and the AHO's
  phase; the AHO's trivial Floquet multiplier is 1), along which each sample's rounding
  is not damped, so the deviation can grow by about one float epsilon ``2^-23`` per
  sample: ``N 2^-23``.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cpgdesign.codegen import STATUS_BITS, CodegenSettings, discrete_controller, generate
from cpgdesign.codegen.generate import HOST_FLAGS, M4_FLAGS
from cpgdesign.codegen.regenerate import EXAMPLES, GENERATED
from cpgdesign.verification.build import BuildError, build_host_library, read_manifest
from cpgdesign.verification.drivers import HostController

REALS = ("double", "float")
CASES = [(e, r) for e in EXAMPLES for r in REALS]
N_SAMPLES = 3000
needs_arm = pytest.mark.requires_tools("arm-none-eabi-gcc", "arm-none-eabi-objdump", "arm-none-eabi-nm")


def _design(example: str) -> dict:
    return json.loads((GENERATED / example / "design.json").read_text())


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Generate and compile (host, strict flags) each example once per module.

    Returns ``(out, (manifest, build_dir, build), dc, doc)``; ``build`` is the
    :class:`~cpgdesign.verification.build.BuildResult` of the host library, or the
    :class:`~cpgdesign.verification.build.BuildError` of a failed compile.
    """
    cache = {}
    build_dir = tmp_path_factory.mktemp("build")

    def _get(example: str, real: str, **settings):
        key = (example, real, tuple(sorted(settings.items())))
        if key not in cache:
            out = tmp_path_factory.mktemp(f"{example}_{real}")
            doc = _design(example)
            s = CodegenSettings(real=real, **settings)
            generate(GENERATED / example / "design.json", out, s)
            m = read_manifest(out)
            try:
                build = build_host_library(m, build_dir)
            except BuildError as exc:
                build = exc
            dc = discrete_controller(doc, s)
            cache[key] = (out, (m, build_dir, build), dc, doc)
        return cache[key]

    return _get


def _inputs(doc: dict, dt: float, n: int) -> np.ndarray:
    """The design's target motion plus 5 % deterministic band-limited noise (RIO: z_d; AHO: the entrained mode).

    The noise is 8 tones of random phase between 3 and 15 times the design frequency, of rms
    5 % of the motion's peak: a motion a hand can make, so the generated step's envelope
    (z range 6 x the orbit's amplitude, jump 6 x its speed per sample) accepts every sample
    and the step's math is what is compared.  (White noise of that size at 1 kHz jumps by
    ~10 % of the amplitude per sample: the envelope rejects it, tests/codegen/codegen_envelope_test.py.)
    """
    t = np.arange(n) * dt
    if doc["controller"] == "rio_modal":  # n DOF: z = E z_m, z_m of the modal targets (2.28)
        mt = doc["modal_target"]
        w = doc["omega_d"]
        zm = np.array(mt["amplitude"]) * np.sin(w * t[:, None] + np.array(mt["phase"]))
        z = zm @ np.array(doc["E"]).T
    elif doc["controller"] == "rio":
        w = doc["target"]["omega"]
        z = (doc["target"]["amplitude"] * np.sin(w * t))[:, None]
    else:
        m = doc["modal"]
        w = m["omega"]
        z = doc["params"]["amplitude"] * np.outer(np.sin(w * t), m["mode_shape"])
    rng = np.random.default_rng(20240601)
    freq = w * rng.uniform(3.0, 15.0, size=(8, z.shape[1]))
    phase = rng.uniform(0.0, 2 * np.pi, size=(8, z.shape[1]))
    noise = np.sin(freq[None] * t[:, None, None] + phase[None]).sum(axis=1) / 2.0  # 8 unit tones: rms 2
    return z + 0.05 * np.abs(z).max() * noise


def _assert_warning_free(build) -> None:
    """The strict host build succeeded and the compiler said nothing (``-Werror`` equivalent)."""
    assert not isinstance(build, BuildError), str(build)
    assert build.warnings == "", build.warnings


def _load(built, example, real, **settings) -> tuple[HostController, object, dict]:
    _, (m, build_dir, build), dc, doc = built(example, real, **settings)
    _assert_warning_free(build)
    return HostController(m, build_dir), dc, doc


# ----------------------------------------------------------------------------- compile
@pytest.mark.parametrize("example,real", CASES)
def test_strict_compile_warning_free(built, example, real):
    _, (_, _, build), _, _ = built(example, real)
    _assert_warning_free(build)


def _compile_m4(out: Path, name: str) -> Path:
    obj = out / f"{name}_m4.o"
    proc = subprocess.run(f"arm-none-eabi-gcc {M4_FLAGS} -Werror -c -o {obj} {name}.c", shell=True, cwd=out,
                          capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    return obj


def _objdump_m4(out: Path, name: str) -> str:
    obj = _compile_m4(out, name)
    return subprocess.run(["arm-none-eabi-objdump", "-d", str(obj)], capture_output=True, text=True,
                          check=True).stdout


def _double_ops(disassembly: str) -> list[str]:
    return [ln for ln in disassembly.splitlines() if "__aeabi_d" in ln or ".f64" in ln]


@needs_arm
@pytest.mark.parametrize("example", list(EXAMPLES))
def test_cortex_m4_float_build_has_no_double_arithmetic(built, example):
    out, _, dc, _ = built(example, "float")
    assert _double_ops(_objdump_m4(out, dc.name)) == []
    # and no .data/.bss on the target either (the host object: test_no_mutable_globals_heap_or_stdio)
    syms = _nm(out / f"{dc.name}_m4.o", "arm-none-eabi-nm")
    assert not [s for t, s in syms if t in "DdBbCGgSs"], syms


@needs_arm
@pytest.mark.parametrize("example", ["physical_load", "thesis_sec26"])
def test_cortex_m4_float_build_with_a_soft_start_has_no_double_arithmetic(built, example):
    """The soft start's expf, its cast of the counter and its literal stay in single precision."""
    out, _, dc, _ = built(example, "float", soft_start=1.0)
    assert dc.envelope.soft_start > 0 and "expf(" in (out / f"{dc.name}.c").read_text()
    assert _double_ops(_objdump_m4(out, dc.name)) == []


@needs_arm
def test_cortex_m4_double_build_is_caught_by_the_check(built):
    """Control for the check above: the double build does use soft double on the M4."""
    out, _, dc, _ = built("physical_load", "double")
    assert any("__aeabi_d" in ln for ln in _double_ops(_objdump_m4(out, dc.name)))


def _nm(obj: Path, tool: str = "nm") -> list[tuple[str, str]]:
    text = subprocess.run([tool, str(obj)], capture_output=True, text=True, check=True).stdout
    syms = []
    for ln in text.splitlines():
        parts = ln.split()
        if len(parts) >= 2:
            syms.append((parts[-2], parts[-1]))
    return syms


FORBIDDEN = {"malloc", "calloc", "realloc", "free", "printf", "fprintf", "sprintf", "snprintf", "puts", "putchar",
             "fopen", "fwrite", "fputs", "exit", "abort"}


@pytest.mark.parametrize("example,real", [("physical_load", "double"), ("thesis_fig34", "float")])
def test_no_mutable_globals_heap_or_stdio(built, example, real):
    out, _, dc, _ = built(example, real)
    obj = out / f"{dc.name}.o"
    subprocess.run(f"gcc {HOST_FLAGS} -Werror -c -o {obj} {dc.name}.c", shell=True, cwd=out, check=True)
    syms = _nm(obj)
    assert not [s for t, s in syms if t in "DdBbCGgSs"], syms  # .data / .bss / common
    undefined = {s for t, s in syms if t == "U"}
    assert not undefined & FORBIDDEN
    assert {s for t, s in syms if t == "T"} == {f"{dc.name}_init", f"{dc.name}_engage", f"{dc.name}_step"}
    sfx = "f" if real == "float" else ""
    math_fns = ({"tanh"} if dc.controller in ("rio", "rio_modal") else set()) | ({"exp"} if dc.envelope.soft_start else set())
    assert undefined == {f + sfx for f in math_fns}  # the RIO's tanh, the soft start's exp (the RIO's default)


@pytest.mark.parametrize("real", REALS)
def test_soft_start_build_is_warning_free_and_calls_only_tanh_and_exp(built, real):
    out, (_, _, build), dc, _ = built("physical_load", real, soft_start=1.0)
    _assert_warning_free(build)
    obj = out / f"{dc.name}.o"
    subprocess.run(f"gcc {HOST_FLAGS} -Werror -c -o {obj} {dc.name}.c", shell=True, cwd=out, check=True)
    syms = _nm(obj)
    assert not [s for t, s in syms if t in "DdBbCGgSs"], syms
    sfx = "f" if real == "float" else ""
    assert {s for t, s in syms if t == "U"} == {"tanh" + sfx, "exp" + sfx}


@pytest.mark.parametrize("goal,products", [
    pytest.param("all", ("lib{name}.so", "{name}.o"), id="host"),
    pytest.param("m4", ("{name}_m4.o",), marks=pytest.mark.requires_tools("arm-none-eabi-gcc"), id="m4"),
])
def test_makefile_builds_host_library_and_m4_object(built, goal, products):
    out, _, dc, _ = built("thesis_fig33", "float")
    proc = subprocess.run(["make", "-s", goal], cwd=out, capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    for p in products:
        assert (out / p.format(name=dc.name)).is_file()


# ----------------------------------------------------------------------------- numbers
@pytest.mark.parametrize("example,real", CASES)
def test_step_matches_casadi_discrete_controller(built, example, real):
    c, dc, doc = _load(built, example, real)
    z = _inputs(doc, dc.dt, N_SAMPLES)
    xs, us, st = dc.simulate(z)
    assert not st.any()
    c.init()
    xc, uc = [c.state()], []
    for zk in z:
        u, status = c.step(zk)
        assert status == 0
        xc.append(c.state())
        uc.append(u)
    xc, uc = np.array(xc), np.array(uc)
    sx, su = np.abs(xs).max(0), np.abs(us).max(0)
    sx[sx == 0] = 1.0
    err_x = (np.abs(xc - xs).max(0) / sx).max()
    err_u = (np.abs(uc - us).max(0) / su).max()
    tol = 1e-12 if real == "double" else N_SAMPLES * 2.0**-23
    assert err_x <= tol and err_u <= tol, (err_x, err_u)


@pytest.mark.parametrize("example", list(EXAMPLES))
def test_float_step_from_reference_state(built, example):
    c, dc, doc = _load(built, example, "float")
    z = _inputs(doc, dc.dt, N_SAMPLES)
    states, us, _ = dc.run(z)
    xs = np.array([s.x for s in states])
    sx, su = np.abs(xs).max(0), np.abs(us).max(0)
    sx[sx == 0] = 1.0
    tol = dc.step_function.n_instructions() * 2.0**-24
    worst = 0.0
    for k in range(0, N_SAMPLES, 7):
        ref = states[k].copy()  # the whole reference state (the envelope's memory too), rounded to float
        ref.x, ref.z_good, ref.u_last = c.as_real(ref.x), c.as_real(ref.z_good), c.as_real(ref.u_last)
        zk = c.as_real(z[k])
        nxt, u_ref, _ = dc.step_state(ref, zk)
        c.set_full_state(ref)
        u, status = c.step(zk)
        assert status == 0
        worst = max(worst, (np.abs(c.state() - nxt.x) / sx).max(), (np.abs(u - u_ref) / su).max())
    assert worst <= tol, (worst, tol)


# ----------------------------------------------------------------------------- init, status
@pytest.mark.parametrize("example,real", [("physical_load", "double"), ("thesis_fig33", "float"),
                                          ("thesis_fig34", "double")])
def test_init_is_the_documented_state(built, example, real):
    c, dc, doc = _load(built, example, real)
    c.set_state(np.full(dc.nx, 7.0))
    c.init()
    if doc["controller"] in ("rio", "rio_modal"):  # the RIO at rest
        expected = np.zeros(4)
    else:  # x1 = 0, x2 = alpha, y1 = omega, y2 = y3 = 0
        expected = np.zeros(doc["n"] + 3)
        expected[1], expected[2] = doc["params"]["amplitude"], doc["modal"]["omega"]
    np.testing.assert_array_equal(c.state(), c.as_real(expected))
    np.testing.assert_array_equal(dc.x0, expected)
    u, status = c.step(np.zeros(dc.nz))
    if doc["controller"] in ("rio", "rio_modal"):
        assert status == 0 and np.all(u == 0.0)  # first output: no force
    else:  # u = y2 y1 x2 of the state at the sample's end (docs/c_api.md): y2 barely moved from 0
        x1, x2, y1, y2 = c.state()[:4]
        if doc["n"] == 1:
            assert u[0] == pytest.approx(float(y2) * float(y1) * float(x2), rel=1e-5, abs=1e-30)
        assert status == 0
        assert np.all(np.abs(u) <= 1e-6 * dc.u_max)


@pytest.mark.parametrize("example,real", [("physical_load", "float"), ("thesis_fig34", "double")])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_input_is_rejected_and_held(built, example, real, bad):
    """A non-finite z[i] is rejected: the last accepted value is held, the force is the normal one."""
    c, dc, doc = _load(built, example, real)
    z = _inputs(doc, dc.dt, 200)
    c.init()
    for zk in z:
        c.step(zk)
    before = c.full_state()
    zbad = z[-1].copy()
    zbad[-1] = bad
    u, status = c.step(zbad)
    assert status == STATUS_BITS["INPUT_REJECTED"]
    after = c.full_state()
    assert after.z_good[-1] == before.z_good[-1] and after.held[-1] == 1  # held, counted
    # the step ran on the held value: the same as a step with the last accepted z
    c.set_full_state(before)
    u_held, st_held = c.step(c.as_real(before.z_good))
    assert st_held == 0 and np.array_equal(u, u_held) and np.array_equal(c.state(), after.x)
    c.set_full_state(after)
    u, status = c.step(z[-1])  # recovers on the next good sample
    assert status == 0
    if real == "double":  # the toolkit's step from the C's whole state: the same (exactly)
        nxt, u_py, st_py = dc.step_state(before, zbad)
        assert st_py == STATUS_BITS["INPUT_REJECTED"] and nxt.equals(after)


@pytest.mark.parametrize("example,real", [("thesis_sec26", "double"), ("thesis_fig33", "float")])
@pytest.mark.parametrize("bad", [1e30, math.nan, math.inf])
def test_a_state_the_step_never_stores_latches_fault_before_it_is_evaluated(built, example, real, bad):
    """A state not finite or out of its bounds at the start of a step (written by the caller: the step stores none)
    is a FAULT, nothing evaluated, that x[j] set to 0 (the header's contract: the state within its bounds on every
    path); issue 22: the evaluation sees only states within x_max; until then 1e30
    overflowed the update, NONFINITE_STATE with zero force."""
    c, dc, _ = _load(built, example, real)
    x = np.array(dc.x0, dtype=float)
    x[0] = bad
    c.set_state(x)
    before = c.state()
    u, status = c.step(np.zeros(dc.nz))
    assert status == STATUS_BITS["FAULT"]
    assert np.all(u == 0.0)  # the ramp from the last output, 0 after init
    expected = before.copy()
    expected[0] = 0.0
    np.testing.assert_array_equal(c.state(), expected)
    u, status = c.step(np.zeros(dc.nz))  # latched: the state frozen from then on
    assert status == STATUS_BITS["FAULT"] and np.array_equal(c.state(), expected)
    if real == "double":  # the toolkit's mirror does the same
        x_py, u_py, st_py = dc.step(before, np.zeros(dc.nz))
        assert st_py == STATUS_BITS["FAULT"] and np.array_equal(x_py, expected) and np.all(u_py == 0.0)


@pytest.mark.parametrize("example,real", [("physical_load", "double"), ("thesis_fig34", "float")])
def test_saturation_clips_and_flags(built, example, real):
    # without the soft start: the force compared is the step's own (the ramp multiplies it, see the soft start tests)
    _, _, dc_ref, doc = built(example, real, soft_start=0.0)
    z = _inputs(doc, dc_ref.dt, 1500)
    _, us, _ = dc_ref.simulate(z)
    u_max = 0.5 * float(np.abs(us).max())  # half the force the controller asks for: must clip
    c, dc, _ = _load(built, example, real, u_max=u_max, soft_start=0.0)
    assert dc.envelope.du_max == dc_ref.envelope.du_max  # the slew limit is the design's, not --u-max's
    xs, us_sat, st = dc.simulate(z)
    c.init()
    n_sat = 0
    for k, zk in enumerate(z):
        u, status = c.step(zk)
        assert status in (0, STATUS_BITS["SATURATED"])
        assert np.all(np.abs(u) <= c.as_real([u_max])[0])
        if status:
            n_sat += 1
        # the flag is raised exactly when the unclipped force exceeds u_max (away from ties): the
        # slew limit (du_max, far above the orbit's force change per sample) does not act here
        _, u_raw = (np.asarray(v).ravel() for v in dc.step_function(xs[k], zk))
        margin = np.abs(np.abs(u_raw) - u_max).min() / u_max
        if margin > 1e-3:
            assert bool(status) == bool(np.any(np.abs(u_raw) > u_max)) == bool(st[k])
    assert n_sat > 0
    np.testing.assert_allclose(c.state(), xs[-1], rtol=0, atol=(1e-12 if real == "double" else 1e-3) * np.abs(xs).max())


def test_null_pointers_are_refused(built):
    c, dc, _ = _load(built, "physical_load", "double")
    assert c.step_with_null(state=True) == STATUS_BITS["BAD_ARGUMENT"]
    assert c.step_with_null(z=True) == STATUS_BITS["BAD_ARGUMENT"]
    assert c.step_with_null(u=True) == STATUS_BITS["BAD_ARGUMENT"]
    c.init_with_null()  # must not crash

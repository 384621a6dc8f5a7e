"""One-hour closed-loop soak of the generated float C against the double C: the float rounding bound holds.

The world is the sampled-data certificate's (:mod:`cpgdesign.codegen.sampled`) for
``generated/physical_load/design.json``: the plant (1) with the human (6) in the form
(2.4) and the feedforward that makes ``z_d = a sin(omega t)`` a solution of the
continuous loop, integrated between samples by the toolkit's RK4 with the force held
(``plant_substeps`` substeps per 1 ms sample).  Its plant part is affine,
``x_p(k+1) = Ad x_p(k) + Bd u(k) + w(k mod N)`` with ``N = 4000`` samples per period
(:func:`~cpgdesign.codegen.sampled.plant_sample_map`); ``Ad``, ``Bd`` and ``w`` are written
into a binary file that a small C harness (``tests/codegen/codegen_float_soak_harness.c``) reads.
Each checked-in build (``generated/physical_load/float/`` and ``double/``) is compiled
with its own harness executable (the Makefile's host flags) and closes the loop for
3.6e6 samples (one hour at 1 ms) from the sampled orbit's state, after ``<name>_init``;
the first tenth (6 minutes, 90 periods: the soft start and the start-up transient, which
the sampled multiplier 0.075 shrinks per period) is left out, the rest is steady
operation.  Both runs are deterministic, so their difference is the float build's
rounding as it acts through the loop.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cpgdesign.codegen import CodegenSettings, discrete_controller
from cpgdesign.codegen.controllers import continuous_controller
from cpgdesign.codegen.generate import HOST_FLAGS, design_source, sampled_for
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.codegen.rounding import LIBM_ULPS, rounding_bound, rounding_model, rounding_rms
from cpgdesign.codegen.sampled import plant_sample_map, sampled_orbit

EXAMPLE = "physical_load"
DT = 1e-3
#: One hour of samples at 1 ms.
STEPS = int(round(3600 / DT))
#: Samples left out at the start (the soft start and the transient).
SKIP = STEPS // 10
#: The bound may be at most this many times the measured maximum (a first-order worst case that
#: aligns every rounding of the ~1500 samples the loop remembers against the force: measured 58 x).
LOOSEST = 200.0
HARNESS = Path(__file__).with_name("codegen_float_soak_harness.c")

pytestmark = pytest.mark.requires_tools("gcc")


@pytest.fixture(scope="module")
def world():
    """The design, the float controller, its sampled certificate, orbit and plant map, and the bound."""
    doc, label, data = design_source(GENERATED / EXAMPLE / "design.json")
    dc = discrete_controller(continuous_controller(doc, label), CodegenSettings(real="float", dt=DT), label)
    cert = sampled_for(doc, data, dc)
    orbit = sampled_orbit(cert.world, dc, cert.points[0])
    Ad, Bd, w = plant_sample_map(cert.world, orbit)
    return dict(dc=dc, cert=cert, orbit=orbit, Ad=Ad, Bd=Bd, w=w, bound=rounding_bound(cert, dc))


@pytest.fixture(scope="module")
def soak(world, tmp_path_factory):
    """Both builds in the loop for :data:`STEPS` samples: ``{real: (u after SKIP, status bits OR)}``."""
    d = tmp_path_factory.mktemp("soak")
    orbit, n = world["orbit"], world["Bd"].shape[1]
    N, nx = orbit.X.shape[1] - 1, orbit.X.shape[0] - 2 * n
    plant = d / "plant.bin"
    with open(plant, "wb") as f:
        np.array([n, 2 * n, N, nx], dtype=np.int32).tofile(f)
        for a in (world["Ad"], world["Bd"], world["w"].T, orbit.X[: 2 * n, 0], orbit.X[2 * n:, 0]):
            np.ascontiguousarray(a, dtype=np.float64).tofile(f)
    runs = {}
    for real in ("float", "double"):
        src = GENERATED / EXAMPLE / real
        exe = d / f"soak_{real}"
        subprocess.run(["gcc", *HOST_FLAGS.split(), f"-I{src}", f'-DCTRL_HEADER="{EXAMPLE}.h"',
                        f"-DPREFIX={EXAMPLE}", "-o", str(exe), str(HARNESS), str(src / f"{EXAMPLE}.c"), "-lm"],
                       check=True, capture_output=True)
        out = d / f"u_{real}.bin"
        r = subprocess.run([str(exe), str(plant), str(out), str(STEPS), str(SKIP)], check=True,
                           capture_output=True, text=True)
        runs[real] = (np.fromfile(out).reshape(-1, n), int(r.stdout))
    return runs


def test_plant_map_is_the_sample_map(world):
    """``Ad x_p + Bd u + w`` gives the sampled orbit's next plant states (the certificate's sample map)."""
    orbit, n = world["orbit"], world["Bd"].shape[1]
    xp = orbit.X[: 2 * n]
    pred = world["Ad"] @ xp[:, :-1] + world["Bd"] @ orbit.U + world["w"]
    assert np.abs(pred - xp[:, 1:]).max() <= 1e-12 * np.abs(xp).max()


def test_double_loop_runs_on_the_certified_orbit(world, soak):
    """The double C in the harness's loop settles on the sampled orbit (same world, same step), untouched by the envelope."""
    u, status = soak["double"]
    U = world["orbit"].U.T
    k = np.arange(SKIP, STEPS) % U.shape[0]
    assert status == 0
    # the double C performs the step Function's operations (1e-12, tests/codegen/codegen_c_test.py), the loop contracts
    assert np.abs(u - U[k]).max() <= 1e-9 * world["bound"].peak_force


def test_float_soak_stays_inside_the_bound(world, soak, record_property):
    """Over the steady hour, ``max |u_float - u_double|`` is inside the manifest's bound, and the bound is not vacuous."""
    b = world["bound"]
    uf, sf = soak["float"]
    ud, _ = soak["double"]
    measured = float(np.abs(uf - ud).max())
    record_property("float_bound_abs", b.u_abs)
    record_property("float_bound_rel_peak", b.u_rel_peak)
    record_property("float_soak_max", measured)
    assert sf == 0  # the envelope never acts: the linear model's premise
    assert b.problem is None and math.isfinite(b.u_abs)
    assert measured <= b.u_abs, f"measured {measured:.3g} > bound {b.u_abs:.3g}"
    assert measured >= b.u_abs / LOOSEST, (f"the bound {b.u_abs:.3g} is {b.u_abs / measured:.0f} x the measured "
                                           f"{measured:.3g}")


def test_rms_model_predicts_the_soak(world, soak):
    """The same sites and linearization with independent uniform roundings predict the soak's RMS within 25 %."""
    uf, _ = soak["float"]
    ud, _ = soak["double"]
    measured = float(np.sqrt(np.mean((uf - ud) ** 2)))
    predicted = rounding_rms(world["cert"], world["dc"])
    assert 0.8 <= measured / predicted <= 1.25, f"measured RMS {measured:.3g}, model {predicted:.3g}"


def _eval_lines(path: Path) -> list[str]:
    text = path.read_text()
    body = text[text.index("_eval("):]
    return re.findall(r"^\s+(w\[\d+\] = .*;)$", body[: body.index("\n}\n")], flags=re.M)


def test_rounding_sites_are_the_emitted_c(world):
    """The model's sites, counted from the float C's text: operations, math.h calls, inexact float constants, z."""
    model = rounding_model(world["dc"].step_function, "float")
    flt = _eval_lines(GENERATED / EXAMPLE / "float" / f"{EXAMPLE}.c")
    dbl = _eval_lines(GENERATED / EXAMPLE / "double" / f"{EXAMPLE}.c")
    assert len(flt) == len(dbl)
    ops = sum(bool(re.fullmatch(r"w\[\d+\] = (w\[\d+\]) [-+*/] (w\[\d+\]);", s))
              and not re.fullmatch(r"w\[\d+\] = (w\[\d+\]) \+ \1;", s) for s in flt)  # x + x is exact
    libm = sum("tanhf(" in s or "expf(" in s for s in flt)
    consts = [(f, d) for f, d in zip(flt, dbl) if re.fullmatch(r"w\[\d+\] = -?[\d.]+(e-?\d+)?f?;", f)]
    inexact = sum(float(np.float32(f.split("=")[1].strip(" f;"))) != float(d.split("=")[1].strip(" ;"))
                  for f, d in consts)  # the float literal's value against the double literal's
    kinds = list(model.kinds)
    assert kinds.count("operation") == ops
    assert kinds.count("libm") == libm
    assert kinds.count("constant") == inexact
    assert kinds.count("input") == 1  # z, rounded to float by the caller


def test_host_tanhf_is_within_the_model(world):
    """The host's ``tanhf`` errs by at most :data:`LIBM_ULPS` ulp on the orbit's span of states and on [-1, 1].

    The reference is double ``tanh`` (its own error, ~1e-16, is 1e-9 of a float ulp).  glibc
    documents 2 ulp; measured here up to 2.05 (at 0.23375), hence the model's 3.
    """
    libm = ctypes.CDLL(ctypes.util.find_library("m"))
    libm.tanhf.restype, libm.tanhf.argtypes = ctypes.c_float, [ctypes.c_float]
    span = float(np.abs(world["orbit"].X).max())
    xs = np.unique(np.concatenate([np.linspace(-1, 1, 40001), np.linspace(-span, span, 20001)]).astype(np.float32))
    got = np.array([libm.tanhf(float(x)) for x in xs], dtype=np.float64)
    exact = np.tanh(xs.astype(np.float64))
    nz = exact != 0
    ulp = 2.0 ** (np.floor(np.log2(np.abs(exact[nz]))) - 23)
    assert np.all(got[~nz] == 0)
    assert float((np.abs(got[nz] - exact[nz]) / ulp).max()) <= LIBM_ULPS


def test_manifest_records_the_bound(world, tmp_path):
    """``codegen --real float`` writes this bound into manifest.json; a double build has none."""
    from cpgdesign.codegen import generate
    from cpgdesign.design.documents import ManifestDocument
    from cpgdesign.design.documents.precision import FIGURE, state

    for real in ("float", "double"):
        generate(GENERATED / EXAMPLE / "design.json", tmp_path / real, CodegenSettings(real=real, dt=DT))
    m = ManifestDocument.read(tmp_path / "float" / ManifestDocument.FILE)
    rec = m.float_rounding_bound
    stated = world["bound"]  # written at the stated precision of the manifest's figures (docs/documents.md)
    assert rec.u_abs == state(stated.u_abs, FIGURE) and rec.u_rel_peak == state(stated.u_rel_peak, FIGURE)
    assert rec.problem is None and rec.unit_roundoff == 2.0**-24
    assert ManifestDocument.read(tmp_path / "double" / ManifestDocument.FILE).float_rounding_bound is None

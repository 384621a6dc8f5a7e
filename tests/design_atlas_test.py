"""``rio atlas``: the (varpi, r, h, mu) stability atlas on dask.distributed (design/rio/atlas.py, cli/commands/atlas.py).

Sources of the asserted numbers: SciPy ``solve_ivp`` (DOP853, rtol 1e-11) monodromies of the
closed-loop linearization (14) on the same orbits (tests/scipy_reference.py), a different
integrator than the atlas's compiled fixed-step RK4; conditions (16) and (17) in their closed
form, written in the test; the same atlas computed on a LocalCluster and on a scheduler and a
worker started as separate processes; the store's own chunk files (modification times) for
what a resumed run did not recompute.
"""

from __future__ import annotations

import io
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import scipy_reference as ref

from cpgdesign.cli.commands.atlas import ATLAS_STORE, open_atlas, run_atlas
from cpgdesign.design.analysis.floquet import closed_loop_jacobian_function, closed_loop_rhs_function
from cpgdesign.design.analysis.orbit import rio_gain, rio_orbit
from cpgdesign.design.errors import SpecError
from cpgdesign.design.rio.atlas import AtlasProblem, chunk_plan, evaluate_block, parse_axis
from cpgdesign.design.spec.parse import load_spec

EXAMPLE = Path(__file__).parents[1] / "design" / "spec" / "examples" / "physical_load.toml"
AXES = {"varpi": (0.5, 60.0, 5), "r": (0.1, 10.0, 5), "h": (0.05, 0.2, 2), "mu": (1.001, 1.05, 2)}


def _run(run_cli, *args):
    r = run_cli(*args)
    return r.status, r.out, r.err


@pytest.fixture(scope="module")
def spec():
    return load_spec(EXAMPLE)


@pytest.fixture(scope="module")
def local_atlas(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("atlas") / "local"
    log = io.StringIO()
    run_atlas(spec, EXAMPLE.read_text(), AXES, out, workers=2, log=log)
    return open_atlas(out / ATLAS_STORE).load(), out, log.getvalue()


def test_floquet_max_agrees_with_a_tight_scipy_computation(spec):
    p = AtlasProblem.from_spec(spec)
    varpi, r, h, mu = [1.3, 3.0, 12.0], [0.5, 2.0, 8.0], [0.1], [1.001, 1.02]
    block = evaluate_block(p, varpi, r, h, mu)
    assert np.all(block["status"] == 1)
    f, A = closed_loop_rhs_function(), closed_loop_jacobian_function()
    near = 0
    for i, w in enumerate(varpi):
        for k_m, mv in enumerate(mu):
            orb = rio_orbit(h[0], mv, w, p.a, p.omega, steps=p.steps)
            assert block["zeta"][i, 0, 0, k_m] == pytest.approx(1 - mv * orb.kappa, abs=1e-12)
            for j, rv in enumerate(r):
                g = rio_gain(p.scale / rv, h[0], w, p.omega, orb.kappa)
                q = [h[0], mv, w, p.a, p.omega, p.m, p.d, p.k, p.alpha, p.beta, g]
                tau = np.abs(np.linalg.eigvals(ref.monodromy(f, A, orb.x0, orb.period, q))).max()
                err = abs(block["floquet_max"][i, j, 0, k_m] - tau)
                if tau < 2:  # where the verdict is decided: |d tau| <= 1e-6 (the accuracy)
                    near += 1
                    assert err <= 1e-6, (w, rv, mv, tau, err)
                else:  # far out (up to 1e13 here) the growth, not the digits, is what counts
                    assert err <= 1e-3 * tau, (w, rv, mv, tau, err)
    assert near >= 6


def test_region_stable_is_condition_17_at_every_point(local_atlas, spec):
    ds, _, _ = local_atlas
    m, d, k, alpha, beta, w_d = (spec.plant.m, spec.plant.d, spec.plant.k, spec.human.alpha, spec.human.beta,
                                 spec.target.omega)
    d_alpha, k_beta = (d - alpha) / m, (k - beta) / m
    W, R = np.meshgrid(ds["varpi"].values, ds["r"].values, indexing="ij")
    ratio = (w_d**2 - W**2) / (k_beta - W**2)
    closed_form = (d_alpha > 0) & (k_beta > 0) & (0 < ratio) & (ratio < R)
    for i in range(ds.sizes["h"]):
        for j in range(ds.sizes["mu"]):
            assert np.array_equal(ds["region_stable"].values[:, :, i, j], closed_form)
    assert closed_form.any() and not closed_form.all()


def test_the_atlas_on_an_external_scheduler_equals_the_local_one(local_atlas, spec, tmp_path, run_cli):
    ds, _, log = local_atlas
    assert "computed" in log and np.all(ds["status"].values > 0)
    with socket.socket() as s_:
        s_.bind(("127.0.0.1", 0))
        port = s_.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env=env)]
    try:
        time.sleep(1.0)
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                                       "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      env=env))
        status, _, err = _run(run_cli, "rio", "atlas", EXAMPLE, *[f"--{k}={a}:{b}:{n}" for k, (a, b, n) in AXES.items()],
                              "--scheduler", address, "--out", tmp_path / "remote")
        assert status == 0, err
    finally:
        for pr in procs[::-1]:
            pr.terminate()
        for pr in procs:
            pr.wait(timeout=30)
    remote = open_atlas(tmp_path / "remote" / ATLAS_STORE).load()
    for var in ("floquet_max", "zeta", "averaged_stable", "region_stable", "status"):
        np.testing.assert_array_equal(remote[var].values, ds[var].values, err_msg=var)
    assert remote.attrs["identity"] == ds.attrs["identity"] and "method" in remote.attrs
    assert (tmp_path / "remote" / "atlas_slices.png").stat().st_size > 0


def _chunk_files(store: Path) -> dict:
    return {p.relative_to(store): p.stat().st_mtime_ns for p in (store / "status").rglob("*") if p.is_file()
            and p.name != "zarr.json"}


def test_an_interrupted_atlas_resumes_without_recomputing_finished_chunks(local_atlas, spec, tmp_path):
    ds, _, _ = local_atlas
    out = tmp_path / "resume"
    _, plan = chunk_plan(tuple(AXES[k][2] for k in ("varpi", "r", "h", "mu")))
    assert len(plan) == 4

    def stop_after_two(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_atlas(spec, EXAMPLE.read_text(), AXES, out, workers=1, log=io.StringIO(), on_chunk=stop_after_two)
    store = out / ATLAS_STORE
    before = _chunk_files(store)
    assert len(before) == 2  # the status of two chunks written, the others still the fill value
    time.sleep(0.05)
    log = io.StringIO()
    run_atlas(spec, EXAMPLE.read_text(), AXES, out, workers=1, log=log)
    assert "2 of 4 chunks already computed, 2 to compute" in log.getvalue()
    after = _chunk_files(store)
    assert len(after) == 4 and all(after[f] == t for f, t in before.items())  # finished chunks untouched
    resumed = open_atlas(store).load()
    for var in ("floquet_max", "zeta", "averaged_stable", "region_stable", "status"):
        np.testing.assert_array_equal(resumed[var].values, ds[var].values, err_msg=var)


def test_a_store_of_other_axes_is_refused(local_atlas, run_cli):
    _, out, _ = local_atlas
    status, _, err = _run(run_cli, "rio", "atlas", EXAMPLE, "--varpi=0.5:60:6", "--r=0.1:10:5", "--h=0.05:0.2:2",
                          "--mu=1.001:1.05:2", "--workers", "1", "--out", out)
    assert status == 2 and "another spec or other axes" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args, field", [
    (("--varpi=0:10:5",), "--varpi"), (("--r=1:0.5:5",), "--r"), (("--h=-0.1:0.1:3",), "--h"),
    (("--mu=1:2:x",), "--mu"), (("--varpi=1:10:0",), "--varpi"), (("--workers", "0"), "--workers"),
])
def test_bad_atlas_options_are_exit_2_naming_them(tmp_path, args, field, run_cli):
    base = {"--varpi": "--varpi=1:10:3", "--r": "--r=0.5:2:3", "--h": "--h=0.1:0.2:2", "--mu": "--mu=1.001:1.01:2"}
    for a in args:
        base.pop(a.split("=")[0], None)
    rest = [a for a in args]
    status, _, err = _run(run_cli, "rio", "atlas", EXAMPLE, *base.values(), *rest, "--out", tmp_path / "o")
    assert status == 2 and field in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_parse_axis_round_trips():
    assert parse_axis("0.5:20:7", "varpi", positive=True) == (0.5, 20.0, 7)
    assert parse_axis("-0.2:-0.05:3", "h", nonzero=True) == (-0.2, -0.05, 3)
    with pytest.raises(SpecError, match="--h: must not contain 0"):
        parse_axis("-0.1:0.1:3", "h", nonzero=True)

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
from hypothesis import given, settings
from hypothesis import strategies as st

from cpgdesign.cli.commands.atlas import ATLAS_STORE, open_atlas, run_atlas
from cpgdesign.design.analysis.floquet import closed_loop_jacobian_function, closed_loop_rhs_function
from cpgdesign.design.analysis.orbit import rio_gain, rio_orbit
from cpgdesign.design.errors import SpecError
from cpgdesign.cli.values import parse_axis
from cpgdesign.design.rio.atlas import AtlasProblem, chunk_plan, evaluate_block
from cpgdesign.design.spec.parse import load_spec

EXAMPLE = Path(__file__).parents[2] / "design" / "spec" / "examples" / "physical_load.toml"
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


# --------------------------------------------------------------------------- --scheduler and the store's integrity

ATLAS_ARGS = [f"--{k}={a}:{b}:{n}" for k, (a, b, n) in AXES.items()]


def _assert_refused(res, field: str) -> str:
    """Exit 2 and exactly one line on stderr, naming ``field``."""
    lines = res.err.strip().splitlines()
    assert res.status == 2 and len(lines) == 1, (res.status, res.err[-2000:])
    assert lines[0].startswith("cpgdesign: error: ") and field in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("address", ["not a url", "tcp://host", "foo://x:1", "tcp://h:99999", "tcp://a b:80",
                                     "tcp://:80", "", "inproc://x", "tcp://h:1/path"])
def test_a_scheduler_address_of_the_wrong_form_is_exit_2_writing_nothing(run_cli, tmp_path, address):
    res = run_cli("rio", "atlas", EXAMPLE, *ATLAS_ARGS, f"--scheduler={address}", "--out", tmp_path / "o")
    _assert_refused(res, "--scheduler")
    assert not (tmp_path / "o").exists()


@settings(max_examples=80, deadline=None, database=None)
@given(st.text(max_size=24))
def test_check_scheduler_refuses_by_name_or_accepts_a_host_and_port(address):
    """Any text: a one-line SpecError naming --scheduler, or SCHEME://HOST:PORT that parses."""
    from distributed.comm import get_address_host_port

    from cpgdesign.cli.commands.atlas import check_scheduler

    try:
        check_scheduler(address)
    except SpecError as exc:
        assert str(exc).startswith("--scheduler: ") and "\n" not in str(exc)
        return
    host, port = get_address_host_port(address)
    assert host.strip() == host and host and 0 < port < 65536


def test_a_scheduler_out_of_reach_is_exit_2_in_one_line_writing_nothing(run_cli, tmp_path, monkeypatch):
    from cpgdesign.cli.commands import atlas

    monkeypatch.setattr(atlas, "CONNECT_TIMEOUT", 1.0)
    with socket.socket() as s_:  # a port nobody listens on
        s_.bind(("127.0.0.1", 0))
        port = s_.getsockname()[1]
    res = run_cli("rio", "atlas", EXAMPLE, *ATLAS_ARGS, "--scheduler", f"tcp://127.0.0.1:{port}", "--out",
                  tmp_path / "o")
    assert "cannot connect" in _assert_refused(res, "--scheduler")
    assert not (tmp_path / "o").exists()


def _tree(d: Path) -> dict:
    """Every file under ``d``: bytes and modification time."""
    return {p.relative_to(d): (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.fixture
def atlas_copy(local_atlas, tmp_path):
    """A copy of the finished local atlas's output directory."""
    import shutil

    _, out, _ = local_atlas
    shutil.copytree(out, tmp_path / "copy")
    return tmp_path / "copy"


def test_a_chunk_of_fill_values_is_written_and_counts_as_computed(tmp_path):
    """zarr skips a chunk equal to the fill value unless told: written, so that a missing file is a missing chunk.
    Here floquet_max and zeta NaN, averaged_stable and region_stable False (a chunk with no orbit anywhere)."""
    from cpgdesign.cli.commands.atlas import _axes, _chunks_to_compute, _create_store, _write_chunk

    axes = _axes(**AXES)
    shape = tuple(axes[k].size for k in ("varpi", "r", "h", "mu"))
    chunks, plan = chunk_plan(shape)
    store = tmp_path / ATLAS_STORE
    _create_store(store, axes, chunks, {})
    c = plan[0]
    size = (c.varpi.stop - c.varpi.start, c.r.stop - c.r.start, 1, 1)
    _write_chunk(store, c, {"floquet_max": np.full(size, np.nan), "zeta": np.full(size, np.nan),
                            "averaged_stable": np.zeros(size, bool), "region_stable": np.zeros(size, bool),
                            "status": np.full(size, 2, dtype=np.int8)})
    for var in ("floquet_max", "zeta", "averaged_stable", "region_stable", "status"):
        assert (store / var / "c" / "0" / "0" / "0" / "0").is_file(), var
    assert [t.index for t in _chunks_to_compute(store, plan, shape, chunks)] == [t.index for t in plan[1:]]


@pytest.mark.parametrize("var", ["floquet_max", "averaged_stable", "status"])
def test_a_deleted_chunk_is_recomputed_on_a_rerun(local_atlas, atlas_copy, run_cli, var):
    ds, _, _ = local_atlas
    store = atlas_copy / ATLAS_STORE
    (store / var / "c" / "0" / "0" / "1" / "0").unlink()
    res = run_cli("rio", "atlas", EXAMPLE, *ATLAS_ARGS, "--workers", "1", "--out", atlas_copy)
    assert res.status == 0, res.err
    assert "3 of 4 chunks already computed, 1 to compute" in res.err and "(1 chunks this run)" in res.err
    stable = int(np.sum((ds["status"].values == 1) & (ds["floquet_max"].values < 1)))
    assert f"Floquet-stable {stable};" in res.err
    resumed = open_atlas(store).load()
    for v in ("floquet_max", "zeta", "averaged_stable", "region_stable", "status"):
        np.testing.assert_array_equal(resumed[v].values, ds[v].values, err_msg=v)


@pytest.mark.parametrize("damage, field", [
    ("zeta/c/0/0/0/1", "zeta/c/0/0/0/1"),  # 64 random bytes
    ("status/c/0/0/1/1", "status/c/0/0/1/1"),
    ("region_stable", "region_stable"),  # the variable removed
    ("status", "status"),
], ids=["random-bytes-zeta", "random-bytes-status", "no-region_stable", "no-status"])
def test_an_unreadable_chunk_or_a_missing_variable_is_exit_2_naming_it(atlas_copy, run_cli, damage, field):
    import shutil

    store = atlas_copy / ATLAS_STORE
    if "/" in damage:
        (store / damage).write_bytes(os.urandom(64))
    else:
        shutil.rmtree(store / damage)
    before = _tree(atlas_copy)
    res = run_cli("rio", "atlas", EXAMPLE, *ATLAS_ARGS, "--workers", "1", "--out", atlas_copy)
    line = _assert_refused(res, field)
    assert str(store) in line
    assert _tree(atlas_copy) == before  # nothing written


def test_the_batch_takes_its_loop_parameters_by_name_and_refuses_a_missing_or_unknown_one():
    """The compiled batch's parameters are named (CLOSED_LOOP_FLOQUET_PARAMS): the packed rows follow the names
    whatever the mapping's order, and a missing, unknown or misshapen entry is a ValueError naming it."""
    from cpgdesign.design.analysis.floquet import CLOSED_LOOP_FLOQUET_PARAMS
    from cpgdesign.design.analysis.rio_batch import loop_parameters

    values = {k: float(i) for i, k in enumerate(CLOSED_LOOP_FLOQUET_PARAMS)}
    values["g"] = np.array([10.0, 20.0, 30.0])
    q = loop_parameters(3, dict(reversed(list(values.items()))))
    assert q.shape == (11, 3)
    assert np.array_equal(q[:10], np.repeat(np.arange(10.0)[:, None], 3, axis=1))
    assert np.array_equal(q[10], [10.0, 20.0, 30.0])
    for bad, word in (({k: v for k, v in values.items() if k != "beta"}, "beta"), ({**values, "zeta": 0.0}, "zeta"),
                      ({**values, "m": np.ones(2)}, "m has shape")):
        with pytest.raises(ValueError, match=word):
            loop_parameters(3, bad)


def test_a_map_evaluated_into_numpy_memory_is_the_map_called():
    """design/analysis/batch.py mapped: Function.buffer straight into NumPy arrays against the map called as usual
    (a dense and a sparse output, an input given once for every point)."""
    import casadi as ca

    from cpgdesign.design.analysis.batch import mapped

    t, p = ca.SX.sym("t"), ca.SX.sym("p", 2)
    dense = ca.Function("f", [t, p], [ca.vertcat(ca.sin(t) * p[0], ca.exp(-t) + p[1]), t * t])
    sparse = ca.Function("g", [t, p], [ca.vertcat(ca.sin(t), 0)])  # a structural zero
    ts = np.linspace(0.0, 3.0, 1001)[None, :]
    for f in (dense, sparse):
        got = mapped(f, ts.size, ts, np.array([[2.0], [-1.0]]))
        want = [np.asarray(o, dtype=float).T
                for o in f.map(ts.size).call([ts, np.repeat([[2.0], [-1.0]], ts.size, axis=1)])]
        assert len(got) == len(want) and all(np.array_equal(a, b) for a, b in zip(got, want))
        assert got[0].shape == (ts.size, 2)


def test_a_point_has_the_same_monodromy_in_every_batch_size():
    """The compiled batches come in sizes (rio_batch.BATCH_SIZES, the remainder padded): a point's monodromy is the
    same bit for bit whether it is computed alone, among 3 (size 4), 17 (size 64) or 300 (256 and 64) points."""
    from cpgdesign.design.analysis.rio_batch import BATCH_SIZES, monodromies_batch

    orb = rio_orbit(2.0, 1.001, 10.0, 0.3, 1.5708, steps=256)
    x0 = np.asarray(orb.x0, dtype=float)[:, None]
    rng = np.random.default_rng(3)
    params = dict(h=orb.h, mu=orb.mu, varpi=orb.varpi, a=orb.a, omega=orb.omega, g=rio_gain(25.0, orb.h, orb.varpi, orb.omega, orb.kappa),
                  m=1.18, d=25.8, k=0.0, alpha=rng.uniform(-2, 2, 300), beta=rng.uniform(-3, 0, 300))

    def batch(idx):
        sub = {k: (v[idx] if isinstance(v, np.ndarray) else v) for k, v in params.items()}
        return monodromies_batch(np.repeat(x0, len(idx), axis=1), np.full(len(idx), orb.period), sub, 256)

    every = batch(np.arange(300))
    assert BATCH_SIZES[0] == 1 and np.all(np.isfinite(every))
    for idx in ([5], [0, 150, 299], list(range(17))):
        assert np.array_equal(batch(np.array(idx)), every[idx])

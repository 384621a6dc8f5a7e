"""``cpgdesign rio atlas SPEC --varpi LO:HI:N --r LO:HI:N --h LO:HI:N --mu LO:HI:N [--workers N] [--scheduler ADDRESS]``.

The ``(varpi, r, h, mu)`` stability atlas (:mod:`cpgdesign.design.rio.atlas`) computed on
dask.distributed and written chunk by chunk into ``atlas.zarr``, an xarray Dataset with the
dimensions ``varpi, r, h, mu`` and the variables ``floquet_max, zeta, averaged_stable,
region_stable`` (and ``status``), the spec, the toolkit's version and the method in its
attributes.

Resuming
    The store is created first (metadata only: ``to_zarr(compute=False)`` of a lazy template) with
    its Zarr chunks equal to the work chunks (:func:`~cpgdesign.design.rio.atlas.chunk_plan`), so
    each finished chunk is one region write (every chunk of every variable is written, even one
    equal to the fill value).  A chunk's ``status`` (0: not computed, the store's fill value) is
    written after its data: a chunk whose ``status`` is still 0 was not finished, and rerunning the
    same command computes only those, and those of which a variable's chunk is missing
    (:func:`_chunks_to_compute`).  A store made for another spec or other axes, one without a
    variable or with a chunk that does not decode is refused (exit 2, naming it), not mixed.
Where it runs
    By default a ``LocalCluster`` with ``--workers`` single-threaded worker processes (default: the
    machine's cores); with ``--scheduler tcp://host:port`` the same tasks go to an existing Dask
    cluster (its workers need cpgdesign installed).  The address's form is checked first
    (:func:`check_scheduler`), and the client connects before anything is written or printed.
    The client writes the store as results arrive, so the workers need no access to its file system.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from cpgdesign.cli.status import ExitCode
from cpgdesign.design.errors import SpecError

__all__ = ["run_atlas", "ATLAS_STORE", "open_atlas", "check_scheduler"]

#: The store's name inside the output directory.
ATLAS_STORE = "atlas.zarr"

#: Most points of one atlas.
MAX_POINTS = 10**8

#: Seconds the client tries to reach ``--scheduler``.
CONNECT_TIMEOUT = 20.0


def _axes(varpi, r, h, mu) -> dict:
    """Axis values from ``(lo, hi, n)``: ``varpi`` and ``r`` log-spaced (as ``region``), ``h`` and ``mu`` linear."""
    return {"varpi": np.geomspace(varpi[0], varpi[1], varpi[2]), "r": np.geomspace(r[0], r[1], r[2]),
            "h": np.linspace(h[0], h[1], h[2]), "mu": np.linspace(mu[0], mu[1], mu[2])}


def _identity(spec_text: str, axes: dict, steps: int) -> str:
    """A hash of what the store holds (the spec's text, the axes, the steps): a rerun must match it."""
    h = hashlib.sha256(spec_text.encode("utf-8"))
    for k in ("varpi", "r", "h", "mu"):
        h.update(np.ascontiguousarray(axes[k], dtype=float).tobytes())
    h.update(str(steps).encode())
    return h.hexdigest()


def _create_store(path: Path, axes: dict, chunks: tuple, attrs: dict) -> None:
    import dask.array as da
    import xarray as xr

    from cpgdesign.design.rio.atlas import ATLAS_DIMS

    shape = tuple(axes[k].size for k in ATLAS_DIMS)
    lazy = {
        "floquet_max": da.full(shape, np.nan, chunks=chunks, dtype="f8"),
        "zeta": da.full(shape, np.nan, chunks=chunks, dtype="f8"),
        "averaged_stable": da.zeros(shape, chunks=chunks, dtype=bool),
        "region_stable": da.zeros(shape, chunks=chunks, dtype=bool),
        "status": da.zeros(shape, chunks=chunks, dtype="i1"),
    }
    meta = {
        "floquet_max": {"long_name": "largest |Floquet multiplier| of the closed-loop linearization (14)"},
        "zeta": {"long_name": "zeta = 1 - mu kappa of the orbit x_d of (10)"},
        "averaged_stable": {"long_name": "averaged polynomial (27) Hurwitz at the point's zeta"},
        "region_stable": {"long_name": "Theorem 2's region: (16) and (17), (27) Hurwitz at zeta = 0"},
        "status": {"long_name": "0 not computed, 1 computed, 2 no orbit x_d, 3 closed loop faster than the RK4 "
                                "steps resolve"},
    }
    ds = xr.Dataset({k: (ATLAS_DIMS, v, meta[k]) for k, v in lazy.items()},
                    coords={k: (k, axes[k]) for k in ATLAS_DIMS}, attrs=attrs)
    ds["varpi"].attrs["long_name"] = "RIO natural frequency varpi (rad/s), log-spaced"
    ds["r"].attrs["long_name"] = "r = |d - alpha| / delta, log-spaced"
    ds["h"].attrs["long_name"] = "RIO sensory gain h"
    ds["mu"].attrs["long_name"] = "RIO inhibition strength mu"
    enc = {k: {"chunks": chunks} for k in lazy}
    ds.to_zarr(path, mode="w-", compute=False, encoding=enc, consolidated=False)


def open_atlas(path):
    """The atlas store as an ``xarray.Dataset`` (lazy)."""
    import xarray as xr

    return xr.open_zarr(path, consolidated=False)


def _write_chunk(path: Path, chunk, block: dict) -> None:
    """Write one computed chunk: its data, then its ``status`` (every chunk file, even one of fill values)."""
    import xarray as xr

    from cpgdesign.design.rio.atlas import ATLAS_DIMS, ATLAS_VARIABLES

    region = chunk.region()
    data = xr.Dataset({k: (ATLAS_DIMS, block[k]) for k in ATLAS_VARIABLES})
    data.to_zarr(path, region=region, mode="r+", consolidated=False, write_empty_chunks=True)
    xr.Dataset({"status": (ATLAS_DIMS, block["status"])}).to_zarr(path, region=region, mode="r+",
                                                                       consolidated=False, write_empty_chunks=True)


def _chunks_to_compute(store: Path, plan: list, shape: tuple, chunks: tuple) -> list:
    """The chunks of ``plan`` a run into an existing ``store`` computes, each chunk of each variable checked.

    A chunk is computed when its ``status`` has a 0 (not finished) or when one of its variables' chunk
    files is missing (:func:`_write_chunk` writes them all).

    Raises
    ------
    SpecError
        A variable is missing or not an array of the atlas's shape, or a chunk file does not decode
        (named; deleting that file makes the next run recompute the chunk).
    """
    import zarr

    from cpgdesign.design.rio.atlas import ATLAS_DIMS, ATLAS_VARIABLES

    group = zarr.open_group(store, mode="r")
    arrays = {}
    for var in (*ATLAS_VARIABLES, "status"):
        try:
            arrays[var] = group[var]
        except KeyError:
            raise SpecError(f"{store}: the variable {var} is missing; remove the store or use another --out") from None
        except Exception as exc:  # its zarr.json is not one zarr wrote
            raise SpecError(f"{store}: the variable {var} is unreadable ({exc.__class__.__name__}); remove the store "
                            "or use another --out") from None
        if not isinstance(arrays[var], zarr.Array) or (arrays[var].shape, arrays[var].chunks) != (shape, chunks):
            raise SpecError(f"{store}: the variable {var} is not an array of this atlas's shape and chunks; remove "
                            "the store or use another --out")
    todo = []
    for c in plan:
        region = c.region()
        where = tuple(region[k] for k in ATLAS_DIMS)
        coords = tuple(region[k].start // n for k, n in zip(ATLAS_DIMS, chunks))
        finished = True
        for var, arr in arrays.items():
            key = arr.metadata.encode_chunk_key(coords)
            if not (store / var / key).is_file():
                finished = False
                continue
            try:
                block = arr[where]
            except Exception as exc:  # whatever the codecs raise on bytes they did not write
                raise SpecError(f"{store}: the chunk {var}/{key} is unreadable ({exc.__class__.__name__}); delete "
                                "that file to have the chunk recomputed, or use another --out") from None
            if var == "status" and np.any(block == 0):
                finished = False
        if not finished:
            todo.append(c)
    return todo


def check_scheduler(address: str) -> None:
    """Refuse a ``--scheduler`` that is not of the form ``SCHEME://HOST:PORT`` (one-line :class:`SpecError`)."""
    from distributed.comm import get_address_host_port

    try:
        host, port = get_address_host_port(address)
    except ValueError as exc:
        reason = " ".join(str(exc).split())
        raise SpecError(f"--scheduler: expected a Dask scheduler address such as tcp://host:8786 (got {address!r}: "
                        f"{reason})") from None
    if not host or any(ch.isspace() for ch in host) or not 0 < port < 65536:
        raise SpecError(f"--scheduler: expected a Dask scheduler address such as tcp://host:8786 (got {address!r})")


def _client(workers: int | None, scheduler: str | None):
    """A dask.distributed client: the given scheduler, or a LocalCluster of single-threaded processes."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout=f"{CONNECT_TIMEOUT:g}s"), None
        except (OSError, TimeoutError, ValueError, TypeError) as exc:  # TypeError: tls:// without a TLS config
            reason = " ".join(str(exc).split()) or exc.__class__.__name__
            raise SpecError(f"--scheduler: cannot connect to {scheduler!r} ({reason})") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=40)
    return Client(cluster), cluster


def run_atlas(spec, spec_text: str, axes_args: dict, out_dir, workers: int | None = None,
              scheduler: str | None = None, log=None, on_chunk=None, steps: int | None = None) -> ExitCode:
    """The ``cpgdesign rio atlas`` command (module notes).

    Parameters
    ----------
    spec : Spec
        A 1-DOF spec with [plant], [target] and [human].
    spec_text : str
        The spec file's text (stored in the attributes; part of the store's identity).
    axes_args : dict
        ``varpi, r, h, mu`` -> ``(lo, hi, n)`` from :func:`~cpgdesign.cli.values.parse_axis`.
    out_dir : path
        Directory of ``atlas.zarr`` and the figures.
    workers : int, optional
        LocalCluster worker processes (default: the machine's cores).
    scheduler : str, optional
        Address of an existing Dask scheduler (:func:`check_scheduler`; the client connects before anything
        is written).
    log : file, optional
        Where the summary goes (stderr by default).
    on_chunk : callable, optional
        Called with ``(done, total)`` after each chunk is written (the progress hook).
    steps : int, optional
        RK4 steps per period (default :data:`~cpgdesign.design.analysis.orbit.DEFAULT_STEPS`).

    Returns
    -------
    ExitCode
        OK (the atlas is a picture, not a certificate).
    """
    from cpgdesign.design.analysis.orbit import DEFAULT_STEPS
    from cpgdesign.design.rio.atlas import AtlasProblem, chunk_plan

    if scheduler is not None:
        check_scheduler(scheduler)
    log = log or sys.stderr
    steps = int(steps or DEFAULT_STEPS)
    problem = AtlasProblem.from_spec(spec, steps=steps)
    axes, shape = _grid(problem, axes_args)
    chunks, plan = chunk_plan(shape)
    identity = _identity(spec_text, axes, steps)
    out = Path(out_dir)
    store = out / ATLAS_STORE
    resuming = store.exists()
    todo = _resumed_chunks(store, identity, plan, shape, chunks) if resuming else list(plan)
    tic = time.perf_counter()
    client = cluster = None
    if todo:  # connected (or refused, one line) before anything is written or printed
        client, cluster = _client(workers, scheduler)
    startup = time.perf_counter() - tic
    try:
        if resuming:
            print(f"cpgdesign: rio atlas: resuming {store}: {len(plan) - len(todo)} of {len(plan)} chunks already "
                  f"computed, {len(todo)} to compute", file=log)
        else:
            out.mkdir(parents=True, exist_ok=True)
            _create_store(store, axes, chunks, _attrs(spec, spec_text, identity, steps, problem))
            print(f"cpgdesign: rio atlas: {int(np.prod(shape))} points in {len(plan)} chunks into {store}", file=log)
        tic = time.perf_counter()
        if todo:
            _compute(client, problem, axes, store, plan, todo, on_chunk)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    elapsed = time.perf_counter() - tic
    _summarize(spec, store, len(todo), elapsed, startup, log)
    return ExitCode.OK


def _grid(problem, axes_args: dict) -> tuple[dict, tuple]:
    """The axes' values and the atlas's shape, refused (one line) at a singular ``varpi`` or too many points."""
    from cpgdesign.design.rio.atlas import ATLAS_DIMS

    axes = _axes(**axes_args)
    if np.any(np.isclose(axes["varpi"], problem.omega, rtol=1e-9, atol=0.0)):
        raise SpecError(f"--varpi: a grid value equals [target].omega = {problem.omega:g}, where g of (11a) is "
                        "singular; shift LO or HI")
    shape = tuple(axes[k].size for k in ATLAS_DIMS)
    if int(np.prod(shape)) > MAX_POINTS:
        raise SpecError(f"--varpi, --r, --h, --mu: {int(np.prod(shape))} points exceed {MAX_POINTS:g}")
    return axes, shape


def _resumed_chunks(store: Path, identity: str, plan: list, shape: tuple, chunks: tuple) -> list:
    """The chunks a rerun into the existing ``store`` computes; a store of another atlas is refused (one line)."""
    try:
        held = open_atlas(store)
    except Exception as exc:  # not a store this command wrote
        raise SpecError(f"{store}: exists and is not an atlas store ({exc.__class__.__name__}); use another "
                        "--out or remove it") from None
    if held.attrs.get("identity") != identity:
        raise SpecError(f"{store}: holds an atlas of another spec or other axes; use another --out or remove it")
    return _chunks_to_compute(store, plan, shape, chunks)


def _attrs(spec, spec_text: str, identity: str, steps: int, problem) -> dict:
    """The new store's attributes: its identity, the spec, the toolkit's version, the problem and the method."""
    from cpgdesign.design.documents.base import cpgdesign_version
    from cpgdesign.design.rio.atlas import STATUS

    return {"title": f"cpgdesign rio atlas of {spec.name}", "identity": identity, "spec_name": spec.name,
            "spec": spec_text, "cpgdesign_version": cpgdesign_version(), "steps": steps,
            "problem": json.dumps({k: getattr(problem, k) for k in ("m", "d", "k", "alpha", "beta", "a",
                                                                     "omega")}),
            "method": ("per point (varpi, r, h, mu): the RIO (varpi, delta = |d - alpha| / r, h, mu) with g "
                       "of (11a) at the orbit's kappa closed with the spec's plant (1), human (6) and target "
                       f"(2); floquet_max of (14) by fixed-step RK4 ({steps} steps per period), the orbit x_d "
                       "of (10) computed once per (varpi, h, mu) and shared along r, the monodromies in "
                       "compiled CasADi batches; zeta = 1 - mu kappa; averaged_stable: (27) Hurwitz at zeta; "
                       "region_stable: (27) Hurwitz at zeta = 0, i.e. (16) and (17)"),
            "status_codes": json.dumps({str(k): v for k, v in STATUS.items()})}


def _compute(client, problem, axes: dict, store: Path, plan: list, todo: list, on_chunk) -> None:
    """The chunks ``todo`` on the cluster, each written into ``store`` as it arrives (a bar on a terminal)."""
    from distributed import as_completed

    from cpgdesign.design.rio.atlas import compute_chunk

    bar = None
    try:
        if sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=len(plan), initial=len(plan) - len(todo), desc="rio atlas", unit="chunk",
                       file=sys.stderr)
        by_index = {c.index: c for c in todo}
        futures = [client.submit(compute_chunk, problem, axes, c, pure=False) for c in todo]
        done = len(plan) - len(todo)
        for _, (index, block) in as_completed(futures, with_results=True):
            _write_chunk(store, by_index[index], block)
            done += 1
            if bar is not None:
                bar.update(1)
            if on_chunk is not None:
                on_chunk(done, len(plan))
    finally:
        if bar is not None:
            bar.close()


def _summarize(spec, store: Path, chunks_run: int, elapsed: float, startup: float, log) -> None:
    """The summary line of the store's points on ``log``, and the two figures next to the store."""
    ds = open_atlas(store)
    st = ds["status"].values
    fm = ds["floquet_max"].values
    computed = st == 1
    print(f"cpgdesign: rio atlas: {int(computed.sum())} of {st.size} points computed in {elapsed:.2f} s after "
          f"{startup:.2f} s of cluster start ({chunks_run} chunks this run); Floquet-stable {int(np.sum(computed & (fm < 1)))}; no orbit "
          f"{int(np.sum(st == 2))}; too fast for the RK4 steps {int(np.sum(st == 3))}", file=log)
    from cpgdesign.design.figures.atlas import atlas_slices_figure, atlas_summary_figure
    from cpgdesign.design.figures.common import save_figure

    save_figure(atlas_slices_figure(ds, spec), store.parent / "atlas_slices.png")
    save_figure(atlas_summary_figure(ds, spec.name), store.parent / "atlas_summary.png")

"""The co-simulation's loop in C: ``templates/harness_closed_loop.c`` built once per machine and called with ctypes.

:func:`closed_loop` runs a scenario's whole sampled closed loop (a :class:`~.drivers.HostController`
and the scenario's :class:`~.cosim.AffinePlant`) in one call: what
:func:`~.cosim.simulate_sampled` does one Python call per sample (about 12 us a sample; 0.2 us here).
:func:`plant_step` and :func:`plant_forced` are the same plant arithmetic for the paths that keep a
Python loop (an FMU stepped by FMPy) and for a recorded force (:func:`~.cosim.simulate_forced`), so
every path gives the same plant states bit for bit.

The library is compiled with ``gcc -O2 -ffp-contract=off`` (no fused multiply-add: the sums are the
source's), kept in a directory of the user's own in the system's temporary directory under the
hash of its source and the compiler's version, written to a unique name and renamed into place.
Without a C compiler :func:`library` is None and the callers keep their Python loops (numpy's
arithmetic then, the same on every path).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

__all__ = ["build_library", "library", "controller_pointers", "feed", "plant_step", "plant_forced", "closed_loop", "python_loop", "host_loop", "SOURCE", "FLAGS"]

#: The loop's C source.
SOURCE = Path(__file__).resolve().parent.parent / "templates" / "harness_closed_loop.c"
#: Its compile flags (C99, optimised, no contraction of a * b + c into one rounding).
FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")

_D = ctypes.POINTER(ctypes.c_double)


def build_library(prefix: str, sources: dict, flags=FLAGS) -> Path | None:
    """A shared library of C ``sources`` (file name -> text), built once per machine: kept in the user's cache
    directory as ``<prefix>_<hash>.so`` (the hash of the sources, the flags and the compiler's version), written to
    a unique name and renamed into place.  None without a C compiler, or when it cannot build them."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return None
    from cpgdesign.design.analysis.batch import user_cache_dir

    from .build import _compiler_version

    h = hashlib.sha256(" ".join(flags).encode() + _compiler_version(cc).encode())
    for name in sorted(sources):
        h.update(name.encode() + b"\0" + sources[name].encode() + b"\0")
    digest = h.hexdigest()[:16]
    cache = user_cache_dir("cpgdesign-loop")
    lib = cache / f"{prefix}_{digest}.so"
    if lib.is_file():
        return lib
    work = cache / f".{prefix}_{digest}.{os.getpid()}"
    work.mkdir(exist_ok=True)
    try:
        for name, text in sources.items():
            (work / name).write_text(text)
        subprocess.run([cc, *flags, "-o", str(work / "lib.so"), *(str(work / n) for n in sorted(sources)), "-lm"],
                       check=True, capture_output=True, timeout=300)
        os.replace(work / "lib.so", lib)
    except (OSError, subprocess.SubprocessError):  # a compiler that cannot build them: the callers' Python loops
        return None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return lib


@functools.lru_cache(maxsize=None)
def library() -> ctypes.CDLL | None:
    """The loop library (built on first use), or None without a C compiler (or one that cannot build it)."""
    lib = build_library("cpgdesign_loop", {SOURCE.name: SOURCE.read_text()})
    if lib is None:
        return None
    cdll = ctypes.CDLL(str(lib))
    cdll.cpgdesign_plant_step.restype = None
    cdll.cpgdesign_plant_step.argtypes = [ctypes.c_int, ctypes.c_int] + [ctypes.c_void_p] * 6  # addresses
    cdll.cpgdesign_plant_forced.restype = None
    cdll.cpgdesign_plant_forced.argtypes = [ctypes.c_long, ctypes.c_int] + [_D] * 6
    for real in ("double", "float"):
        fn = getattr(cdll, f"cpgdesign_closed_loop_{real}")  # an attribute: cached with its argtypes
        fn.restype = ctypes.c_long
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_long,
                       ctypes.c_int, ctypes.c_long, _D, _D, _D, _D, _D, _D, _D, ctypes.POINTER(ctypes.c_int),
                       ctypes.c_void_p]
        feed = getattr(cdll, f"cpgdesign_feed_{real}")
        feed.restype = None
        feed.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
                         ctypes.c_long, ctypes.c_long, ctypes.c_int, ctypes.c_long, _D, _D,
                         ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
    return cdll


def controller_pointers(host) -> tuple:
    """What the loops in C take of ``host`` (a :class:`~.drivers.HostController`): its ``<name>_step``,
    ``<name>_engage`` (``<name>_init`` for C generated before it existed) and ``<name>_init`` as addresses, its
    struct by reference, and the struct's size."""
    engage = host._engage if host._engage is not None else host._init
    return (ctypes.cast(host._step, ctypes.c_void_p), ctypes.cast(engage, ctypes.c_void_p),
            ctypes.cast(host._init, ctypes.c_void_p), ctypes.byref(host._state), ctypes.sizeof(host._state))


def feed(host, z: np.ndarray, reinit: int | None, engage: int | None) -> tuple[np.ndarray, np.ndarray, bytes]:
    """``host`` (a :class:`~.drivers.HostController`) fed the rows of ``z`` open loop in C, from ``<name>_init``:
    the outputs, the statuses and the structs after init and after each step (:meth:`~.drivers.HostController.run`).
    """
    lib = library()
    N, n = z.shape
    U = np.empty((N, n))
    st = np.zeros(N, dtype=np.intc)
    step, engage_fn, init, state, size = controller_pointers(host)
    snaps = ctypes.create_string_buffer((N + 1) * size)
    zz = _c(z)
    getattr(lib, f"cpgdesign_feed_{host.manifest.real}")(
        step, engage_fn, init, state, size, -1 if reinit is None else int(reinit),
        -1 if engage is None else int(engage), n, N, _ptr(zz), _ptr(U), st.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
        snaps)
    return U, st.astype(int), snaps.raw


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_D)


def _c(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def plant_step(A: np.ndarray, B: np.ndarray, r: np.ndarray, xp: np.ndarray, ug: np.ndarray) -> np.ndarray:
    """``A xp + B ug + r`` with the C loop's arithmetic (numpy's without a C compiler)."""
    lib = library()
    if lib is None:
        return A @ xp + B @ ug + r
    n2, n = B.shape
    out = np.empty(n2)
    A, B, r, xp, ug = (_c(v) for v in (A, B, r, xp, ug))
    lib.cpgdesign_plant_step(n2, n, *(a.ctypes.data for a in (A, B, r, xp, ug, out)))
    return out


def plant_forced(A: np.ndarray, B: np.ndarray, r: np.ndarray, gate: np.ndarray, u: np.ndarray,
                 x0: np.ndarray) -> np.ndarray:
    """The plant states ``X`` (``(N, 2n)``) driven by the held forces ``gate[k] u[k]`` from ``x0``."""
    N, n = u.shape
    X = np.empty((N, 2 * n))
    X[0] = x0
    lib = library()
    if lib is None:
        for k in range(N - 1):
            X[k + 1] = A[k] @ X[k] + B[k] @ (gate[k] * u[k]) + r[k]
        return X
    A, B, r, gate, u = (_c(v) for v in (A, B, r, gate, u))
    lib.cpgdesign_plant_forced(N, n, _ptr(A), _ptr(B), _ptr(r), _ptr(gate), _ptr(u), _ptr(X))
    return X


def closed_loop(host, A: np.ndarray, B: np.ndarray, r: np.ndarray, gate: np.ndarray, x0: np.ndarray,
                engage_at: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, bytes, int]:
    """The sampled closed loop of ``host`` (a :class:`~.drivers.HostController` at its initial state) in C.

    Parameters
    ----------
    host : HostController
    A, B, r : ndarray
        The plant's steps (``(N, 2n, 2n)``, ``(N, 2n, n)``, ``(N, 2n)``).
    gate : ndarray (N,)
        The ``assist`` of each sample interval.
    x0 : ndarray (2n,)
        The plant's initial state.
    engage_at : int or None
        The sample before whose step ``<name>_engage`` is called (None: never).

    Returns
    -------
    X : ndarray (N, 2n)
        Plant states (NaN after the plant left the finite numbers).
    U : ndarray (N, n)
        Controller outputs (NaN likewise).
    status : ndarray (N,) int
    snapshots : bytes
        The controller's struct after init and after each step done (``records`` of them).
    records : int
    """
    lib = library()
    N, n = len(gate), host.nz
    X, U = np.full((N, 2 * n), np.nan), np.full((N, n), np.nan)
    st = np.zeros(N, dtype=np.intc)
    step, engage, _, state, size = controller_pointers(host)
    snaps = ctypes.create_string_buffer((N + 1) * size)
    xp = _c(x0).copy()
    A, B, r, gate = (_c(v) for v in (A, B, r, gate))
    fn = getattr(lib, f"cpgdesign_closed_loop_{host.manifest.real}")
    done = fn(step, engage, state, size, -1 if engage_at is None else int(engage_at), n, N, _ptr(A), _ptr(B),
              _ptr(r), _ptr(gate), _ptr(xp), _ptr(X), _ptr(U), st.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
              snaps)
    return X, U, st.astype(int), snaps.raw[:(done + 1) * size], int(done) + 1


def python_loop(plant, gate: np.ndarray, xp: np.ndarray, step) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sampled closed loop one Python call ``step(z) -> (u, status)`` per sample (an FMU stepped by FMPy):
    :func:`closed_loop`'s loop, the plant steps :func:`plant_step`'s (``plant``: an
    :class:`~.cosim.AffinePlant`)."""
    N, n = len(gate), plant.B.shape[2]
    X, U = np.full((N, 2 * n), np.nan), np.full((N, n), np.nan)
    st = np.zeros(N, dtype=int)
    lib = library()
    if lib is not None:  # plant_step's C with the addresses computed once (no conversions per sample)
        A, B, r = (_c(v) for v in (plant.A, plant.B, plant.r))
        x, ug, out = np.empty(2 * n), np.empty(n), np.empty(2 * n)
        fn, ptrs = lib.cpgdesign_plant_step, (x.ctypes.data, ug.ctypes.data, out.ctypes.data)
        (a0, sa), (b0, sb), (r0, sr) = ((v.ctypes.data, v.strides[0]) for v in (A, B, r))

        def advance(k, xp, force):
            x[:], ug[:] = xp, force
            fn(2 * n, n, a0 + k * sa, b0 + k * sb, r0 + k * sr, *ptrs)
            return out.copy()
    else:
        advance = plant.step
    for k in range(N):
        X[k] = xp
        U[k], st[k] = step(xp[:n])
        if k + 1 < N:
            xp = advance(k, xp, gate[k] * U[k])
            if not np.isfinite(xp).all():
                break
    return X, U, st


def host_loop(sc, host, dt: float, in_c: bool = True):
    """The scenario ``sc`` closed with ``host`` (a :class:`~.drivers.HostController` at its initial state), the
    C's whole struct recorded at every sample: in C (:func:`closed_loop`), or one ctypes call per sample
    (``in_c`` False, or without a C compiler for the loop library); with a rig, :meth:`~.rig.RigModel.run` with
    ``host`` (its loop in C, :mod:`.rig_loop`, unless ``in_c`` is False).

    Returns
    -------
    LoopResult
    StateTrace
        The struct after init and after each step.
    """
    from .cosim import simulate_sampled
    from .drivers import StateTrace

    reinit = sc.reset_sample(dt)
    if sc.rig is not None:  # the rig's loop (in C unless in_c is False: rig_loop.py)
        from .cosim import sample_grid

        trace, _, _ = sc.rig.run(sc, dt, 0, sample_grid(sc.t_end, dt).size, host=host, engage_at=reinit, in_c=in_c)
        return sc.rig.result(sc, trace), StateTrace.from_buffer(host, trace["snapshots"], trace["records"])
    if in_c and library() is not None:
        traces = []

        def in_c(plant, gate, xp0):
            X, U, st, snapshots, records = closed_loop(host, plant.A, plant.B, plant.r, gate, xp0, reinit)
            traces.append(StateTrace.from_buffer(host, snapshots, records))
            return X, U, st

        return simulate_sampled(sc, None, dt, loop=in_c), traces[0]
    full = StateTrace(host)
    full.record()

    def recorded_step(z):
        if len(full) - 1 == reinit:
            host.engage()
        out = host.step(z)
        full.record()
        return out

    return simulate_sampled(sc, recorded_step, dt), full

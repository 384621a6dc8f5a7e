"""Compiled batches: a CasADi function generated to C once, compiled and cached on disk.

The CasADi virtual machine interprets a function instruction by instruction; the same
function generated to C and compiled with ``gcc -O3`` runs it 5-10 times faster (measured:
the 4845-instruction plant step of a verification run over 92001 samples, 1.87 s in the
virtual machine, 0.38 s compiled, bit for bit the same numbers) and is compiled once per
machine (the library's name carries the hash of its C source).  Used by the atlas's
batches (:mod:`cpgdesign.design.rio.atlas`), the sweep (:mod:`cpgdesign.design.rio.sweep`)
and the verification's plant steps (:mod:`cpgdesign.verification.cosim`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["compiled", "batched", "derived", "mapped", "COMPILE_WORK", "user_cache_dir"]


def user_cache_dir(prefix: str):
    """``<tmp>/<prefix>-<uid>``, made mode 0700: where the compiled libraries are kept once per machine; a directory
    of that name that is not the user's alone is never loaded from (a fresh private one instead)."""
    import os
    import tempfile
    from pathlib import Path

    uid = os.getuid() if hasattr(os, "getuid") else 0
    cache = Path(tempfile.gettempdir()) / f"{prefix}-{uid}"
    cache.mkdir(mode=0o700, exist_ok=True)
    st = cache.stat()
    if hasattr(os, "getuid") and (st.st_uid != uid or st.st_mode & 0o022):
        cache = Path(tempfile.mkdtemp(prefix=f"{prefix}-"))
    return cache


def compiled(F, name: str):
    """``F`` generated to C, compiled with ``gcc -O3`` and loaded (:func:`casadi.external`).

    Parameters
    ----------
    F : casadi.Function
        Any function (SX or MX, a ``map`` of one, ...); its inputs and outputs keep their names.
    name : str
        The C symbol and the library's file name (with the hash of the source).

    Returns
    -------
    casadi.Function
        The compiled function, or ``F`` itself without a C compiler.

    Notes
    -----
    The shared library is kept in a directory of the user's own (mode 0700) in the system's temporary
    directory under the hash of its C source,
    so the worker processes of an atlas (and later runs) compile each batch once; written to a
    unique name and renamed into place, so concurrent workers never load a half-written file.
    Without a C compiler the CasADi virtual machine runs ``F`` (slower, same numbers).
    """
    import hashlib
    import os
    import shutil
    import subprocess
    import tempfile

    import casadi as ca

    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return F
    ins = F.mx_in()
    G = ca.Function(name, ins, F.call(ins), F.name_in(), F.name_out())
    work = tempfile.mkdtemp(prefix="cpgdesign_cg_")
    try:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(G)
        cg.generate(work + os.sep)
        src = os.path.join(work, f"{name}.c")
        with open(src, "rb") as fh:
            digest = hashlib.sha256(fh.read() + cc.encode()).hexdigest()[:16]
        lib = os.path.join(user_cache_dir(f"cpgdesign-casadi-{ca.__version__}"), f"{name}-{digest}.so")
        if not os.path.exists(lib):
            part = os.path.join(work, f"{name}.so")
            subprocess.run([cc, "-O3", "-fPIC", "-shared", src, "-o", part, "-lm"], check=True, capture_output=True)
            tmp = f"{lib}.{os.getpid()}.part"
            shutil.copyfile(part, tmp)
            os.replace(tmp, lib)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return ca.external(name, lib)


#: Above this many virtual-machine instructions (points x instructions, about 0.1 s) a mapped function is
#: compiled (:func:`batched`: 0.3 s once per function and machine, the same numbers).
COMPILE_WORK = 2e7


def batched(f, points: int, name: str):
    """``f`` to be mapped over ``points`` points: :func:`compiled` above :data:`COMPILE_WORK` instructions in all
    (the co-simulated plant's steps, the human's feedforward over a run), else ``f`` itself."""
    return compiled(f, name) if points * f.n_instructions() > COMPILE_WORK else f


def derived(cache: dict, fun, n: int, build, size: int = 32):
    """``build(fun, n)`` (a ``map`` or ``mapaccum`` of a CasADi Function, say), kept in ``cache`` for the last ``size``
    pairs ``(fun, n)``: building such a Function can cost more than evaluating it.

    ``cache`` holds ``fun`` itself beside the result, so the key's ``id(fun)`` cannot be another Function's.
    """
    key = (id(fun), n)
    hit = cache.get(key)
    if hit is None or hit[0] is not fun:
        if len(cache) >= size:
            cache.pop(next(iter(cache)))
        hit = cache[key] = (fun, build(fun, n))
    return hit[1]


def mapped(f, N: int, *args) -> list:
    """``f.map(N)(*args)`` as NumPy arrays ``(N, rows)`` (the transposes of CasADi's ``(rows, N)`` results).

    The inputs are CasADi-shaped ``(rows, N)`` arrays (or ``(rows, 1)``: the same value at every point); the
    map is evaluated through ``Function.buffer`` straight into NumPy's memory (the same evaluation, without a
    ``DM`` converted element by element: 1 s of a 660 000-point feedforward), or called as usual when an
    input or output is sparse.
    """
    M = f.map(N)
    dense = all(M.sparsity_in(i).is_dense() for i in range(M.n_in())) and all(
        M.sparsity_out(i).is_dense() for i in range(M.n_out()))
    if not dense:
        return [np.asarray(o, dtype=float).T for o in M.call([np.asarray(a, dtype=float) for a in args])]
    ins = [np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float).reshape(M.size1_in(i), -1),
                                                (M.size1_in(i), N)).T) for i, a in enumerate(args)]
    outs = [np.zeros((N, M.size1_out(i))) for i in range(M.n_out())]
    buf, run = M.buffer()
    for i, a in enumerate(ins):
        buf.set_arg(i, memoryview(a))
    for i, a in enumerate(outs):
        buf.set_res(i, memoryview(a))
    run()
    return outs

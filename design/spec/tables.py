"""The parsers of the spec's tables: ``[plant]``, ``[target]``, ``[human]``, ``[rio]``,
``[uncertainty]``, ``[aho]``, ``[input]``, ``[simulation]`` and ``[[plant_schedule]]``.

Each takes the table as TOML gave it and returns its object of
:mod:`cpgdesign.design.spec.objects`, every key checked with the value checks of
:mod:`cpgdesign.design.spec.values`; :func:`~cpgdesign.design.spec.parse.parse_spec` calls
them in the order of docs/spec.md.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from cpgdesign.design.spec.objects import (UNCERTAIN_NAMES, AHOParams, Human, InputSignal, Plant, RIOParams,
                                           ScheduleEntry, Simulation, Target, Uncertainty)
from cpgdesign.design.spec.ranges import _in_range
from cpgdesign.design.spec.values import (_check_sign, _Ctx, _definite, _fmt, _get, _keys, _matrix, _number,
                                          _symmetric, _vector)

__all__ = ["MAX_SUBJECTS", "MAX_BOX_POINTS"]

#: Most subjects of an ``[uncertainty]`` table; most grid points of its box (``n`` to the number of boxed names).
MAX_SUBJECTS = 1000
MAX_BOX_POINTS = 250_000


def _parse_mdk(ctx: _Ctx, where: str, table: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    scalar = {"m", "d", "k"} & set(table)
    matrix = {"M", "D", "K"} & set(table)
    if scalar and matrix:
        raise ctx.fail(where, "give either m, d, k (1 DOF) or M, D, K (n DOF), not both")
    if matrix or not scalar:
        for key in ("M", "D", "K"):
            if key not in table:
                if not matrix:
                    raise ctx.fail(f"{where}.m", "missing (give m, d, k or M, D, K)")
                raise ctx.fail(f"{where}.{key}", "missing (an n-DOF plant needs M, D and K)")
        M = _matrix(ctx, f"{where}.M", table["M"])
        D = _matrix(ctx, f"{where}.D", table["D"])
        K = _matrix(ctx, f"{where}.K", table["K"])
        n = M.shape[0]
        for key, mat in (("D", D), ("K", K)):
            if mat.shape != (n, n):
                raise ctx.fail(f"{where}.{key}", f"must be {n} x {n} like M (got {mat.shape[0]} x {mat.shape[1]})")
        for key, mat in (("M", M), ("D", D), ("K", K)):
            _symmetric(ctx, f"{where}.{key}", mat)
        _definite(ctx, f"{where}.M", M, strict=True)
        _definite(ctx, f"{where}.D", D, strict=False)
        _definite(ctx, f"{where}.K", K, strict=False)
        return M, D, K
    m = _get(ctx, where, table, "m", ">0")
    d = _get(ctx, where, table, "d", ">=0")
    k = _get(ctx, where, table, "k", ">=0")
    return np.array([[m]]), np.array([[d]]), np.array([[k]])


def _parse_plant(ctx: _Ctx, table: Mapping[str, Any]) -> Plant:
    _keys(ctx, "[plant]", table, {"m", "d", "k", "M", "D", "K", "mode_shape"})
    M, D, K = _parse_mdk(ctx, "[plant]", table)
    shape = None
    if "mode_shape" in table:
        shape = _vector(ctx, "[plant].mode_shape", table["mode_shape"], M.shape[0])
        if not np.any(shape != 0):
            raise ctx.fail("[plant].mode_shape", "must not be the zero vector")
    return Plant(M=M, D=D, K=K, mode_shape=shape)


def _parse_target(ctx: _Ctx, table: Mapping[str, Any], n: int | None) -> Target:
    _keys(ctx, "[target]", table, {"amplitude", "omega", "phase"})
    if "amplitude" not in table:
        raise ctx.fail("[target].amplitude", "missing")
    amp = _vector(ctx, "[target].amplitude", table["amplitude"])
    if n is not None and n > 1:
        if isinstance(table["amplitude"], list) and amp.size != n:
            raise ctx.fail("[target].amplitude", f"must have {n} entries for this {n}-DOF plant (got {amp.size}); "
                                                 "a number, not an array, applies to every coordinate")
        if amp.size == 1:
            ctx.note("[target].amplitude", f"the number {amp[0]:g} applies to each of the {n} coordinates")
            amp = np.full(n, amp[0])
    elif n is not None and amp.size != n:
        raise ctx.fail("[target].amplitude", f"must have 1 entry for this 1-DOF plant (got {amp.size})")
    if np.all(amp == 0):
        raise ctx.fail("[target].amplitude", "must not be zero")
    if np.any(amp < 0):
        raise ctx.fail("[target].amplitude", "must be >= 0 (put the sign into phase)")
    omega = _get(ctx, "[target]", table, "omega", ">0")
    phase = _vector(ctx, "[target].phase", table.get("phase", 0.0))
    if amp.size > 1 and phase.size != amp.size:
        if isinstance(table.get("phase"), list):
            raise ctx.fail("[target].phase", f"must have {amp.size} entries like amplitude (got {phase.size}); "
                                             "a number, not an array, applies to every entry")
        if "phase" in table:
            ctx.note("[target].phase", f"the number {phase[0]:g} applies to each of the {amp.size} coordinates")
        phase = np.full(amp.size, phase[0])
    if phase.size != amp.size:
        raise ctx.fail("[target].phase", f"must have {amp.size} entries like amplitude (got {phase.size})")
    return Target(amplitude=amp, omega=omega, phase=phase)


def _parse_human(ctx: _Ctx, table: Mapping[str, Any]) -> Human:
    _keys(ctx, "[human]", table, {"alpha", "beta"})
    return Human(alpha=_get(ctx, "[human]", table, "alpha"), beta=_get(ctx, "[human]", table, "beta"))


def _rio_value(ctx: _Ctx, table: Mapping[str, Any], key: str, rule: str, n: int | None,
               omega_d: float | None, optional: bool) -> float | np.ndarray | None:
    """A [rio] value: a number, or (n-DOF plant) an array of n per-mode numbers; each entry checked."""
    where = f"[rio].{key}"
    if key not in table:
        if optional:
            return None
        raise ctx.fail(where, "missing")
    raw = table[key]
    if isinstance(raw, list):
        if n is None:
            raise ctx.fail(where, "an array of per-mode values needs a [plant] table (M, D, K)")
        arr = _vector(ctx, where, raw, n)
        vals = [_check_sign(ctx, f"{where}[{i}]", float(x), rule) for i, x in enumerate(arr)]
        names = [f"{where}[{i}]" for i in range(n)]
    else:
        vals = [_check_sign(ctx, where, _number(ctx, where, raw), rule)]
        names = [where]
        if n is not None and n > 1:
            ctx.note(where, f"the number {vals[0]:g} applies to each of the {n} modes")
    if key == "varpi" and omega_d is not None:
        for name, v in zip(names, vals):
            if math.isclose(v, omega_d, rel_tol=1e-9, abs_tol=0.0):
                raise ctx.fail(name, f"must differ from [target].omega = {omega_d:g} "
                                     "(g in (11a) is singular at varpi = omega_d)")
    if not isinstance(raw, list) or n == 1:
        return vals[0]
    return np.array(vals)


def _parse_rio(ctx: _Ctx, table: Mapping[str, Any], omega_d: float | None, n: int | None = None) -> RIOParams:
    _keys(ctx, "[rio]", table, {"delta", "varpi", "mu", "h", "floquet_margin"})
    margin = None
    if "floquet_margin" in table:
        margin = _number(ctx, "[rio].floquet_margin", table["floquet_margin"])
        if not 0 <= margin < 1:
            raise ctx.fail("[rio].floquet_margin", f"must be in [0, 1) (got {_fmt(margin)})")
    return RIOParams(
        delta=_rio_value(ctx, table, "delta", ">0", n, omega_d, optional=True),
        varpi=_rio_value(ctx, table, "varpi", ">0", n, omega_d, optional=True),
        mu=_rio_value(ctx, table, "mu", ">1", n, omega_d, optional=True),
        h=_rio_value(ctx, table, "h", "!=0", n, omega_d, optional=True),
        floquet_margin=margin,
    )


_UNCERTAINTY_KEYS = set(UNCERTAIN_NAMES) | {"subjects", "delta", "varpi", "min_human_power", "max_floquet", "n"}


def _positive_name(name: str) -> bool:
    return name in ("m", "omega")


def _parse_uncertainty(ctx: _Ctx, table: Mapping[str, Any], plant: Plant | None, target: Target | None,
                       rio: RIOParams | None) -> Uncertainty:
    """``[uncertainty]``: a box and/or subjects, and the robust design's search (docs/spec.md)."""
    where = "[uncertainty]"
    _keys(ctx, where, table, _UNCERTAINTY_KEYS)
    if rio is None or plant is None or target is None or plant.n != 1:
        raise ctx.fail(where, "the robust design is for a 1-DOF RIO: it needs [rio], [target] and a 1-DOF [plant] "
                              "(m, d, k)")
    box = _uncertainty_box(ctx, where, table)
    subjects = _uncertainty_subjects(ctx, where, table["subjects"]) if "subjects" in table else []
    if not box and not subjects:
        raise ctx.fail(where, f"give a box (any of {', '.join(UNCERTAIN_NAMES)} as [LO, HI]) or subjects")
    delta = _uncertainty_delta(ctx, where, table["delta"], plant, target) if "delta" in table else None
    varpi = _uncertainty_varpi(ctx, where, table["varpi"], target) if "varpi" in table else None
    power, max_floquet = _uncertainty_bounds(ctx, where, table)
    n = _uncertainty_points(ctx, where, table, box)
    return Uncertainty(box=box, subjects=tuple(subjects), delta=delta, varpi=varpi, min_human_power=power,
                       max_floquet=max_floquet, n=n)


def _uncertainty_box(ctx: _Ctx, where: str, table: Mapping[str, Any]) -> dict:
    """The box: each of :data:`UNCERTAIN_NAMES` the table gives as an interval ``[LO, HI]``."""
    box = {}
    for name in UNCERTAIN_NAMES:
        if name not in table:
            continue
        key = f"{where}.{name}"
        raw = table[name]
        if not isinstance(raw, list) or len(raw) != 2:
            raise ctx.fail(key, f"must be an interval [LO, HI] (got {_fmt(raw)})")
        lo, hi = (_number(ctx, f"{key}[{i}]", v) for i, v in enumerate(raw))
        if not lo < hi:
            raise ctx.fail(key, f"LO must be below HI (got [{lo:g}, {hi:g}]; a single value is a subject)")
        if _positive_name(name) and lo <= 0:
            raise ctx.fail(f"{key}[0]", f"must be > 0 (got {lo:g})")
        box[name] = (lo, hi)
    return box


def _uncertainty_subjects(ctx: _Ctx, where: str, raw: Any) -> list[dict]:
    """The listed subjects, ``{"name": str, "point": {name: value}}`` each, names unique."""
    if not isinstance(raw, list) or not raw or not all(isinstance(r, dict) for r in raw):
        raise ctx.fail(f"{where}.subjects", "must be a non-empty array of tables such as "
                                           "{ name = \"S1\", alpha = 4.0, beta = -2.0 }")
    if len(raw) > MAX_SUBJECTS:
        raise ctx.fail(f"{where}.subjects", f"at most {MAX_SUBJECTS} subjects (got {len(raw)})")
    subjects = []
    names = set()
    for i, row in enumerate(raw):
        key = f"{where}.subjects[{i}]"
        _keys(ctx, key, row, set(UNCERTAIN_NAMES) | {"name"})
        name = row.get("name", f"subject {i + 1}")
        if not isinstance(name, str) or not name.strip() or len(name) > 64:
            raise ctx.fail(f"{key}.name", f"must be a non-empty string of at most 64 characters (got {_fmt(name)})")
        if name in names:
            raise ctx.fail(f"{key}.name", f"{name!r} is given twice")
        names.add(name)
        point = {}
        for p in UNCERTAIN_NAMES:
            if p in row:
                point[p] = _check_sign(ctx, f"{key}.{p}", _number(ctx, f"{key}.{p}", row[p]),
                                       ">0" if _positive_name(p) else None)
        if not point:
            raise ctx.fail(key, f"give at least one of {', '.join(UNCERTAIN_NAMES)}")
        subjects.append({"name": name, "point": point})
    return subjects


def _uncertainty_delta(ctx: _Ctx, where: str, raw: Any, plant: Plant, target: Target) -> tuple[float, float]:
    """The searched range ``[LO, HI]`` of ``delta``, each end in the range of ``delta/(m omega)``."""
    if not isinstance(raw, list) or len(raw) != 2:
        raise ctx.fail(f"{where}.delta", f"must be the searched range [LO, HI] (got {_fmt(raw)})")
    lo, hi = (_check_sign(ctx, f"{where}.delta[{i}]", _number(ctx, f"{where}.delta[{i}]", v), ">0")
              for i, v in enumerate(raw))
    if not lo < hi:
        raise ctx.fail(f"{where}.delta", f"LO must be below HI (got [{lo:g}, {hi:g}])")
    for i, v in enumerate((lo, hi)):
        _in_range(ctx, f"{where}.delta[{i}]", "delta/(m omega)", v / (plant.m * target.omega),
                  "omega = [target].omega, m = [plant] mass")
    return (lo, hi)


def _uncertainty_varpi(ctx: _Ctx, where: str, raw: Any, target: Target) -> tuple[float, ...]:
    """The candidate ``varpi`` (at most 16, each away from ``omega_d`` and in range), duplicates dropped."""
    vals = _vector(ctx, f"{where}.varpi", raw)
    if vals.size > 16:
        raise ctx.fail(f"{where}.varpi", f"at most 16 candidates (got {vals.size})")
    for i, v in enumerate(vals):
        _check_sign(ctx, f"{where}.varpi[{i}]", float(v), ">0")
        if math.isclose(float(v), target.omega, rel_tol=1e-9, abs_tol=0.0):
            raise ctx.fail(f"{where}.varpi[{i}]", f"must differ from [target].omega = {target.omega:g} "
                                                   "(g in (11a) is singular at varpi = omega_d)")
        _in_range(ctx, f"{where}.varpi[{i}]", "varpi/omega", float(v) / target.omega,
                  "omega = [target].omega")
    return tuple(dict.fromkeys(float(v) for v in vals))


def _uncertainty_bounds(ctx: _Ctx, where: str, table: Mapping[str, Any]) -> tuple[float | None, float | None]:
    """``min_human_power`` (below 1) and ``max_floquet`` (in ``(0, 1]``), each None when not given."""
    power = None
    if "min_human_power" in table:
        power = _number(ctx, f"{where}.min_human_power", table["min_human_power"])
        if not power < 1:
            raise ctx.fail(f"{where}.min_human_power", f"must be < 1, a ratio of the human's mean power with the "
                                                        f"RIO to without it (got {power:g}; 0: no over-compensation)")
    max_floquet = None
    if "max_floquet" in table:
        max_floquet = _number(ctx, f"{where}.max_floquet", table["max_floquet"])
        if not 0 < max_floquet <= 1:
            raise ctx.fail(f"{where}.max_floquet", f"must be in (0, 1], the largest floquet_max allowed over the set "
                                                    f"(got {max_floquet:g})")
    return power, max_floquet


def _uncertainty_points(ctx: _Ctx, where: str, table: Mapping[str, Any], box: dict) -> int:
    """``n``, the grid points per boxed parameter, with at most :data:`MAX_BOX_POINTS` in all."""
    n = table.get("n", 9)
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= 51:
        raise ctx.fail(f"{where}.n", f"must be an integer in 2..51 (got {_fmt(n)})")
    if box and n ** len(box) > MAX_BOX_POINTS:
        raise ctx.fail(f"{where}.n", f"{n}^{len(box)} grid points exceed {MAX_BOX_POINTS}; give a smaller n")
    return n


_AHO_MODES = ("oscillator", "entrainment")


def _parse_aho(ctx: _Ctx, table: Mapping[str, Any]) -> AHOParams:
    _keys(ctx, "[aho]", table, {"mode", "amplitude", "mu", "gamma", "eta", "kappa", "zeta"})
    mode = table.get("mode", "entrainment")
    if not isinstance(mode, str) or mode not in _AHO_MODES:
        raise ctx.fail("[aho].mode", f"must be one of {', '.join(repr(m) for m in _AHO_MODES)} (got {_fmt(mode)})")
    return AHOParams(
        mode=mode,
        amplitude=_get(ctx, "[aho]", table, "amplitude", ">0", default=1.0),
        mu=_get(ctx, "[aho]", table, "mu", ">=0", default=None),
        gamma=_get(ctx, "[aho]", table, "gamma", ">0", default=None),
        eta=_get(ctx, "[aho]", table, "eta", ">0", default=None),
        kappa=_get(ctx, "[aho]", table, "kappa", ">0", default=None),
        zeta=_get(ctx, "[aho]", table, "zeta", ">0", default=None),
    )


def _parse_input(ctx: _Ctx, table: Mapping[str, Any]) -> InputSignal:
    _keys(ctx, "[input]", table, {"amplitude", "omega", "phase"})
    return InputSignal(
        amplitude=_get(ctx, "[input]", table, "amplitude", ">0"),
        omega=_get(ctx, "[input]", table, "omega", ">0"),
        phase=_get(ctx, "[input]", table, "phase", default=0.0),
    )


def _parse_simulation(ctx: _Ctx, table: Mapping[str, Any]) -> Simulation:
    _keys(ctx, "[simulation]", table, {"t_end", "z0", "zdot0", "x0", "y0"})
    t_end = _get(ctx, "[simulation]", table, "t_end", ">0")
    arrays = {}
    for key in ("z0", "zdot0", "x0", "y0"):
        arrays[key] = _vector(ctx, f"[simulation].{key}", table[key]) if key in table else None
    if arrays["x0"] is not None and arrays["x0"].size != 2:
        raise ctx.fail("[simulation].x0", f"must have 2 entries (x1, x2) (got {arrays['x0'].size})")
    return Simulation(t_end=t_end, **arrays)


def _parse_schedule(ctx: _Ctx, value: Any, n: int | None) -> tuple[ScheduleEntry, ...]:
    if not isinstance(value, list) or not all(isinstance(e, dict) for e in value):
        raise ctx.fail("[[plant_schedule]]", "must be an array of tables ([[plant_schedule]] entries)")
    out = []
    last = -math.inf
    for i, entry in enumerate(value):
        where = f"[[plant_schedule]][{i}]"
        _keys(ctx, where, entry, {"t", "m", "d", "k", "M", "D", "K"})
        t = _get(ctx, where, entry, "t", ">=0")
        if t <= last:
            raise ctx.fail(f"{where}.t", f"must increase from entry to entry (got {t:g} after {last:g})")
        last = t
        M, D, K = _parse_mdk(ctx, where, entry)
        if n is not None and M.shape[0] != n:
            raise ctx.fail(where, f"must have {n} DOF like [plant] (got {M.shape[0]})")
        out.append(ScheduleEntry(t=t, M=M, D=D, K=K))
    return tuple(out)


"""Spec files: load and validate the TOML spec of docs/spec.md.

A spec is the single upstream object every later stage receives.  Loading
checks every field once (type, finiteness, sign, shape, symmetry, definiteness)
and raises :class:`~cpgdesign.design.errors.SpecError` with a one-line message
that names the file and the field.  Which tables a command needs is checked by
that command with :meth:`Spec.require`.

This module holds the entry points (:func:`load_spec`, :func:`parse_spec`) and the name rule
(:func:`name_problem`).  The pieces live in

* :mod:`cpgdesign.design.spec.objects`: :class:`Spec` and the objects of its tables;
* :mod:`cpgdesign.design.spec.values`: the checks of single values;
* :mod:`cpgdesign.design.spec.tables`: the parsers of the tables;
* :mod:`cpgdesign.design.spec.ranges`: the numeric ranges (:data:`RANGES`).

All their public names are importable from here as well.

Examples
--------
>>> spec = load_spec("design/spec/examples/physical_load.toml")   # doctest: +SKIP
>>> spec.plant.m, spec.rio.delta                              # doctest: +SKIP
(1.18, 25.0)
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any, Mapping

from cpgdesign.design.errors import SpecError
from cpgdesign.design.spec.objects import (UNCERTAIN_NAMES, AHOParams, Human, InputSignal, Plant, RIOParams,
                                           ScheduleEntry, Simulation, Spec, Target, Uncertainty)
from cpgdesign.design.spec.ranges import RANGES, _aho_ranges, _rio_ranges
from cpgdesign.design.spec.tables import (MAX_BOX_POINTS, MAX_SUBJECTS, _parse_aho, _parse_human, _parse_input, _parse_plant, _parse_rio,
                                          _parse_schedule, _parse_simulation, _parse_target, _parse_uncertainty)
from cpgdesign.design.spec.values import MAX_MAGNITUDE, MIN_MAGNITUDE, _Ctx, _fmt, _table

__all__ = [
    "Uncertainty",
    "UNCERTAIN_NAMES",
    "Plant",
    "Target",
    "Human",
    "RIOParams",
    "AHOParams",
    "InputSignal",
    "Simulation",
    "ScheduleEntry",
    "Spec",
    "load_spec",
    "parse_spec",
    "NAME_PATTERN",
    "C_KEYWORDS",
    "C_HEADER_NAMES",
    "name_problem",
    "MAX_MAGNITUDE",
    "MIN_MAGNITUDE",
    "MAX_DEPTH",
    "RANGES",
    "MAX_SUBJECTS",
    "MAX_BOX_POINTS",
]

#: A spec name becomes a C identifier prefix: nothing else is accepted.
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_]{0,31}")

# C99 keywords (and a few reserved words of common toolchains): ``name`` is
# used bare in generated comments and as a prefix, never alone as an
# identifier, but a keyword name would still be a trap for users' own code.
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while asm".split()
)

#: Standard C headers (C99 and the POSIX ones a target toolchain ships): the generated
#: files are ``<name>.h`` / ``<name>.c``, so a name like ``math`` would hide ``<math.h>``.
C_HEADER_NAMES = frozenset(
    "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdalign "
    "stdarg stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath threads time uchar "
    "wchar wctype unistd fcntl errno pthread sched semaphore strings alloca malloc memory".split()
)


def name_problem(name) -> str | None:
    """Why ``name`` cannot be a design name (it becomes a C prefix and the file names), or None.

    The one rule every place a name enters C applies (the spec parser, codegen's check of
    design.json).
    """
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        return f"must match [a-z][a-z0-9_]{{0,31}} (it becomes a C prefix; got {_fmt(name)})"
    if name in C_KEYWORDS:
        return f"must not be a C keyword (got {name!r})"
    if name in C_HEADER_NAMES:
        return f"must not be the name of a standard C header (<{name}.h> would be hidden; got {name!r})"
    return None


#: Deepest nesting of tables and arrays in a spec (a matrix in a table is 3 deep).
MAX_DEPTH = 16


def _depth_path(data: Any, limit: int) -> list | None:
    """Path to the first value nested deeper than ``limit`` tables and arrays (iteratively), or None."""
    stack = [(data, [])]
    while stack:
        value, path = stack.pop()
        if isinstance(value, (dict, list)):
            if len(path) >= limit:
                return path
            items = value.items() if isinstance(value, dict) else enumerate(value)
            stack.extend((v, [*path, k]) for k, v in items)
    return None


def _key_path(data: Mapping[str, Any], path: list) -> str:
    """``[plant].M[0][1]`` (or ``name[0]`` for a top-level key that is not a table) for a value path."""
    if not path:
        return "(top level)"
    head = f"[{path[0]}]" if isinstance(data.get(path[0]), dict) else str(path[0])
    return head + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path[1:])


# --------------------------------------------------------------------------- entry points

_TOP_KEYS = {"name", "plant", "target", "human", "rio", "aho", "input", "simulation", "plant_schedule", "rig",
             "uncertainty"}

#: Top-level tables the design commands accept and leave to another command (``[rig]``: ``verify --rig``,
#: which checks it).
_PASS_THROUGH = {"rig"}


def parse_spec(data: Mapping[str, Any], source: str = "<spec>", path: Path | None = None) -> Spec:
    """Validate a parsed TOML document and build a :class:`Spec`.

    Parameters
    ----------
    data : mapping
        The document as returned by :func:`tomllib.loads`.
    source : str
        Name used in error messages (the file name).
    path : Path, optional
        File the document came from.

    Raises
    ------
    SpecError
        One line naming the file and the field.
    """
    ctx = _Ctx(source)
    deep = _depth_path(data, MAX_DEPTH)
    if deep is not None:
        raise ctx.fail(_key_path(data, deep[:3]), f"arrays or tables nested more than {MAX_DEPTH} deep")
    for key in data:
        if key not in _TOP_KEYS:
            raise ctx.fail(key, f"unknown top-level key (allowed: {', '.join(sorted(_TOP_KEYS))})")
        if key in _PASS_THROUGH and not isinstance(data[key], Mapping):
            raise ctx.fail(key, "must be a table (read by cpgdesign verify --rig)")
    if "name" not in data:
        raise ctx.fail("name", "missing (a C identifier, e.g. name = \"my_arm\")")
    name = data["name"]
    problem = name_problem(name)
    if problem is not None:
        raise ctx.fail("name", problem)

    plant_t = _table(ctx, data, "plant")
    plant = _parse_plant(ctx, plant_t) if plant_t is not None else None
    n = plant.n if plant is not None else None
    target_t = _table(ctx, data, "target")
    target = _parse_target(ctx, target_t, n) if target_t is not None else None
    human_t = _table(ctx, data, "human")
    human = _parse_human(ctx, human_t) if human_t is not None else None
    rio_t = _table(ctx, data, "rio")
    rio = _parse_rio(ctx, rio_t, target.omega if target is not None else None, n) if rio_t is not None else None
    aho_t = _table(ctx, data, "aho")
    aho = _parse_aho(ctx, aho_t) if aho_t is not None else None
    if rio is None and aho is None and plant is not None and target is not None and (human is not None
                                                                                        or plant.n > 1):
        rio = RIOParams()  # a RIO spec with every [rio] value left to the toolkit (design/rio/choose.py)
    input_t = _table(ctx, data, "input")
    inp = _parse_input(ctx, input_t) if input_t is not None else None
    sim_t = _table(ctx, data, "simulation")
    sim = _parse_simulation(ctx, sim_t) if sim_t is not None else None
    schedule = _parse_schedule(ctx, data["plant_schedule"], n) if "plant_schedule" in data else ()
    if schedule and plant is None:
        raise ctx.fail("[[plant_schedule]]", "needs a [plant] table to start from")
    if rio is not None and plant is not None and target is not None:
        _rio_ranges(ctx, plant, target, human, rio)
    if aho is not None:
        _aho_ranges(ctx, aho, plant, inp, sim, schedule)
    unc_t = _table(ctx, data, "uncertainty")
    unc = _parse_uncertainty(ctx, unc_t, plant, target, rio) if unc_t is not None else None
    return Spec(name=name, path=path, plant=plant, target=target, human=human, rio=rio, aho=aho,
                input=inp, simulation=sim, plant_schedule=schedule, uncertainty=unc, notes=tuple(ctx.notes),
                label=source)


def load_spec(path: str | Path) -> Spec:
    """Read and validate a TOML spec file.

    Parameters
    ----------
    path : str or Path
        The spec file.

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        If the file does not exist, is not TOML, or any field is invalid.
    """
    p = Path(path)
    if not p.exists():
        raise SpecError(f"{p}: no such file")
    if not p.is_file():
        raise SpecError(f"{p}: not a file")
    try:
        raw = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError(f"{p}: not a TOML file (not UTF-8 text)") from None
    except OSError as exc:
        raise SpecError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(raw)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{p}: not a TOML file ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise SpecError(f"{p}: {_toml_locate(raw, 'deep')}: arrays or tables nested more than {MAX_DEPTH} deep "
                        "(not a spec)") from None
    except ValueError as exc:  # an integer beyond Python's digit limit (sys.get_int_max_str_digits)
        raise SpecError(f"{p}: {_toml_locate(raw, 'digits')}: must be finite (an integer of thousands of "
                        f"digits; {str(exc).split(':')[0]})") from None
    return parse_spec(data, source=str(p), path=p)


_TOML_KEY = re.compile(r"\s*([A-Za-z0-9_.\-\"']+)\s*=")
_TOML_HEADER = re.compile(r"\s*\[\[?\s*([A-Za-z0-9_.\-\"']+)\s*\]\]?")


def _toml_locate(raw: str, what: str) -> str:
    """Where a TOML text has arrays nested deeper than :data:`MAX_DEPTH` (``what = "deep"``) or a huge
    integer (``"digits"``): ``line N, [table].key`` as far as a plain scan of the text can tell."""
    table, key, depth = "", "", 0
    for lineno, line in enumerate(raw.splitlines(), start=1):
        if depth == 0:
            head = _TOML_HEADER.match(line)
            if head and "=" not in line.split("]")[0]:
                table, key = head.group(1), ""
                continue
            k = _TOML_KEY.match(line)
            if k:
                key = k.group(1)
        quote = None
        for ch in line:
            if quote:
                quote = None if ch == quote else quote
            elif ch in "\"'":
                quote = ch
            elif ch == "#":
                break
            elif ch in "[{":
                depth += 1
            elif ch in "]}":
                depth = max(0, depth - 1)
            if what == "deep" and depth > MAX_DEPTH:
                return _toml_where(lineno, table, key)
        if what == "digits" and re.search(r"[0-9_]{1000}", line.split("#")[0]):
            return _toml_where(lineno, table, key)
    return "(somewhere)"


def _toml_where(lineno: int, table: str, key: str) -> str:
    table, key = table.strip("\"'"), key.strip("\"'")
    name = (f"[{table}]." if table else "") + key if key else (f"[{table}]" if table else "")
    return f"line {lineno}" + (f", {name}" if name else "")
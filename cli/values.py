"""The option values of the command line: the text of an option to the value the design layer takes.

Every parser here raises a one-line :class:`~cpgdesign.design.errors.SpecError` naming its option
(``--h``, ``--box``, ``--fix``, ...), the command's bad input (exit 2). The handlers of
:mod:`cpgdesign.cli.handlers` call them before anything is computed, and hand the parsed values
to the design layer (``parse_dt`` and ``parse_float_list`` are argparse ``type`` functions of
``codegen``'s options, :mod:`cpgdesign.cli.table`).
"""

from __future__ import annotations

import argparse
import math
from typing import Sequence

from cpgdesign.design.errors import SpecError

__all__ = ["REGION_N_MAX", "GRID_N_MAX", "GRID_H_MAX", "SWEEP_N_MAX", "parse_h_range", "parse_h_list", "parse_axis",
           "parse_box", "parse_subjects", "parse_assignments", "parse_dt", "parse_float_list"]

#: Largest ``region --n``: N x N points in each of the ten zeta slices (301: about 15 s and 0.6 GB).
REGION_N_MAX = 301
#: Largest ``rio grid --n``: N x N Floquet design points per h slice (100: about 2 minutes on two cores).
GRID_N_MAX = 100
#: Most ``rio grid --h`` slices.
GRID_H_MAX = 10
#: Largest N of ``rio sweep --h START:STOP:N`` (one orbit each: 10000 take about 2 minutes on two cores).
SWEEP_N_MAX = 10000


def _numbers_and_count(text: str, flag: str, first: str, second: str) -> tuple[float, float, int]:
    """``A:B:N`` -> ``(float(A), float(B), int(N))``; the messages name ``flag`` and the parts (``START:STOP``)."""
    parts = str(text).split(":")
    if len(parts) != 3:
        raise SpecError(f"{flag}: expected {first}:{second}:N (got {text!r})")
    try:
        return float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise SpecError(f"{flag}: expected numbers {first}:{second} and an integer N (got {text!r})") from None


def parse_h_range(text: str) -> tuple[float, float, int]:
    """Parse ``--h START:STOP:N`` (N >= 2 points, both ends included, no point at h = 0) of ``rio sweep``.

    Parameters
    ----------
    text : str
        ``START:STOP:N`` as given after ``--h``.

    Returns
    -------
    tuple of (float, float, int)
        ``(start, stop, n)``: ``numpy.linspace(start, stop, n)`` is the grid.

    Raises
    ------
    SpecError
        One line naming ``--h``.
    """
    start, stop, n = _numbers_and_count(text, "--h", "START", "STOP")
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise SpecError(f"--h: START and STOP must be finite (got {text!r})")
    if not 2 <= n <= SWEEP_N_MAX:
        raise SpecError(f"--h: N must be >= 2 and <= {SWEEP_N_MAX} (got {n})")
    if start == stop:
        raise SpecError(f"--h: START and STOP must differ (got {text!r})")
    import numpy as np

    if np.any(np.linspace(start, stop, n) == 0.0):
        raise SpecError(f"--h: the grid {text} contains h = 0, where g of (11a) is singular")
    return start, stop, n


def parse_h_list(text: str) -> list[float]:
    """Parse ``--h H1,H2,...`` (nonzero finite numbers, at most :data:`GRID_H_MAX`) of ``rio grid``.

    Parameters
    ----------
    text : str
        ``H1,H2,...`` as given after ``--h`` (empty entries are skipped).

    Returns
    -------
    list of float
        The slices, in the order given.

    Raises
    ------
    SpecError
        One line naming ``--h``.
    """
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SpecError(f"--h: expected comma-separated numbers (got {text!r})") from None
    if not values or any(not math.isfinite(v) or v == 0 for v in values):
        raise SpecError(f"--h: expected nonzero finite numbers (got {text!r})")
    if len(values) > GRID_H_MAX:
        raise SpecError(f"--h: at most {GRID_H_MAX} values (got {len(values)})")
    return values


def parse_axis(text: str, name: str, positive: bool = False, nonzero: bool = False, n_max: int = 2000) -> tuple:
    """``LO:HI:N`` of a ``rio atlas`` axis -> ``(lo, hi, n)`` (one-line SpecError naming ``--name``).

    Parameters
    ----------
    text : str
        The option's argument.
    name : str
        The axis: ``varpi``, ``r``, ``h`` or ``mu`` (the option ``--name``).
    positive : bool
        Require ``LO > 0``.
    nonzero : bool
        Refuse an axis that contains 0.
    n_max : int
        Most points.

    Returns
    -------
    tuple of (float, float, int)

    Raises
    ------
    SpecError
        One line naming ``--name``.
    """
    flag = f"--{name}"
    lo, hi, n = _numbers_and_count(text, flag, "LO", "HI")
    if not (math.isfinite(lo) and math.isfinite(hi)) or max(abs(lo), abs(hi)) > 1e6:
        raise SpecError(f"{flag}: LO and HI must be finite and within +-1e6 (got {text!r})")
    if not 1 <= n <= n_max:
        raise SpecError(f"{flag}: N must be in 1..{n_max} (got {n})")
    if n > 1 and not lo < hi:
        raise SpecError(f"{flag}: LO must be below HI (got {lo:g}:{hi:g})")
    if n == 1 and lo != hi:
        raise SpecError(f"{flag}: one point needs LO = HI (got {lo:g}:{hi:g})")
    if positive and lo <= 0:
        raise SpecError(f"{flag}: must be > 0 (got LO = {lo:g})")
    if nonzero and (lo <= 0 <= hi):
        raise SpecError(f"{flag}: must not contain 0 (g of (11a) is singular at h = 0; got {lo:g}:{hi:g})")
    return lo, hi, n


def parse_box(text: str) -> dict:
    """``alpha=LO:HI,beta=LO:HI`` -> ``{"alpha": (lo, hi), ...}`` (one-line SpecError naming ``--box``).

    Parameters
    ----------
    text : str

    Returns
    -------
    dict of str to (float, float)
        In :data:`~cpgdesign.design.rio.robust.ROBUST_NAMES` order.

    Raises
    ------
    SpecError
        One line naming ``--box``.
    """
    from cpgdesign.design.rio.robust import ROBUST_NAMES

    if not isinstance(text, str) or not text.strip():
        raise SpecError("--box: give NAME=LO:HI[,NAME=LO:HI...] with NAME in " + ", ".join(ROBUST_NAMES))
    box = {}
    for part in text.split(","):
        name, eq, rng = part.partition("=")
        name = name.strip()
        if not eq or name not in ROBUST_NAMES:
            raise SpecError(f"--box: {part.strip()!r}: expected NAME=LO:HI with NAME in {', '.join(ROBUST_NAMES)}")
        if name in box:
            raise SpecError(f"--box: {name} given twice")
        lo_s, colon, hi_s = rng.partition(":")
        try:
            lo, hi = float(lo_s), float(hi_s)
        except ValueError:
            raise SpecError(f"--box: {name}: expected LO:HI numbers (got {rng.strip()!r})") from None
        if not colon or not (math.isfinite(lo) and math.isfinite(hi)):
            raise SpecError(f"--box: {name}: expected finite LO:HI (got {rng.strip()!r})")
        if not lo < hi:
            raise SpecError(f"--box: {name}: LO must be below HI (got {lo:g}:{hi:g})")
        if max(abs(lo), abs(hi)) > 1e6:
            raise SpecError(f"--box: {name}: values beyond +-1e6 are outside the model's range (got {lo:g}:{hi:g})")
        if name in ("m", "omega") and lo <= 0:
            raise SpecError(f"--box: {name}: must be > 0 (got LO = {lo:g})")
        box[name] = (lo, hi)
    return {k: box[k] for k in ROBUST_NAMES if k in box}


def parse_subjects(text: str, label: str = "--subjects") -> list:
    """Subjects from CSV text (``rio robust --subjects``): a header with ``name`` (optional) and names of
    :data:`~cpgdesign.design.rio.robust.ROBUST_NAMES`.

    Parameters
    ----------
    text : str
        E.g. ``name,alpha,beta`` then one row per person.
    label : str
        File name for messages.

    Returns
    -------
    list of dict
        ``{"name": str, "point": {parameter: value}}`` per row (missing parameters: the design's).

    Raises
    ------
    SpecError
        One line naming the file, row and column.
    """
    import csv
    import io

    from cpgdesign.design.rio.robust import ROBUST_NAMES

    rows = list(csv.reader(io.StringIO(text.lstrip("\ufeff"))))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise SpecError(f"{label}: empty (expected a header such as name,alpha,beta and one row per subject)")
    head = [c.strip() for c in rows[0]]
    unknown = [c for c in head if c not in ROBUST_NAMES and c != "name"]
    if unknown or not any(c in ROBUST_NAMES for c in head):
        raise SpecError(f"{label}: header: columns must be name and any of {', '.join(ROBUST_NAMES)} (got "
                        f"{', '.join(repr(c) for c in unknown) or 'no parameter'})")
    if len(set(head)) != len(head):
        raise SpecError(f"{label}: header: a column is given twice")
    if len(rows) > 1001:
        raise SpecError(f"{label}: at most 1000 subjects (got {len(rows) - 1})")
    out = []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(head):
            raise SpecError(f"{label}: row {i}: {len(r)} values for {len(head)} columns")
        point, name = {}, f"subject {i - 1}"
        for c, v in zip(head, r):
            if c == "name":
                name = v.strip() or name
                continue
            try:
                x = float(v)
            except ValueError:
                raise SpecError(f"{label}: row {i}, {c}: not a number ({v.strip()!r})") from None
            if not math.isfinite(x) or abs(x) > 1e6 or (c in ("m", "omega") and x <= 0):
                raise SpecError(f"{label}: row {i}, {c}: must be finite, within +-1e6" +
                                (" and > 0" if c in ("m", "omega") else "") + f" (got {v.strip()!r})")
            point[c] = x
        out.append({"name": name, "point": point})
    return out


def parse_assignments(text: str, allowed: Sequence[str], option: str = "--fix") -> dict[str, float]:
    """Parse ``name=value[,name=value...]`` (e.g. ``--fix k_hat=0`` or ``--plant m=2,d=10,k=0``).

    Parameters
    ----------
    text : str
        The option's argument.
    allowed : sequence of str
        Names that may appear.
    option : str
        Option name used in error messages.

    Returns
    -------
    dict
        name -> float, in the order given.

    Raises
    ------
    SpecError
        One line naming the option: empty item, no ``=``, unknown or repeated name,
        value not a finite number.
    """
    out: dict[str, float] = {}
    if not text or not text.strip():
        raise SpecError(f"{option}: expected name=value[,name=value...] (got an empty string)")
    for item in text.split(","):
        item = item.strip()
        if "=" not in item:
            raise SpecError(f"{option}: expected name=value, got {item!r}")
        name, _, value = (s.strip() for s in item.partition("="))
        if name not in allowed:
            raise SpecError(f"{option}: unknown name {name!r} (allowed: {', '.join(allowed)})")
        if name in out:
            raise SpecError(f"{option}: {name} given twice")
        try:
            x = float(value)
        except ValueError:
            raise SpecError(f"{option}: {name}={value!r} is not a number") from None
        if not math.isfinite(x):
            raise SpecError(f"{option}: {name}={value} is not finite")
        out[name] = x
    return out


def parse_dt(text: str):
    """``codegen --dt 0.001`` or ``--dt auto`` (an argparse ``type``).

    Parameters
    ----------
    text : str
        Seconds, or ``auto`` in any case.

    Returns
    -------
    float or "auto"
        The sample time; :func:`cpgdesign.cli.commands.codegen.run_codegen` checks its range.

    Raises
    ------
    argparse.ArgumentTypeError
        Neither seconds nor ``auto`` (argparse's one-line usage error, exit 2).
    """
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds or auto (got {text!r})") from None


def parse_float_list(text: str):
    """``codegen --z-max 0.5`` or ``--z-max 0.5,0.7``: one value, or one per DOF / state (an argparse ``type``).

    Parameters
    ----------
    text : str
        Numbers separated by commas.

    Returns
    -------
    float or tuple of float
        One number as a float, a list as a tuple (codegen checks its length against the DOF or states).

    Raises
    ------
    argparse.ArgumentTypeError
        An entry is not a number.
    """
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or a comma-separated list (got {text!r})") from None
    return vals[0] if len(vals) == 1 else tuple(vals)

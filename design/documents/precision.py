"""The stated precision of a document's computed numbers: what a written file keeps of a float.

A float computed on one machine and the same float computed on another differ in their last bits
(BLAS kernels chosen for the CPU, summation order): a file that wrote every bit would differ from
machine to machine, and its sha256 with it. Each key of a document therefore has a *stated
precision* (:class:`Precision`), and :meth:`~cpgdesign.design.documents.base.Document.text` writes
every float at its key's precision:

* :data:`FIGURE` (the default of every key): 9 significant digits. A quantity a well-conditioned
  computation gives to about 1e-14 of itself (a Floquet multiplier's modulus, a gain) is then the
  same on every machine.
* :data:`BOUND`: 3 significant digits, for numbers made of differences of nearly equal values (an
  error bound of Richardson's, the ratio of two such differences, a spread): their own last digits
  are noise to 1e-7 of themselves and more.
* :data:`SPECTRUM`: lists of ``[re, im]`` multipliers, to 1e-11 of ``max(1, largest modulus)``
  absolute: the small multipliers of a stable loop are noise below that (1e-17 against 1e-16 on two
  machines), the large ones are kept to 11 digits.
* :func:`absolute`: a fixed absolute quantum, for defects of a computation (a Liouville defect, a
  trivial multiplier's distance from 1) that are noise when they are small and meaningful only when
  they are large.
* :data:`C_NUMBERS`: the numbers the generated C is built from (the gains, the plant, the target,
  the modal basis): written as computed, so the C has design.json's numbers bit for bit, and compared
  to :data:`FIGURE` (a gain computed on another machine may differ in its last bit).
* :data:`EXACT`: written and compared as they are.

A stated number can still fall either side of a rounding boundary on two machines (with a chance of
about the noise over the quantum); :func:`stated_differences` therefore compares two written files
to one quantum of each key's precision, and exactly wherever a key is not a float.
Hand-written: a few lines of decimal rounding (Python's ``round`` and ``%g``, both correctly
rounded) over the document's fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Precision", "FIGURE", "BOUND", "SPECTRUM", "EXACT", "absolute", "by_key", "C_NUMBERS", "FIGURE_DIGITS",
           "BOUND_DIGITS", "BOUND_RTOL", "SPECTRUM_QUANTUM", "state", "close", "record_differences"]

#: Significant digits of a computed figure (:data:`FIGURE`).
FIGURE_DIGITS = 9
#: Significant digits of an error bound, a convergence ratio or a spread (:data:`BOUND`).
BOUND_DIGITS = 3
#: Relative tolerance of a :data:`BOUND` value against its unrounded recomputation (one quantum).
BOUND_RTOL = 10.0 ** (1 - BOUND_DIGITS)
#: Absolute quantum of a multiplier list, relative to ``max(1, largest modulus)`` (:data:`SPECTRUM`).
SPECTRUM_QUANTUM = 1e-11


@dataclass(frozen=True)
class Precision:
    """How a key's floats are written.

    Attributes
    ----------
    digits : int or None
        Significant digits (``%.{digits}g``).
    decimals : int or None
        Decimal places (an absolute quantum ``10**-decimals``); with ``spectrum``, the places of
        ``max(1, largest modulus)``'s quantum.
    spectrum : bool
        The value is a list of ``[re, im]`` pairs scaled by their largest modulus.
    keys : tuple of (str, Precision)
        For a free-form object: the precision of named sub-keys (the others :data:`FIGURE`).
    compare : Precision or None
        Written as computed but compared to this precision (:data:`C_NUMBERS`).
    name : str
        How the reference docs state it.
    """

    digits: int | None = None
    decimals: int | None = None
    spectrum: bool = False
    keys: tuple = ()
    compare: "Precision | None" = None
    name: str = "exact"

    @property
    def exact(self) -> bool:
        """Written as computed."""
        return self.digits is None and self.decimals is None and not self.keys

    def of(self, sub: str) -> "Precision":
        """The precision of sub-key ``sub`` of a free-form object with :attr:`keys`."""
        return dict(self.keys).get(sub, FIGURE)


FIGURE = Precision(digits=FIGURE_DIGITS, name=f"{FIGURE_DIGITS} significant digits")
BOUND = Precision(digits=BOUND_DIGITS, name=f"{BOUND_DIGITS} significant digits (a bound or a ratio of differences)")
SPECTRUM = Precision(decimals=round(-math.log10(SPECTRUM_QUANTUM)), spectrum=True,
                     name=f"to {SPECTRUM_QUANTUM:g} of max(1, the largest modulus)")
EXACT = Precision()
C_NUMBERS = Precision(compare=FIGURE, name=f"exact (the C's own numbers; compared to {FIGURE_DIGITS} significant digits)")


def by_key(**keys: Precision) -> Precision:
    """A free-form object's precision (or each object's of a list): ``by_key(errors=BOUND)`` states ``errors`` to
    :data:`BOUND`, every other sub-key to :data:`FIGURE`."""
    names = ", ".join(f"{k}: {p.name}" for k, p in keys.items())
    return Precision(keys=tuple(keys.items()), name=f"{FIGURE.name}; {names}")


def absolute(quantum: float) -> Precision:
    """A fixed absolute quantum (a power of ten): ``absolute(1e-9)`` writes ``4.2e-11`` as ``0.0``."""
    decimals = round(-math.log10(quantum))
    if not math.isclose(10.0 ** -decimals, quantum):
        raise ValueError(f"absolute: the quantum must be a power of ten (got {quantum!r})")
    return Precision(decimals=decimals, name=f"to {quantum:g} absolute")


def _magnitude(value) -> float:
    """Largest ``abs`` of the numbers in a nested list (0 for none)."""
    if isinstance(value, list):
        return max((_magnitude(v) for v in value), default=0.0)
    if isinstance(value, float) or (isinstance(value, int) and not isinstance(value, bool)):
        return abs(float(value))
    return 0.0


def _decimals(p: Precision, value) -> int:
    """Decimal places of ``p`` for ``value`` (a spectrum's scaled by its largest modulus)."""
    if not p.spectrum:
        return p.decimals
    scale = max(1.0, _magnitude(value))
    return p.decimals - math.ceil(math.log10(scale))


def _round(x: float, p: Precision, decimals: int | None) -> float:
    if not math.isfinite(x):
        return x
    if p.digits is not None:
        return float(f"{x:.{p.digits}g}") + 0.0
    return round(x, decimals) + 0.0  # + 0.0: no negative zero


def state(value, p: Precision):
    """``value`` (plain JSON: numbers, lists, dicts) with every float at precision ``p``."""
    if p.keys:  # a free-form object, or a list of them
        if isinstance(value, list):
            return [state(v, p) for v in value]
        return {k: state(v, p.of(k)) for k, v in value.items()} if isinstance(value, dict) else state(value, FIGURE)
    if p.exact:
        return value
    decimals = _decimals(p, value) if p.decimals is not None else None

    def walk(v):
        if isinstance(v, float):
            return _round(v, p, decimals)
        if isinstance(v, list):
            return [walk(x) for x in v]
        if isinstance(v, dict):
            return {k: walk(x) for k, x in v.items()}
        return v

    return walk(value)


def _quantum(p: Precision, x: float, decimals: int | None) -> float:
    if p.digits is not None:
        return 10.0 ** (math.floor(math.log10(abs(x))) - p.digits + 1) if x != 0 else 0.0
    return 10.0 ** -decimals


def close(a, b, p: Precision) -> bool:
    """Whether two written values agree to one quantum of ``p`` (floats) and exactly otherwise."""
    if p.compare is not None:
        return close(a, b, p.compare)
    if p.keys and isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(close(x, y, p) for x, y in zip(a, b))
    if p.keys and isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(close(a[k], b[k], p.of(k)) for k in a)
    if p.keys:
        return close(a, b, FIGURE)
    if p.exact:
        return a == b and type(a) is type(b)
    decimals = _decimals(p, a) if p.decimals is not None else None

    def same(x, y) -> bool:
        if isinstance(x, list) and isinstance(y, list):
            return len(x) == len(y) and all(same(u, v) for u, v in zip(x, y))
        if isinstance(x, dict) and isinstance(y, dict):
            return x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
        if isinstance(x, float) and isinstance(y, float):
            q = max(_quantum(p, x, decimals), _quantum(p, y, decimals))
            return x == y or abs(x - y) <= 1.0001 * q
        return x == y and type(x) is type(y)

    return same(a, b)


def _record_class(tp):
    """The record class of a field's annotation (``R``, ``R | None``, ``list[R]``, ...), else None."""
    import typing

    if isinstance(tp, type) and hasattr(tp, "stated_differences"):
        return tp
    for a in typing.get_args(tp):
        found = _record_class(a) if a is not type(None) else None
        if found is not None:
            return found
    return None


def record_differences(cls, a, b, where: str = "") -> list[str]:
    """Where two written objects of the record class ``cls`` differ: each key's floats by more than one quantum
    of its stated precision (:func:`close`; a nested record by its own keys'), anything else at all."""
    from cpgdesign.design.documents.base import _short  # base imports this module

    if not (isinstance(a, dict) and isinstance(b, dict)):
        return [] if a == b else [f"{where or '/'}: {_short(a)} != {_short(b)}"]
    if a.keys() != b.keys():
        return [f"{where or '/'}: keys {sorted(set(a) ^ set(b))}"]
    fields = {cls.JSON_NAMES.get(f.name, f.name): (f, tp) for f, tp in cls._fields()}
    out = []
    for name in a:
        at = f"{where}/{name}"
        f, tp = fields.get(name, (None, None))
        sub = _record_class(tp) if tp is not None else None
        va, vb = a[name], b[name]
        if sub is not None and isinstance(va, list) and isinstance(vb, list):
            if len(va) != len(vb):
                out.append(f"{at}: length {len(va)} != {len(vb)}")
            else:
                out += [d for i, (x, y) in enumerate(zip(va, vb)) for d in record_differences(sub, x, y, f"{at}[{i}]")]
        elif sub is not None and isinstance(va, dict):
            out += record_differences(sub, va, vb, at)
        elif not close(va, vb, (f.metadata.get("precision") if f is not None else None) or cls.PRECISION):
            out.append(f"{at}: {_short(va)} != {_short(vb)}")
    return out

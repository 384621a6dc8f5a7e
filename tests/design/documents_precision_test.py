"""The stated precision of the documents' floats (design/documents/precision.py): what a written file keeps,
and that last-bit noise cannot change it except across a rounding boundary, which the comparison allows."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from cpgdesign.design.documents.precision import (BOUND, C_NUMBERS, EXACT, FIGURE, SPECTRUM, absolute, by_key,
                                                  close, state)

_FINITE = st.floats(-1e12, 1e12, allow_nan=False).filter(lambda x: x == 0 or abs(x) > 1e-300)


def test_each_precision_writes_what_it_says():
    assert state(0.1234567891234, FIGURE) == 0.123456789
    assert state(5.641208167e-09, BOUND) == 5.64e-09
    assert state(-0.0, FIGURE) == 0.0 and math.copysign(1, state(-0.0, FIGURE)) == 1  # no negative zero
    # a stable loop's multipliers: the small ones are noise below 1e-11 of the largest modulus (at least 1)
    assert state([[0.52145845594634, 0.0], [1.6e-13, 0.0], [-5.9e-17, 0.0]], SPECTRUM) == [
        [0.52145845595, 0.0], [0.0, 0.0], [0.0, 0.0]]
    # a large spectrum keeps 11 digits of its largest modulus: 2438.3878396069395 -> 7 decimals
    assert state([[2438.3878396069395, 0.0], [0.1234567890123, 0.0]], SPECTRUM) == [[2438.3878396, 0.0],
                                                                                      [0.1234568, 0.0]]
    assert state(4.2e-11, absolute(1e-9)) == 0.0 and state(3.4e-7, absolute(1e-9)) == 3.4e-07
    assert state({"errors": {"y1": 3.68876207061201e-07}, "t": 1.23456789012}, by_key(errors=BOUND)) == {
        "errors": {"y1": 3.69e-07}, "t": 1.23456789}
    assert state(1.5707963267948966, C_NUMBERS) == 1.5707963267948966 == state(1.5707963267948966, EXACT)
    assert state([1, True, "x", None], FIGURE) == [1, True, "x", None]  # only floats are stated


@given(x=_FINITE)
def test_stating_is_idempotent_and_within_half_a_quantum(x):
    for p in (FIGURE, BOUND):
        y = state(x, p)
        assert state(y, p) == y
        assert abs(y - x) <= 0.5 * 10 ** (math.floor(math.log10(abs(x))) - p.digits + 1) * (1 + 1e-6) if x else y == 0


@given(x=_FINITE, ulps=st.integers(-64, 64))
def test_last_bit_noise_writes_the_same_or_one_quantum_away(x, ulps):
    """What another machine computes (the same number a few ulps away): written the same, or across one rounding
    boundary, which :func:`close` accepts, while a change of a few quanta is a difference."""
    noisy = x
    for _ in range(abs(ulps)):
        noisy = math.nextafter(noisy, math.inf if ulps > 0 else -math.inf)
    # relative precisions have no quantum at 0 (a key whose value is noise about 0 states an absolute one), and an
    # absolute quantum is for values whose noise is below it (64 ulps of 1e4 are 1.2e-10)
    small = [absolute(1e-9)] if abs(x) <= 1e4 else []
    for p in [*((FIGURE, BOUND) if x != 0 else ()), SPECTRUM, *small]:
        a, b = state([[x, 0.0]], p), state([[noisy, 0.0]], p)
        assert close(a, b, p)
    if x != 0:
        moved = state(x * (1 + 3e-8), FIGURE)  # three quanta of 9 significant digits at least
        assert not close(state(x, FIGURE), moved, FIGURE) or abs(x) < 1e-290


def test_the_c_numbers_are_written_exactly_and_compared_as_figures():
    assert close(609.6275094367522, 609.6275094367524, C_NUMBERS)  # the last bit of a gain on another machine
    assert not close(609.6275094367522, 609.6275094367524, EXACT)
    assert not close(609.6275094367522, 609.6275194367522, C_NUMBERS)

"""The one home of the wrapping-counter arithmetic (hil_bench.clock) and the raw edge-step
rules (edge_unwrap.classify_step), against plain-integer references."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from hil_bench.clock import TIMER_MODULUS, TickUnwrapper, signed_diff
from hil_bench.estimators import edge_unwrap as eu


@settings(max_examples=200, deadline=None)
@given(bits=st.sampled_from([8, 16, 32]), b=st.integers(0, 2**40), d=st.integers(-(2**40), 2**40))
def test_signed_diff_is_the_true_difference_within_half_a_wrap(bits, b, d):
    mod, half = 1 << bits, 1 << (bits - 1)
    got = signed_diff((b + d) % mod, b % mod, bits)
    assert -half <= got < half and (got - d) % mod == 0
    if -half <= d < half:
        assert got == d


@settings(max_examples=100, deadline=None)
@given(start=st.integers(0, TIMER_MODULUS - 1), steps=st.lists(st.integers(-1000, 2**31 - 1)))
def test_tick_unwrapper_follows_the_true_count_across_wraps(start, steps):
    u, true = TickUnwrapper(32), start
    assert u(start % TIMER_MODULUS) == start
    for step in steps:
        true += step
        assert u(true % TIMER_MODULUS) == true


def test_classify_step():
    assert eu.classify_step(-1, 1) == eu.REORDERED
    assert eu.classify_step(0, 0) == eu.DUPLICATE
    assert eu.classify_step(5, -1) == eu.BACKWARDS
    assert eu.classify_step(5, 0) == eu.NO_STEP and eu.classify_step(0, 1) == eu.NO_STEP
    assert eu.classify_step(5, 2) == eu.FORWARD

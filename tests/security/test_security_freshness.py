"""Freshness: the receiver rebuilds the sender's counter from 16 bits, and refuses old ones."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil_bench.security.freshness import (
    STOP_SHIFT,
    Freshness,
    FreshnessCounter,
    FreshnessVerifier,
    complete_value,
    truncated,
)


def _verifier_at(latest: int, window: int = 1024, stop: int = 0) -> FreshnessVerifier:
    v = FreshnessVerifier(stop, window)
    if latest:
        v.accept(complete_value(stop, latest))
    return v


@given(latest=st.integers(0, 2**39), step=st.integers(1, 1024))
def test_a_counter_within_the_window_is_rebuilt_exactly(latest, step):
    counter = latest + step
    v = _verifier_at(latest)
    assert v.candidate(truncated(counter)) == (complete_value(0, counter), Freshness.FRESH)


@given(latest=st.integers(1, 2**39), back=st.integers(0, 2**15 - 1))
def test_a_repeated_or_older_counter_is_stale(latest, back):
    counter = max(latest - back, 1)
    v = _verifier_at(latest)
    assert v.candidate(truncated(counter))[1] is Freshness.STALE


@given(latest=st.integers(0, 2**39), step=st.integers(1025, 2**15 - 1))
def test_a_counter_beyond_the_window_is_refused(latest, step):
    v = _verifier_at(latest)
    assert v.candidate(truncated(latest + step))[1] is Freshness.BEYOND_WINDOW


@given(latest=st.integers(0, 2**30), gap=st.integers(1, 2**30), jitter=st.integers(-500, 500))
def test_a_reference_rebuilds_counters_after_any_gap(latest, gap, jitter):
    # the plant knows the period a command answers: however long the ECU was silent, a
    # command near that period is rebuilt and fresh
    expected = latest + gap
    counter = max(expected + jitter, latest + 1)
    v = _verifier_at(latest)
    assert v.candidate(truncated(counter), reference=expected) == (
        complete_value(0, counter),
        Freshness.FRESH,
    )


def test_the_latest_value_moves_only_on_accept_and_only_forward():
    v = FreshnessVerifier()
    fv, verdict = v.candidate(5)
    assert verdict is Freshness.FRESH
    assert v.candidate(5)[1] is Freshness.FRESH  # not accepted yet (e.g. its MAC failed)
    v.accept(fv)
    assert v.candidate(5)[1] is Freshness.STALE
    with pytest.raises(ValueError):
        v.accept(fv)


def test_the_sender_counter_grows_and_honours_its_floor():
    c = FreshnessCounter(stop=3)
    assert [c.next() & ((1 << STOP_SHIFT) - 1) for _ in range(3)] == [1, 2, 3]
    assert c.next(floor=100) == complete_value(3, 100)
    assert c.next(floor=50) == complete_value(3, 101)  # never backwards
    c.begin_stop(4)
    assert c.next() == complete_value(4, 1)


def test_the_stop_is_in_the_complete_value():
    v = FreshnessVerifier(stop=2)
    fv, verdict = v.candidate(1)
    assert verdict is Freshness.FRESH and fv >> STOP_SHIFT == 2
    with pytest.raises(ValueError):
        v.accept(complete_value(1, 1))

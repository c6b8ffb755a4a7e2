"""Scoring's streamed event builder across chunk borders, its span checks and counts
(written against the survivors of `.ci/mutation monitor/scoring.py`)."""

from __future__ import annotations

import pytest
from mlicut.monitor.scoring import (
    Event,
    EventBuilder,
    Label,
    events_from_conditions,
    score,
)

B, N = 1, 0


def _stream(chunks, merge_gap):
    b = EventBuilder(merge_gap)
    for t, c in chunks:
        b.add(t, c)
    return b.events()


def test_a_run_crossing_a_chunk_border_is_one_event_even_without_merging():
    chunks = [([0.0, 0.1], [N, B]), ([0.2, 0.3], [B, N])]
    assert _stream(chunks, 0.0) == [Event("bunching", 0.1, 0.2)]
    assert events_from_conditions([0.0, 0.1, 0.2, 0.3], [N, B, B, N], 0.0) == [
        Event("bunching", 0.1, 0.2)]


def test_a_chunk_ending_off_the_run_closes_it():
    """The first chunk's run ends before its last sample (on[1] is in it, on[-1] not)."""
    chunks = [([0.0, 0.1, 0.2], [B, B, N]), ([0.3, 0.4], [B, N])]
    assert _stream(chunks, 0.0) == [Event("bunching", 0.0, 0.1), Event("bunching", 0.3, 0.3)]
    chunks = [([0.0, 0.1, 0.2], [N, B, B]), ([0.3], [B])]
    assert _stream(chunks, 0.0) == [Event("bunching", 0.1, 0.3)]


def test_a_chunk_without_the_kind_breaks_a_run():
    chunks = [([0.0], [B]), ([0.1], [N]), ([5.0, 5.1], [B, N])]
    assert _stream(chunks, 0.5) == [Event("bunching", 0.0, 0.0), Event("bunching", 5.0, 5.0)]


def test_the_default_merge_gap_is_half_a_second():
    t = [0.0, 0.1, 0.7, 0.8, 1.0, 1.1]
    c = [B, N, N, B, N, B]  # gaps 0.8 s (kept apart) and 0.2 s (merged)
    assert events_from_conditions(t, c) == [Event("bunching", 0.0, 0.0),
                                            Event("bunching", 0.8, 1.1)]
    assert EventBuilder()._gap == 0.5


@pytest.mark.parametrize(("make", "message"), [
    (lambda: EventBuilder(-1.0), "merge_gap must be in [0, 60] s, got -1.0"),
    (lambda: EventBuilder("1"), "merge_gap must be in [0, 60] s, got '1'"),
    (lambda: score([], [], prior=61.0), "prior must be in [0, 60] s, got 61.0"),
    (lambda: EventBuilder().add([0.0, 1.0], [1]), "t and conditions must have the same length"),
])
def test_span_and_length_messages(make, message):
    with pytest.raises(ValueError) as e:
        make()
    assert str(e.value) == message


def test_the_span_bounds_are_inclusive():
    assert EventBuilder(60.0)._gap == 60.0 and EventBuilder(0)._gap == 0
    assert score([], [], prior=60.0).labeled == 0


def test_every_unmatched_event_is_a_false_positive():
    events = [Event("sliding", 1.0, 1.5), Event("sliding", 10.0, 11.0),
              Event("sliding", 20.0, 20.5)]
    s = score(events, [Label("sliding", 10.5, 12.0)])
    assert s.kinds["sliding"].false_positives == 2 and s.kinds["sliding"].detected == 1

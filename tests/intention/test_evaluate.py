"""Evaluation metrics on hand-made decision sequences."""

from __future__ import annotations

import numpy as np
import pytest

from proact.intention.evaluate import (
    accuracy_at_fractions,
    false_alarm_rate,
    lead_times,
    reach_segments,
)


def test_reach_segments_are_maximal_runs_of_one_label() -> None:
    lab = np.array([0, 2, 2, 0, 0, 3, 3, 3, 1])
    assert reach_segments(lab) == [(1, 3, 2), (5, 8, 3), (8, 9, 1)]


def test_lead_time_counts_from_the_last_switch_to_the_right_decision() -> None:
    t = np.arange(10) * 0.1
    lab = np.array([0, 1, 1, 1, 1, 1, 0, 2, 2, 0])
    dec = np.array([0, 0, 1, 0, 1, 1, 0, 2, 0, 0])
    leads, right = lead_times(t, lab, dec)
    # reach 1 ends before frame 6 (t = 0.6); right and staying right from frame 4 (t = 0.4)
    assert leads[0] == pytest.approx(0.2) and right[0]
    # reach 2: wrong at its last frame -> lead 0, final decision wrong
    assert leads[1] == 0.0 and not right[1]


def test_accuracy_at_fractions_and_false_alarms() -> None:
    lab = np.array([0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0])
    dec = np.array([1, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 0])
    acc = accuracy_at_fractions(lab, dec, (0.1, 0.5, 0.6, 1.0))
    np.testing.assert_array_equal(acc, [[0.0, 0.0, 1.0, 1.0]])
    assert false_alarm_rate(dec, lab) == pytest.approx(0.5)
    assert false_alarm_rate(np.array([0, 3, 0, 0])) == pytest.approx(0.25)

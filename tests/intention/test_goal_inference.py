"""Bayesian goal inference against its closed form and the obvious cases."""

from __future__ import annotations

import numpy as np
import pytest

from proact.intention.goal_inference import GoalInference, GoalInferenceConfig
from proact.intention.model import Window

GOALS = np.array([[0.5, 0.3, 0.0], [0.5, -0.3, 0.0], [0.2, 0.0, 0.0]])


def straight(a: np.ndarray, b: np.ndarray, T: float = 1.0, n: int = 31):
    t = np.linspace(0, T, n)
    return t, a + (b - a) * (t / T)[:, None]


def test_matches_the_closed_form_on_a_straight_path() -> None:
    """P(g) ∝ prior * exp(-beta (L + |q-g| - |s-g|)), P(other) ∝ prior * exp(-beta L)."""
    cfg = GoalInferenceConfig(beta=10.0, horizon=1.0, path_spacing=0.1, prior_other=0.4)
    gi = GoalInference(3, cfg)
    s0, q = np.array([1.0, 0.0, 0.0]), np.array([0.8, 0.1, 0.0])
    t, p = straight(s0, q)
    got = gi.predict_proba(Window(t, p, GOALS))
    L = np.linalg.norm(q - s0)
    lo = [
        np.log(0.6 / 3) - 10 * (L + np.linalg.norm(q - g) - np.linalg.norm(s0 - g)) for g in GOALS
    ]
    z = np.array([np.log(0.4) - 10 * L, *lo])
    want = np.exp(z - z.max()) / np.exp(z - z.max()).sum()
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_reaching_toward_a_goal_makes_it_most_likely_and_idle_means_other() -> None:
    gi = GoalInference(3)
    t, p = straight(np.array([0.9, 0.0, 0.0]), GOALS[0] + [0.1, 0.0, 0.0])
    assert np.argmax(gi.predict_proba(Window(t, p, GOALS))) == 1
    idle = np.repeat([[0.9, 0.0, 0.0]], 31, axis=0)
    assert np.argmax(gi.predict_proba(Window(t, idle, GOALS))) == 0


def test_absent_goals_get_zero_and_the_moving_hand_is_used() -> None:
    gi = GoalInference(3)
    t, p = straight(np.array([0.9, 0.0, 0.0]), GOALS[1] + [0.1, 0.0, 0.0])
    rest = np.repeat([[0.9, 0.4, 0.0]], len(t), axis=0)
    two = np.stack([rest, p], axis=1)
    goals = GOALS.copy()
    goals[0] = np.nan
    prob = gi.predict_proba(Window(t, two, goals))
    assert prob[1] == 0.0 and np.argmax(prob) == 2
    assert prob.sum() == pytest.approx(1.0)


def test_goal_offset_moves_the_goal() -> None:
    """With a grasp offset the hand is expected to end at object + offset, not at the object."""
    off = (0.05, 0.0, 0.06)
    gi = GoalInference(3, GoalInferenceConfig(goal_offset=off))
    t, p = straight(np.array([0.9, 0.0, 0.1]), GOALS[2] + np.array(off))
    near_plain = GoalInference(3).predict_proba(Window(t, p, GOALS))
    near_off = gi.predict_proba(Window(t, p, GOALS))
    assert np.argmax(near_off) == 3 and near_off[3] > near_plain[3]

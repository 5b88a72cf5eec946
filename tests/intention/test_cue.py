"""The early reach-direction cue and its fusion with the network (`proact.intention.cue`)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from proact.config import config_from_mapping
from proact.errors import ConfigError, ModelError
from proact.intention.cue import ReachCue, ReachCueConfig, fit_velocity, fuse, reach_loglik

N = 12
DT = 0.09  # [s] about the intention stage's update period (3 ticks at 33 Hz)


def _blocks() -> np.ndarray:
    """(12, 3) [m] four clusters of three blocks on a table 0.5 m from the origin."""
    out = []
    for ang in (-0.9, -0.3, 0.3, 0.9):
        c = np.array([0.5 * np.cos(ang), 0.5 * np.sin(ang), 0.0])
        out += [c + np.array([0.0, dy, 0.0]) for dy in (-0.04, 0.0, 0.04)]
    return np.array(out)


def _keypoints(wrist: np.ndarray) -> np.ndarray:
    """(9, 3) keypoints with the right wrist at `wrist`, the left one still at (0, 0.4, 0)."""
    kp = np.zeros((9, 3))
    kp[4] = wrist
    kp[7] = [0.0, 0.4, 0.0]
    return kp


P_NET = np.array([0.88] + [0.01] * N)  # the network still says "other"


def test_fuse_with_zero_loglik_is_the_network() -> None:
    """No cue (all log-likelihoods 0) gives the network's probabilities back."""
    np.testing.assert_allclose(fuse(P_NET, np.zeros(N + 1)), P_NET / P_NET.sum())


def test_fuse_closed_form() -> None:
    """Two classes: p = (0.8, 0.2), l = (0, ln 4) gives (0.5, 0.5)."""
    np.testing.assert_allclose(fuse(np.array([0.8, 0.2]), np.array([0.0, np.log(4.0)])), [0.5, 0.5])


def test_fuse_rejects_bad_input() -> None:
    """Shape mismatch and non-finite inputs raise ModelError naming fuse."""
    with pytest.raises(ModelError, match="fuse"):
        fuse(np.ones(3) / 3, np.zeros(4))
    with pytest.raises(ModelError, match="finite"):
        fuse(np.array([0.5, np.nan]), np.zeros(2))


_simplex = arrays(np.float64, 13, elements=st.floats(1e-6, 1.0)).map(lambda a: a / a.sum())
_ll = arrays(np.float64, 13, elements=st.floats(-20.0, 20.0))


@settings(max_examples=200, deadline=None)
@given(_simplex, _ll)
def test_fuse_invariants(p: np.ndarray, ll: np.ndarray) -> None:
    """Fused probabilities are a distribution whose odds are the network's odds times
    exp(l_i - l_j) (the product rule), and ranks follow where the cue is equal."""
    q = fuse(p, ll)
    assert np.all(q >= 0.0) and abs(q.sum() - 1.0) < 1e-9
    i, j = int(np.argmax(q)), int(np.argmin(q))
    if q[j] > 1e-250:
        expected = np.log(p[i] / p[j]) + ll[i] - ll[j]
        assert abs(np.log(q[i] / q[j]) - expected) < 1e-6
    # raising one class's log-likelihood never lowers its probability
    ll2 = ll.copy()
    ll2[3] += 1.0
    assert fuse(p, ll2)[3] >= q[3] - 1e-12


def test_reach_loglik_closed_form() -> None:
    """Wrist at the origin moving along +x, full gate: a block straight ahead gets
    gain (1 - cos0), one at 90 degrees -gain cos0; not seen, not allowed, too near: 0."""
    cfg = ReachCueConfig(gain=5.0, cos0=0.8)
    blocks = np.full((N, 3), np.nan)
    blocks[0] = [0.5, 0.0, 0.0]  # ahead
    blocks[1] = [0.0, 0.5, 0.0]  # 90 degrees
    blocks[2] = [0.5, 0.0, 0.0]  # ahead, not allowed
    blocks[3] = [0.05, 0.0, 0.0]  # nearer the wrist than min_block_distance
    cand = np.ones(N, dtype=bool)
    cand[2] = False
    v = np.array([0.7, 0.0, 0.0])
    ll = reach_loglik(np.zeros(3), v, blocks, cand, 1.0, cfg)
    expected = np.zeros(N + 1)
    expected[1] = 5.0 * 0.2
    expected[2] = -5.0 * 0.8
    np.testing.assert_allclose(ll, expected, atol=1e-12)
    # half gate: half the log-likelihoods
    half = reach_loglik(np.zeros(3), v, blocks, cand, 0.5, cfg)
    np.testing.assert_allclose(half, expected / 2, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(
    arrays(np.float64, (5, 3), elements=st.floats(-1.0, 1.0)),
    arrays(np.float64, 3, elements=st.floats(-2.0, 2.0)),
    st.floats(0.5, 2.0),
)
def test_fit_velocity_is_exact_on_a_line(p0: np.ndarray, v: np.ndarray, dt: float) -> None:
    """On points on a straight line at constant speed the least-squares slope is the
    velocity, whatever the start."""
    t = np.arange(5) * 0.09 * dt + 3.0
    pts = p0[0][None, :] + (t - t[0])[:, None] * v[None, :]
    got = fit_velocity(t, pts)
    assert got is not None
    np.testing.assert_allclose(got, v, atol=1e-9)
    assert fit_velocity(t[:1], pts[:1]) is None


def test_still_hand_leaves_the_network_unchanged() -> None:
    """A hand that never moves (millimetre jitter) gives no cue: the fused output is the
    network's."""
    cue = ReachCue()
    blocks, cand = _blocks(), np.ones(N, dtype=bool)
    for k in range(30):
        noise = 0.002 * np.sin(k)
        ll = cue.update(k * DT, _keypoints(np.array([0.1, 0.0, noise])), blocks, cand)
        np.testing.assert_array_equal(ll, np.zeros(N + 1))
        np.testing.assert_allclose(fuse(P_NET, ll), P_NET)


@pytest.mark.parametrize("target", [1, 5, 8, 12])
def test_clear_reach_raises_its_block(target: int) -> None:
    """A scripted reach from rest toward block `target` at 0.7 m/s: from the third frame
    on, the fused probability of the target's surface is the largest surface's and above
    0.5, the target's block rises and a block in the opposite cluster falls (gain 20: a cue
    that outweighs a network still at 0.03 on the surface)."""
    cue = ReachCue(ReachCueConfig(gain=20.0))
    blocks, cand = _blocks(), np.ones(N, dtype=bool)
    rest = np.array([0.0, 0.0, 0.0])
    for k in range(5):  # resting
        cue.update(k * DT, _keypoints(rest), blocks, cand)
    t0 = 4 * DT
    direction = (blocks[target - 1] - rest) / np.linalg.norm(blocks[target - 1] - rest)
    surface = slice(3 * ((target - 1) // 3) + 1, 3 * ((target - 1) // 3) + 4)
    opposite = 13 - target
    for k in range(1, 5):
        t = t0 + k * DT
        ll = cue.update(t, _keypoints(rest + 0.7 * (t - t0) * direction), blocks, cand)
        q = fuse(P_NET, ll)
        if k >= 3:
            assert q[target] > P_NET[target]
            assert q[surface].sum() > 0.5
            assert q[opposite] < P_NET[opposite]
            assert int(np.argmax(q[1:])) + 1 in range(surface.start, surface.stop)


def test_disallowed_blocks_are_never_raised() -> None:
    """Blocks the task does not allow (surface 1 done) keep a zero cue, even when the hand
    moves straight at them."""
    cue = ReachCue(ReachCueConfig(gain=20.0))
    blocks = _blocks()
    cand = np.ones(N, dtype=bool)
    cand[0:3] = False
    d = blocks[1] / np.linalg.norm(blocks[1])
    lls = [cue.update(k * DT, _keypoints(0.7 * k * DT * d), blocks, cand) for k in range(6)]
    assert all(np.all(ll[0:4] == 0.0) for ll in lls)
    assert np.any(lls[-1] != 0.0)  # the other blocks do see the motion


def test_config_rejects_bad_values() -> None:
    """A bad cue setting is a ConfigError naming the key."""
    with pytest.raises(ConfigError, match="speed_full"):
        config_from_mapping({"speed_min": 0.5, "speed_full": 0.4}, ReachCueConfig, source="x")
    with pytest.raises(ConfigError, match="gain"):
        config_from_mapping({"gain": -1.0}, ReachCueConfig, source="x")
    with pytest.raises(ConfigError, match="hands"):
        config_from_mapping({"hands": [4, 11]}, ReachCueConfig, source="x")

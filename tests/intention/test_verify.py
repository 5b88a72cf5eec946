"""Verification bounds against references: dense sampling, brute force, the MILP's own point."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.intention.model import ReluNetwork
from proact.intention.verify import (
    crown_margin_bounds,
    ibp_margin_bounds,
    margin_lower_bound,
    margin_matrix,
    milp_worst_margin,
    verified_radius,
)


def random_net(rng: np.random.Generator, sizes: list[int], batch: int = 1) -> ReluNetwork:
    Ws = tuple(rng.normal(0, 1 / np.sqrt(a), (b, a)) for a, b in itertools.pairwise(sizes))
    bs = tuple(np.tile(rng.normal(0, 0.3, b), (batch, 1)) for b in sizes[1:])
    return ReluNetwork(Ws, bs)


def sampled_min_margin(
    net: ReluNetwork, x0: np.ndarray, eps: float, C: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Min over random points and corners of the ball of C z(x), per row: (r,)."""
    d = x0.size
    pts = x0 + eps * rng.uniform(-1, 1, (4000, d))
    corners = x0 + eps * rng.choice([-1.0, 1.0], (2000, d))
    X = np.vstack([pts, corners, x0[None]])
    z = ReluNetwork(net.weights, tuple(np.tile(b[:1], (len(X), 1)) for b in net.biases)).forward(X)
    return np.asarray((z @ C.T).min(axis=0))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), eps=st.floats(0.01, 0.5))
def test_ibp_and_crown_bounds_are_sound_against_dense_sampling(seed: int, eps: float) -> None:
    """No sampled point of the ball has a margin below the IBP or the CROWN lower bound."""
    rng = np.random.default_rng(seed)
    net = random_net(rng, [4, 8, 8, 3])
    x0 = rng.normal(size=4)
    C, _ = margin_matrix([int(rng.integers(3))], 3)
    true_min = sampled_min_margin(net, x0, eps, C[0], rng)
    ibp = ibp_margin_bounds(net, x0[None], eps, C)[0]
    crown = crown_margin_bounds(net, x0[None], eps, C)[0]
    assert np.all(ibp <= true_min + 1e-9)
    assert np.all(crown <= true_min + 1e-9)


def test_crown_is_at_least_as_tight_as_ibp() -> None:
    """Over many random networks and radii, CROWN's margin bound is never below IBP's."""
    rng = np.random.default_rng(1)
    worse = 0
    total = 0
    for _ in range(40):
        net = random_net(rng, [5, 16, 16, 4], batch=8)
        x0 = rng.normal(size=(8, 5))
        C, _ = margin_matrix(rng.integers(0, 4, 8), 4)
        for eps in (0.01, 0.05, 0.2):
            ibp = ibp_margin_bounds(net, x0, eps, C)
            crown = crown_margin_bounds(net, x0, eps, C)
            worse += int(np.sum(crown < ibp - 1e-9))
            total += ibp.size
    assert worse == 0, f"CROWN looser than IBP in {worse} of {total} margins"


def test_crown_is_strictly_tighter_on_typical_networks() -> None:
    """On random networks CROWN improves on IBP on average (it is not just equal)."""
    rng = np.random.default_rng(2)
    net = random_net(rng, [5, 16, 16, 4], batch=32)
    x0 = rng.normal(size=(32, 5))
    C, _ = margin_matrix(rng.integers(0, 4, 32), 4)
    gap = crown_margin_bounds(net, x0, 0.1, C) - ibp_margin_bounds(net, x0, 0.1, C)
    assert gap.mean() > 1e-3


@pytest.mark.parametrize("seed", range(6))
def test_milp_agrees_with_brute_force_on_tiny_networks(seed: int) -> None:
    """On a 2-input network the MILP's minimum matches a fine grid search over the ball."""
    rng = np.random.default_rng(seed)
    net = random_net(rng, [2, 6, 5, 3])
    x0 = rng.normal(size=2)
    eps = 0.4
    C, valid = margin_matrix([0], 3)
    res = milp_worst_margin(net, x0, eps, C[0], valid[0])
    g = np.linspace(-eps, eps, 401)
    X = x0 + np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    z = ReluNetwork(net.weights, tuple(np.tile(b, (len(X), 1)) for b in net.biases)).forward(X)
    brute = float((z @ C[0].T).min())
    # Lipschitz bound of the margin times half the grid step bounds the grid's miss
    lip = (
        np.abs(C[0]).max(axis=0)
        @ np.abs(net.weights[2])
        @ np.abs(net.weights[1])
        @ np.abs(net.weights[0])
    )
    tol = float(lip.sum() * (g[1] - g[0]) / 2) + 1e-7
    assert res.optimal
    assert res.margin <= brute + 1e-7
    assert res.margin >= brute - tol


@pytest.mark.parametrize("seed", range(4))
def test_milp_point_lies_in_the_ball_and_reproduces_its_margin(seed: int) -> None:
    """The MILP's worst-case point is inside the ball and the network gives it that margin."""
    rng = np.random.default_rng(100 + seed)
    net = random_net(rng, [6, 10, 10, 4])
    x0 = rng.normal(size=6)
    eps = 0.2
    C, valid = margin_matrix([int(rng.integers(4))], 4)
    res = milp_worst_margin(net, x0, eps, C[0], valid[0])
    assert np.all(np.abs(res.x - x0) <= eps + 1e-9)
    z = net.forward(res.x[None])[0]
    assert (C[0] @ z).min() == pytest.approx(res.margin, abs=1e-9)
    # and it is no better than what sampling finds, and no worse than the bounds say
    assert res.margin <= sampled_min_margin(net, x0, eps, C[0], rng).min() + 1e-9
    lb = margin_lower_bound(net, x0[None], eps, C, valid, "best")[0]
    assert lb <= res.margin + 1e-9


def test_verified_radius_is_certified_by_the_milp() -> None:
    """At the verified radius the exact worst-case margin is still positive."""
    rng = np.random.default_rng(7)
    net = random_net(rng, [3, 8, 8, 3], batch=6)
    x0 = rng.normal(size=(6, 3))
    y = np.argmax(net.forward(x0), axis=1)
    C, valid = margin_matrix(y, 3)
    r = verified_radius(net, x0, C, valid, eps_max=1.0, steps=10)
    assert np.all(r > 0)
    for b in range(6):
        res = milp_worst_margin(net.take([b]), x0[b], float(r[b]), C[b], valid[b])
        assert res.margin > -1e-9
    # and twice the radius is (almost always) not robust: the bound is not vacuous
    worst = [
        milp_worst_margin(net.take([b]), x0[b], float(min(3 * r[b], 1.0)), C[b], valid[b]).margin
        for b in range(6)
    ]
    assert sum(w < 0 for w in worst) >= 3


def test_invalid_rows_are_ignored() -> None:
    """A margin row marked invalid (absent class) does not count toward the bound."""
    rng = np.random.default_rng(3)
    net = random_net(rng, [3, 6, 3], batch=1)
    x0 = rng.normal(size=(1, 3))
    C, valid = margin_matrix([0], 3)
    all_rows = margin_lower_bound(net, x0, 0.1, C, valid)
    valid2 = valid.copy()
    row_min = np.argmin(crown_margin_bounds(net, x0, 0.1, C)[0])
    valid2[0, row_min] = False
    assert margin_lower_bound(net, x0, 0.1, C, valid2)[0] >= all_rows[0]


def test_block_diagonal_hint_gives_the_same_bounds_as_the_dense_network() -> None:
    """Bounding each block alone (groups > 1) equals bounding the whole network."""
    rng = np.random.default_rng(11)
    g, h, d = 3, 6, 4
    W1 = rng.normal(size=(g * h, d))
    W2 = np.zeros((g * h, g * h))
    for k in range(g):
        W2[k * h : (k + 1) * h, k * h : (k + 1) * h] = rng.normal(size=(h, h)) / np.sqrt(h)
    W3 = rng.normal(size=(g, g * h)) / np.sqrt(h)
    bs = tuple(rng.normal(size=(5, n)) for n in (g * h, g * h, g))
    dense = ReluNetwork((W1, W2, W3), bs, 1)
    grouped = ReluNetwork((W1, W2, W3), bs, g)
    x0 = rng.normal(size=(5, d))
    C, _ = margin_matrix(rng.integers(0, g, 5), g)
    np.testing.assert_allclose(
        crown_margin_bounds(grouped, x0, 0.3, C), crown_margin_bounds(dense, x0, 0.3, C)
    )


def test_grouped_milp_equals_the_dense_milp() -> None:
    """Restricting the MILP to the blocks a margin reads gives the dense MILP's optimum."""
    rng = np.random.default_rng(12)
    g, h, d = 3, 4, 3
    W1 = rng.normal(size=(g * h, d))
    W2 = np.zeros((g * h, g * h))
    for k in range(g):
        W2[k * h : (k + 1) * h, k * h : (k + 1) * h] = rng.normal(size=(h, h)) / np.sqrt(h)
    W3 = np.zeros((g, g * h))
    for k in range(g):
        W3[k, k * h : (k + 1) * h] = rng.normal(size=h)
    bs = tuple(rng.normal(size=(1, n)) for n in (g * h, g * h, g))
    x0 = rng.normal(size=d)
    C, valid = margin_matrix([1], g)
    dense = milp_worst_margin(ReluNetwork((W1, W2, W3), bs, 1), x0, 0.3, C[0], valid[0])
    grouped = milp_worst_margin(ReluNetwork((W1, W2, W3), bs, g), x0, 0.3, C[0], valid[0])
    assert grouped.optimal and dense.optimal
    assert grouped.margin == pytest.approx(dense.margin, abs=1e-7)
    z = ReluNetwork((W1, W2, W3), bs).forward(grouped.x[None])[0]
    assert (C[0] @ z).min() == pytest.approx(grouped.margin, abs=1e-9)

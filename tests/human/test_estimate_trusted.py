"""The per-tick restrictions of an estimate skip re-validation yet build what the checked
constructors build, field for field and bit for bit."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.geometry import Capsules
from proact.human.body import PARTS
from proact.human.estimate import HumanEstimate
from proact.sim.system import without_bounds


def _estimate(
    rng: np.random.Generator, people: int, per_end: bool, own_safe: bool
) -> HumanEstimate:
    names = tuple(p if k == 0 else f"{p}#{k}" for k in range(people) for p in PARTS)
    n = len(names)
    a = rng.normal(size=(n, 3))
    b = a + rng.normal(scale=0.2, size=(n, 3))
    pos = rng.uniform(0.0, 0.3, n)
    return HumanEstimate(
        Capsules(a, b, rng.uniform(0.0, 0.1, n), names),
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)),
        pos,
        rng.uniform(0.0, 2.0, n),
        True,
        float(rng.uniform(0, 10)),
        float(rng.uniform(0, 1)),
        a + 0.01 if own_safe else None,
        b - 0.01 if own_safe else None,
        lost=bool(rng.integers(2)),
        person=np.repeat(np.arange(people), len(PARTS)),
        bound_a=pos * rng.uniform(0, 1, n) if per_end else None,
        bound_b=pos * rng.uniform(0, 1, n) if per_end else None,
    )


def _checked_parts(e: HumanEstimate, names: tuple[str, ...]) -> HumanEstimate:
    """`HumanEstimate.parts` as it was, through the checked constructors."""
    have = e.capsules.names or ()
    idx = [i for i, n in enumerate(have) if n.split("#")[0] in set(names)]
    if len(idx) == len(have):
        return e
    assert e.safe_a is not None and e.safe_b is not None and e.person is not None
    same = e.safe_a is e.capsules.a and e.safe_b is e.capsules.b
    c = e.capsules
    caps = Capsules(c.a[idx], c.b[idx], c.radius[idx], tuple(have[i] for i in idx))
    return HumanEstimate(
        caps, e.vel_a[idx], e.vel_b[idx], e.pos_bound[idx], e.vel_bound[idx], e.valid, e.stamp,
        e.age, None if same else e.safe_a[idx], None if same else e.safe_b[idx], e.lost,
        e.person[idx], None if e.bound_a is None else e.bound_a[idx],
        None if e.bound_b is None else e.bound_b[idx],
    )  # fmt: skip


def _assert_same(x: HumanEstimate, y: HumanEstimate) -> None:
    for f in fields(HumanEstimate):
        u, v = getattr(x, f.name), getattr(y, f.name)
        if f.name == "capsules":
            for g in ("a", "b", "radius"):
                np.testing.assert_array_equal(getattr(u, g), getattr(v, g))
                assert getattr(u, g).dtype == getattr(v, g).dtype == np.float64
                assert getattr(u, g).shape == getattr(v, g).shape
            assert u.names == v.names
        elif isinstance(u, np.ndarray) or isinstance(v, np.ndarray):
            assert isinstance(u, np.ndarray) and isinstance(v, np.ndarray), f.name
            assert u.dtype == v.dtype and u.shape == v.shape, f.name
            np.testing.assert_array_equal(u, v)
        else:
            assert u == v, f.name


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    people=st.integers(1, 3),
    per_end=st.booleans(),
    own_safe=st.booleans(),
    keep=st.lists(st.sampled_from(PARTS), max_size=len(PARTS), unique=True),
)
def test_parts_equals_the_checked_construction(
    seed: int, people: int, per_end: bool, own_safe: bool, keep: list[str]
) -> None:
    """`parts` (rows taken without re-validation) equals the checked constructors' result
    for any subset of part kinds, people, per-end bounds and safety centres."""
    e = _estimate(np.random.default_rng(seed), people, per_end, own_safe)
    _assert_same(e.parts(tuple(keep)), _checked_parts(e, tuple(keep)))


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), people=st.integers(1, 3), own_safe=st.booleans())
def test_without_bounds_equals_the_checked_construction(
    seed: int, people: int, own_safe: bool
) -> None:
    """`without_bounds` equals the estimate rebuilt by the checked constructor with zero
    bounds (and the capsules as the safety centres)."""
    e = _estimate(np.random.default_rng(seed), people, False, own_safe)
    n = len(e.capsules)
    want = HumanEstimate(
        e.capsules, e.vel_a, e.vel_b, np.zeros(n), np.zeros(n), e.valid, e.stamp, e.age,
        lost=e.lost, person=e.person,
    )  # fmt: skip
    _assert_same(without_bounds(e), want)

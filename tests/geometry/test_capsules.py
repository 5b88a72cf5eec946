"""The Capsules container: validation, read-only arrays, concatenation, subsets, transforms."""

from __future__ import annotations

import numpy as np
import pytest

from proact.errors import GeometryError
from proact.geometry import Capsules, point_segment_distance


def _two() -> Capsules:
    return Capsules(
        np.array([[0.0, 0, 0], [1.0, 0, 0]]),
        np.array([[0.0, 0, 1], [1.0, 1, 0]]),
        np.array([0.1, 0.2]),
        ("x", "y"),
    )


@pytest.mark.parametrize(
    ("a", "b", "r", "names", "message"),
    [
        (np.zeros((2, 2)), np.zeros((2, 2)), np.ones(2), None, "shape \\(n, 3\\)"),
        (np.zeros((2, 3)), np.zeros((3, 3)), np.ones(2), None, "shape \\(n, 3\\)"),
        (np.zeros((2, 3)), np.zeros((2, 3)), np.ones(3), None, "radius must have shape"),
        (np.full((1, 3), np.nan), np.zeros((1, 3)), np.ones(1), None, "finite"),
        (np.zeros((1, 3)), np.zeros((1, 3)), np.array([np.inf]), None, "finite"),
        (np.zeros((1, 3)), np.zeros((1, 3)), -np.ones(1), None, ">= 0"),
        (np.zeros((2, 3)), np.zeros((2, 3)), np.ones(2), ("one",), "2 capsules"),
    ],
)
def test_bad_input_raises_geometry_error(a, b, r, names, message) -> None:  # type: ignore[no-untyped-def]
    """Wrong shapes, NaN/inf, negative radii and a wrong number of names are refused."""
    with pytest.raises(GeometryError, match=message):
        Capsules(a, b, r, names)


def test_single_capsule_from_vectors_and_arrays_are_read_only() -> None:
    """A (3,) end point pair is one capsule; the stored arrays cannot be modified in place."""
    c = Capsules(np.zeros(3), np.ones(3), 0.5)  # type: ignore[arg-type]
    assert len(c) == 1 and c.a.shape == (1, 3) and c.radius.shape == (1,)
    with pytest.raises(ValueError, match="read-only"):
        c.a[0, 0] = 1.0


def test_concatenate_subset_index() -> None:
    """concatenate keeps order and names; subset takes indices or masks; index finds names."""
    c = Capsules.concatenate([_two(), _two().subset([1])])
    assert len(c) == 3 and c.names == ("x", "y", "y")
    np.testing.assert_array_equal(c.radius, [0.1, 0.2, 0.2])
    assert c.subset(np.array([False, True, False])).names == ("y",)
    assert c.index("y") == 1
    with pytest.raises(GeometryError, match="no capsule named"):
        c.index("z")
    unnamed = Capsules(np.zeros((1, 3)), np.zeros((1, 3)), np.ones(1))
    assert Capsules.concatenate([c, unnamed]).names is None
    assert len(Capsules.concatenate([])) == 0


def test_transformed_applies_a_rigid_motion() -> None:
    """transformed(T) moves end points by R p + t and keeps radii and names."""
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # 90 degrees about z
    T[:3, 3] = [1, 2, 3]
    c = _two().transformed(T)
    np.testing.assert_allclose(c.a[1], [1, 3, 3])
    np.testing.assert_allclose(c.b[1], [0, 3, 3])
    assert c.names == ("x", "y") and c.radius.tolist() == [0.1, 0.2]


def test_point_segment_distance_closed_form() -> None:
    """Distance from a point to a segment: interior foot, beyond an end, zero-length segment."""
    a, b = np.zeros(3), np.array([2.0, 0, 0])
    assert point_segment_distance([1.0, 3, 0], a, b) == pytest.approx(3.0)
    assert point_segment_distance([5.0, 4, 0], a, b) == pytest.approx(5.0)
    assert point_segment_distance([3.0, 4, 0], a, a) == pytest.approx(5.0)
    # A very short segment is still a segment, not a point at its start.
    tiny = np.full(3, 1e-9)
    assert point_segment_distance(np.zeros(3), tiny, np.zeros(3)) == 0.0


def test_huge_but_finite_coordinates_are_accepted() -> None:
    """The fast finite check (one sum) must not reject values whose sum overflows."""
    big = np.full((2, 3), 1e308)
    c = Capsules(big, big, np.ones(2))
    assert len(c) == 2

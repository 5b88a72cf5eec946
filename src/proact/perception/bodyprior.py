"""Body-model knowledge for the keypoint filter: where a keypoint can be, given the others.

All functions work on keypoint arrays in `proact.human.body.KEYPOINTS` order, world frame [m].

- `SKELETON_EDGES` (8, 2): the rigid segments of the keypoint skeleton, as row pairs.
- `ANTHRO_MIN`, `ANTHRO_MAX` (8,) [m]: their shortest / longest length over the people the
  estimate is stated for (`proact.human.body.segment_length_range`, statures 1.50-2.00 m).
- `path_lengths(edge_max)` (9, 9) [m]: the longest possible distance between any two keypoints
  of one body, the shortest chain of segment maxima between them (Floyd-Warshall on 9 nodes).
  Every body in the range has |k_i - k_j| <= P[i, j]; `ANTHRO_PATH` is it for `ANTHRO_MAX`.
- `reach_balls(centres, radii, P)`: the tightest ball each keypoint is known to lie in, given
  balls (c_j, r_j) that hold the other keypoints: min over j of r_j + P[j, k], centred on c_j
  (j = k is the keypoint's own ball, P[k, k] = 0). A keypoint never seen gets a ball from what
  is seen (a nose hidden from the start lies within r_neck + 0.28 m of the neck), a keypoint
  hidden for long one no larger than its neighbour's ball grown by the segment.
- `TEMPLATE` (9, 3): a nominal upright pose (stature 1.75 m, facing -x, the cell's worker
  side), for a planning centre of a keypoint never seen: the head above the neck, between
  the shoulders (`template_centres`). It is only a best guess; the ball is what covers.
- `plausible_rows(z, ...)`: which measured keypoints can belong to the tracked body: every
  distance to another measured keypoint and to every established keypoint's ball within the
  body's reach (and a segment no shorter than its minimum); the keypoints in conflict with the
  most others are dropped first until the rest agree. A first sighting 3 m from the seen
  shoulders, or a ghost skeleton's wrist next to the worker's elbow, is not believed.

Assumptions (stated limits): segment lengths within `SEGMENT_RATIOS` x stature for statures
1.50-2.00 m; keypoints are the body's (a detector placing a keypoint on another object is an
implausible sighting, not a body).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from proact.human.body import KEYPOINTS, SEGMENT_RATIOS, keypoint_index, segment_length_range

__all__ = [
    "ANTHRO_MAX",
    "ANTHRO_MIN",
    "ANTHRO_PATH",
    "SKELETON_EDGES",
    "TEMPLATE",
    "gather_rows",
    "path_lengths",
    "plausible_rows",
    "reach_balls",
    "template_centres",
]

FloatArray = NDArray[np.float64]
N_KP = len(KEYPOINTS)

SKELETON_EDGES: NDArray[np.intp] = np.array(
    [[keypoint_index(a), keypoint_index(b)] for a, b in SEGMENT_RATIOS], dtype=np.intp
)
ANTHRO_MIN: FloatArray = np.array([segment_length_range(a, b)[0] for a, b in SEGMENT_RATIOS])
ANTHRO_MAX: FloatArray = np.array([segment_length_range(a, b)[1] for a, b in SEGMENT_RATIOS])


def path_lengths(edge_max: FloatArray) -> FloatArray:
    """(9, 9) [m] longest keypoint distances from segment maxima `edge_max` (8,) [m] (inf for a
    segment with no bound: then only chains around it count; the skeleton is a tree, so none)."""
    P = np.full((N_KP, N_KP), np.inf)
    np.fill_diagonal(P, 0.0)
    i, j = SKELETON_EDGES[:, 0], SKELETON_EDGES[:, 1]
    P[i, j] = np.minimum(P[i, j], edge_max)
    P[j, i] = P[i, j]
    for k in range(N_KP):  # Floyd-Warshall, 9 nodes
        P = np.minimum(P, P[:, k, None] + P[None, k, :])
    return P


ANTHRO_PATH: FloatArray = path_lengths(ANTHRO_MAX)
ANTHRO_PATH.flags.writeable = False

# Shortest segment length between adjacent keypoints (0 for non-adjacent pairs).
_EDGE_MIN = np.zeros((N_KP, N_KP))
_EDGE_MIN[SKELETON_EDGES[:, 0], SKELETON_EDGES[:, 1]] = ANTHRO_MIN
_EDGE_MIN[SKELETON_EDGES[:, 1], SKELETON_EDGES[:, 0]] = ANTHRO_MIN
_EDGE_MIN.flags.writeable = False

# Nominal upright pose, stature 1.75 m, facing -x (the worker side of the cell), neck at 0.
TEMPLATE: FloatArray = np.array(
    [
        [-0.08, 0.00, 0.17],  # nose
        [0.00, 0.00, 0.00],  # neck
        [0.00, 0.18, -0.02],  # r_shoulder
        [-0.05, 0.25, -0.30],  # r_elbow
        [-0.25, 0.22, -0.38],  # r_wrist
        [0.00, -0.18, -0.02],  # l_shoulder
        [-0.05, -0.25, -0.30],  # l_elbow
        [-0.25, -0.22, -0.38],  # l_wrist
        [0.02, 0.00, -0.50],  # mid_hip
    ]
)
TEMPLATE.flags.writeable = False


def reach_balls(
    centres: FloatArray, radii: FloatArray, P: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.intp]]:
    """Tightest ball of each keypoint from the balls of all: centres (..., 9, 3) [m] and radii
    (..., 9) [m] (inf, with any centre, for a keypoint with no ball of its own) -> centre
    (..., 9, 3), radius (..., 9) (inf where no keypoint has a ball) and the row j whose ball
    grown by P[j, k] it is (..., 9)."""
    cand = radii[..., :, None] + P  # (..., j, k)
    ref = np.argmin(cand, axis=-2)  # (..., k)
    if ref.ndim == 2:  # (H, 9): the filter's case, plain fancy indexing (the same gather)
        rows = np.arange(ref.shape[0])[:, None]
        return centres[rows, ref], cand[rows, ref, _COLS], ref
    radius = np.take_along_axis(cand, ref[..., None, :], axis=-2)[..., 0, :]
    centre = np.take_along_axis(centres, ref[..., None], axis=-2)
    return centre, radius, ref


_COLS = np.arange(len(TEMPLATE))  # keypoint columns k, for gathers over rows ref[k]


def template_centres(centres: FloatArray, ref: NDArray[np.intp]) -> FloatArray:
    """Planning centres (..., 9, 3): keypoint k placed from its reference row ref[k] as in
    the nominal pose, centres[ref[k]] + TEMPLATE[k] - TEMPLATE[ref[k]]."""
    base = gather_rows(centres, ref)
    return np.asarray(base + (TEMPLATE - TEMPLATE[ref]))


def gather_rows(values: FloatArray, ref: NDArray[np.intp]) -> FloatArray:
    """values[..., ref[..., k], :] for each k: rows of `values` (..., 9, d) picked by `ref`
    (..., 9) (`np.take_along_axis` along the keypoint axis; plain indexing for (H, 9))."""
    if ref.ndim == 2 and values.ndim == 3:
        return np.asarray(values[np.arange(ref.shape[0])[:, None], ref])
    return np.take_along_axis(values, ref[..., None], axis=-2)


def plausible_rows(
    z: FloatArray,
    finite: NDArray[np.bool_],
    ref_centre: FloatArray,
    ref_radius: FloatArray,
    P: FloatArray = ANTHRO_PATH,
    tol: float = 0.05,
    *,
    max_range: float = 10.0,
) -> NDArray[np.bool_]:
    """(9,) which measured rows of `z` (9, 3) [m] (`finite` (9,)) can belong to the body whose
    keypoints lie in the balls (`ref_centre` (9, 3), `ref_radius` (9,), inf for none).

    A row is implausible if it lies farther than `max_range` [m] from the origin, or farther
    from an established ball than that ball's radius + the body's reach P + `tol` [m]. Among
    the rest, a pair farther apart than P + tol (or adjacent and shorter than the segment's
    minimum - tol) conflicts; the rows with the most conflicts are dropped until none is left
    (when two rows conflict only with each other, both).
    """
    ok = finite & (
        np.sqrt(np.einsum("ij,ij->i", np.where(finite[:, None], z, 0.0), z)) <= max_range
    )
    ok &= np.isfinite(z).all(axis=1)
    if not np.count_nonzero(ok):  # `.any()` of a bool array, without the reduction's wrapper
        return ok
    zz = np.where(ok[:, None], z, 0.0)
    has_ref = np.isfinite(ref_radius)
    if np.count_nonzero(has_ref):
        rc = np.where(has_ref[:, None], ref_centre, 0.0)
        d = np.sqrt(((zz[:, None, :] - rc[None, :, :]) ** 2).sum(-1))  # (row i, ref j)
        far = d > ref_radius[None, :] + P.T + tol  # P.T[i, j] = P[j, i]
        far &= has_ref[None, :]
        np.fill_diagonal(far, False)  # a row's own track is judged by the filter's gate
        ok &= ~far.any(axis=1)
    d = np.sqrt(((zz[:, None, :] - zz[None, :, :]) ** 2).sum(-1))
    clash = (d > P + tol) | (d < _EDGE_MIN - tol)
    clash &= ok[:, None] & ok[None, :]
    while np.count_nonzero(clash):  # at most 9 rounds, only when a frame disagrees with itself
        n = clash.sum(axis=1)
        worst = n == n.max()  # a tie (two rows in conflict) drops both: neither is believed
        ok &= ~worst
        clash[worst, :] = False
        clash[:, worst] = False
    return ok

"""Human upper-body geometry: keypoints -> named capsules.

Keypoints follow OpenPose BODY_25 for the upper body, in this order (BODY_25 indices 0-8):

    0 nose, 1 neck, 2 r_shoulder, 3 r_elbow, 4 r_wrist,
    5 l_shoulder, 6 l_elbow, 7 l_wrist, 8 mid_hip

A frame of keypoints is a (9, 3) array [m] in the world frame; a missing keypoint is a row of
NaN. `BodyModel.capsules(keypoints)` builds the parts

    head, torso, r_upper_arm, r_forearm, r_hand, l_upper_arm, l_forearm, l_hand

and leaves out (never guesses) any part whose keypoints are missing; `missing_parts` says which.
Hands are not in BODY_25's first nine points: each hand extends from its wrist along the
forearm direction; when elbow and wrist (nearly) coincide (forearm shorter than
`MIN_FOREARM` = 0.02 m) that direction is unknown and the hand is reported missing rather
than shrunk to a sphere at the wrist.

Radii and lengths (defaults, for an adult of stature ~1.75 m; all scale with `scale`):
segment proportions after Drillis & Contini (1966) as tabulated by Winter, "Biomechanics and
Motor Control of Human Movement": hand length 0.108 H (~0.19 m), forearm 0.146 H, upper arm
0.186 H. Girths from anthropometric surveys (ANSUR II means, rounded up): upper arm
circumference ~0.31 m (radius 0.05 m), forearm ~0.27 m (0.045 m), hand breadth ~0.09 m
(0.045 m, capsule length 0.10 m beyond the wrist so it reaches the fingertips), head breadth
~0.155 m and length ~0.20 m (radius 0.12 m around the neck-nose axis), chest depth ~0.25 m
(torso radius 0.15 m around the neck-hip axis).

Anthropometric ranges (`STATURE_RANGE`, `SEGMENT_RATIOS`, `segment_length_range`): the
keypoint-to-keypoint distances of the rigid segments, as fractions of stature H, for the
people the estimate is stated for (statures 1.50-2.00 m). Means after Drillis & Contini
(Winter's table: upper arm 0.186 H, forearm 0.146 H, biacromial half-width ~0.13 H, shoulder to
hip ~0.29 H, neck keypoint to nose ~0.115 H), widened by about +15 % for individual
proportions and -35 % for where a keypoint detector puts a joint (recorded OpenPose upper arms
are as short as 0.21 m). The perception filter uses them to
judge whether a sighting can belong to a body (`proact.perception.bodyprior`) and to bound
where an unseen keypoint can be.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.errors import BodyModelError
from proact.geometry import Capsules

__all__ = [
    "KEYPOINTS",
    "MIN_FOREARM",
    "PARTS",
    "SEGMENT_RATIOS",
    "STATURE_RANGE",
    "BodyModel",
    "keypoint_index",
    "segment_length_range",
]

MIN_FOREARM = 0.02  # [m] shorter elbow-wrist distances give no hand direction

KEYPOINTS: tuple[str, ...] = (
    "nose",
    "neck",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "mid_hip",
)
PARTS: tuple[str, ...] = (
    "head",
    "torso",
    "r_upper_arm",
    "r_forearm",
    "r_hand",
    "l_upper_arm",
    "l_forearm",
    "l_hand",
)
_K = {n: i for i, n in enumerate(KEYPOINTS)}

STATURE_RANGE: tuple[float, float] = (1.50, 2.00)  # [m] people the anthropometric ranges cover
# Rigid segments of the keypoint skeleton: (lo, hi) keypoint distance as a fraction of stature.
SEGMENT_RATIOS: dict[tuple[str, str], tuple[float, float]] = {
    ("neck", "nose"): (0.08, 0.14),
    ("neck", "r_shoulder"): (0.06, 0.14),
    ("neck", "l_shoulder"): (0.06, 0.14),
    ("neck", "mid_hip"): (0.22, 0.34),
    ("r_shoulder", "r_elbow"): (0.12, 0.21),
    ("r_elbow", "r_wrist"): (0.10, 0.17),
    ("l_shoulder", "l_elbow"): (0.12, 0.21),
    ("l_elbow", "l_wrist"): (0.10, 0.17),
}


def segment_length_range(
    a: str, b: str, statures: tuple[float, float] = STATURE_RANGE
) -> tuple[float, float]:
    """(shortest, longest) distance [m] between keypoints `a` and `b` of one rigid segment
    (`SEGMENT_RATIOS`, either order) over people of statures in `statures` [m]."""
    ratio = SEGMENT_RATIOS.get((a, b)) or SEGMENT_RATIOS.get((b, a))
    if ratio is None:
        raise BodyModelError(
            f"{a!r}-{b!r} is not a rigid segment; segments: {list(SEGMENT_RATIOS)}"
        )
    return ratio[0] * statures[0], ratio[1] * statures[1]


# Keypoints each part is built from.
_PART_KEYPOINTS: dict[str, tuple[str, ...]] = {
    "head": ("neck", "nose"),
    "torso": ("neck", "mid_hip"),
    "r_upper_arm": ("r_shoulder", "r_elbow"),
    "r_forearm": ("r_elbow", "r_wrist"),
    "r_hand": ("r_elbow", "r_wrist"),
    "l_upper_arm": ("l_shoulder", "l_elbow"),
    "l_forearm": ("l_elbow", "l_wrist"),
    "l_hand": ("l_elbow", "l_wrist"),
}


# Rows of the keypoint array giving each part's axis ends a, b (PARTS order); hands start at
# the wrist and get their far end in `segments`.
_SEG_A = np.array(
    [
        _K[n]
        for n in (
            "neck",
            "neck",
            "r_shoulder",
            "r_elbow",
            "r_wrist",
            "l_shoulder",
            "l_elbow",
            "l_wrist",
        )
    ]
)
_SEG_B = np.array(
    [
        _K[n]
        for n in (
            "nose",
            "mid_hip",
            "r_elbow",
            "r_wrist",
            "r_wrist",
            "l_elbow",
            "l_wrist",
            "l_wrist",
        )
    ]
)
_WRISTS = np.array([_K["r_wrist"], _K["l_wrist"]])
_ELBOWS = np.array([_K["r_elbow"], _K["l_elbow"]])
_HANDS = np.array([PARTS.index("r_hand"), PARTS.index("l_hand")])


def keypoint_index(name: str) -> int:
    """Row of keypoint `name` in a (9, 3) keypoint array."""
    try:
        return _K[name]
    except KeyError:
        raise BodyModelError(f"unknown keypoint {name!r}; keypoints are {KEYPOINTS}") from None


@dataclass(frozen=True)
class BodyModel:
    """Capsule radii [m] and hand length [m] of one person; `scale` multiplies all of them."""

    head_radius: float = 0.12
    torso_radius: float = 0.15
    upper_arm_radius: float = 0.05
    forearm_radius: float = 0.045
    hand_radius: float = 0.045
    hand_length: float = 0.10  # wrist to the far end of the hand capsule's axis
    head_axis_start: float = 0.35  # head axis starts this fraction of the way from neck to nose
    scale: float = 1.0

    def __post_init__(self) -> None:
        for name in (
            "head_radius",
            "torso_radius",
            "upper_arm_radius",
            "forearm_radius",
            "hand_radius",
            "hand_length",
            "scale",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise BodyModelError(f"BodyModel: {name} must be positive, got {v}")
        if not (np.isfinite(self.head_axis_start) and 0.0 <= self.head_axis_start < 1.0):
            raise BodyModelError(
                f"BodyModel: head_axis_start must be in [0, 1), got {self.head_axis_start}"
            )

    @cached_property
    def radii(self) -> NDArray[np.float64]:
        """Capsule radii (8,) [m] in `PARTS` order (read-only)."""
        r = np.array([self.radius(p) for p in PARTS])
        r.flags.writeable = False
        return r

    def radius(self, part: str) -> float:
        """Capsule radius [m] of `part`."""
        table = {
            "head": self.head_radius,
            "torso": self.torso_radius,
            "r_upper_arm": self.upper_arm_radius,
            "l_upper_arm": self.upper_arm_radius,
            "r_forearm": self.forearm_radius,
            "l_forearm": self.forearm_radius,
            "r_hand": self.hand_radius,
            "l_hand": self.hand_radius,
        }
        if part not in table:
            raise BodyModelError(f"unknown body part {part!r}; parts are {PARTS}")
        return table[part] * self.scale

    @staticmethod
    def _check(keypoints: ArrayLike) -> NDArray[np.float64]:
        k = np.asarray(keypoints, dtype=np.float64)
        if k.shape != (len(KEYPOINTS), 3):
            raise BodyModelError(
                f"keypoints must have shape ({len(KEYPOINTS)}, 3) in the order {KEYPOINTS}; "
                f"got {k.shape}"
            )
        bad = ~np.isfinite(k).all(axis=1)
        if bad.any():  # one missing value makes the whole keypoint missing (NaN, never inf)
            k = k.copy()
            k[bad] = np.nan
        return k

    def missing_parts(self, keypoints: ArrayLike) -> tuple[str, ...]:
        """Parts that cannot be built: a keypoint they need is missing (NaN/inf), or, for a
        hand, the forearm is too short to give its direction. Exactly the parts `capsules`
        leaves out."""
        a, _, _ = self.segments(keypoints)
        ok = np.isfinite(a[:, 0]).tolist()
        return tuple(p for p, good in zip(PARTS, ok, strict=True) if not good)

    def segments(
        self, keypoints: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Axis end points a, b (8, 3) and radii (8,) of every part in `PARTS` order.

        Rows of parts that cannot be built are NaN.
        """
        k = self._check(keypoints)
        a = k[_SEG_A]
        b = k[_SEG_B]  # hands: the wrist, extended below
        a[0] += self.head_axis_start * (b[0] - a[0])
        fore = k[_WRISTS] - k[_ELBOWS]  # (2, 3)
        length = np.sqrt(np.vecdot(fore, fore))
        # Unknown direction (missing point or too short a forearm) -> NaN hand.
        direction = fore / np.where(length >= MIN_FOREARM, length, np.nan)[:, None]
        b[_HANDS] += (self.hand_length * self.scale) * direction
        r = self.radii.copy()
        bad = np.isnan(a[:, 0] + b[:, 0])  # NaN in any coordinate reaches every coordinate
        a[bad] = np.nan
        b[bad] = np.nan
        return a, b, r

    def capsules(self, keypoints: ArrayLike) -> Capsules:
        """Named capsules of every part that can be built from `keypoints` (9, 3) [m]."""
        a, b, r = self.segments(keypoints)
        ok = np.isfinite(a[:, 0])
        if ok.all():
            return Capsules(a, b, r, PARTS)
        names = tuple(p for p, good in zip(PARTS, ok.tolist(), strict=True) if good)
        return Capsules(a[ok], b[ok], r[ok], names)

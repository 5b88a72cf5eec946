"""Keypoints -> body capsules: a standard pose, missing keypoints, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from proact.errors import BodyModelError
from proact.geometry import point_segment_distance
from proact.human.body import KEYPOINTS, MIN_FOREARM, PARTS, BodyModel, keypoint_index

# A worker across the table (+x), facing -x, arms forward; BODY_25 upper-body order.
POSE = np.array(
    [
        [0.80, 0.00, 0.62],  # nose
        [0.85, 0.00, 0.45],  # neck
        [0.85, -0.19, 0.43],  # r_shoulder
        [0.70, -0.25, 0.20],  # r_elbow
        [0.45, -0.22, 0.15],  # r_wrist
        [0.85, 0.19, 0.43],  # l_shoulder
        [0.70, 0.25, 0.20],  # l_elbow
        [0.45, 0.22, 0.15],  # l_wrist
        [0.88, 0.00, -0.05],  # mid_hip
    ]
)

# Which parts each keypoint is needed by.
NEEDED_BY = {
    "nose": {"head"},
    "neck": {"head", "torso"},
    "r_shoulder": {"r_upper_arm"},
    "r_elbow": {"r_upper_arm", "r_forearm", "r_hand"},
    "r_wrist": {"r_forearm", "r_hand"},
    "l_shoulder": {"l_upper_arm"},
    "l_elbow": {"l_upper_arm", "l_forearm", "l_hand"},
    "l_wrist": {"l_forearm", "l_hand"},
    "mid_hip": {"torso"},
}


def test_keypoint_order_is_body25() -> None:
    assert KEYPOINTS[:2] == ("nose", "neck") and KEYPOINTS[8] == "mid_hip"
    assert keypoint_index("l_wrist") == 7
    with pytest.raises(BodyModelError, match="unknown keypoint"):
        keypoint_index("r_knee")


def test_standard_pose_gives_all_parts_on_the_right_segments() -> None:
    """All 8 parts, named in PARTS order; arms on shoulder-elbow-wrist; each hand extends
    hand_length beyond its wrist along the forearm; head from 35 % neck->nose to the nose."""
    body = BodyModel()
    caps = body.capsules(POSE)
    assert caps.names == PARTS and body.missing_parts(POSE) == ()
    k = {n: POSE[i] for i, n in enumerate(KEYPOINTS)}
    np.testing.assert_allclose(caps.a[caps.index("r_upper_arm")], k["r_shoulder"])
    np.testing.assert_allclose(caps.b[caps.index("r_forearm")], k["r_wrist"])
    np.testing.assert_allclose(caps.a[caps.index("torso")], k["neck"])
    np.testing.assert_allclose(caps.b[caps.index("torso")], k["mid_hip"])
    np.testing.assert_allclose(
        caps.a[caps.index("head")], k["neck"] + 0.35 * (k["nose"] - k["neck"])
    )
    for side in "rl":
        h = caps.index(f"{side}_hand")
        fore = k[f"{side}_wrist"] - k[f"{side}_elbow"]
        np.testing.assert_allclose(caps.a[h], k[f"{side}_wrist"])
        np.testing.assert_allclose(
            caps.b[h], k[f"{side}_wrist"] + 0.10 * fore / np.linalg.norm(fore), atol=1e-15
        )
    np.testing.assert_allclose(caps.radius, [0.12, 0.15, 0.05, 0.045, 0.045, 0.05, 0.045, 0.045])


def test_scale_multiplies_radii_and_hand_length() -> None:
    caps = BodyModel(scale=1.2).capsules(POSE)
    np.testing.assert_allclose(caps.radius, 1.2 * BodyModel().capsules(POSE).radius)
    h = caps.index("l_hand")
    assert np.linalg.norm(caps.b[h] - caps.a[h]) == pytest.approx(0.12)


@pytest.mark.parametrize("name", KEYPOINTS)
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_missing_keypoint_removes_exactly_the_parts_that_need_it(name: str, bad: float) -> None:
    """NaN or inf in one keypoint: missing_parts lists exactly its parts; capsules() omits
    them and every other capsule is unchanged and finite."""
    body = BodyModel()
    kp = POSE.copy()
    kp[keypoint_index(name)] = [0.5, bad, 0.1]
    assert set(body.missing_parts(kp)) == NEEDED_BY[name]
    caps = body.capsules(kp)
    full = body.capsules(POSE)
    assert caps.names == tuple(p for p in PARTS if p not in NEEDED_BY[name])
    assert np.isfinite(caps.a).all() and np.isfinite(caps.b).all()
    for i, part in enumerate(caps.names or ()):
        np.testing.assert_array_equal(caps.a[i], full.a[full.index(part)])


def test_all_keypoints_missing_gives_no_capsules() -> None:
    body = BodyModel()
    kp = np.full((9, 3), np.nan)
    assert body.missing_parts(kp) == PARTS
    assert len(body.capsules(kp)) == 0


def test_hand_without_direction_is_missing_not_a_sphere() -> None:
    """Elbow and wrist (almost) at one point: the hand's direction is unknown, so r_hand is
    reported missing; the zero-length forearm is still a valid capsule."""
    kp = POSE.copy()
    kp[keypoint_index("r_wrist")] = kp[keypoint_index("r_elbow")] + 0.5 * MIN_FOREARM
    body = BodyModel()
    assert body.missing_parts(kp) == ("r_hand",)
    assert "r_hand" not in (body.capsules(kp).names or ())


def test_segments_rows_are_nan_exactly_for_missing_parts() -> None:
    kp = POSE.copy()
    kp[keypoint_index("mid_hip")] = np.nan
    a, b, r = BodyModel().segments(kp)
    assert a.shape == b.shape == (8, 3) and r.shape == (8,)
    assert np.isnan(a[PARTS.index("torso")]).all()
    assert np.isfinite(np.delete(a, PARTS.index("torso"), axis=0)).all()


def test_capsules_cover_the_keypoint_segments() -> None:
    """Every keypoint a part is built from lies on that part's axis (within the radius)."""
    caps = BodyModel().capsules(POSE)
    for part, pts in (("r_upper_arm", ("r_shoulder", "r_elbow")), ("torso", ("neck", "mid_hip"))):
        i = caps.index(part)
        for name in pts:
            d = point_segment_distance(POSE[keypoint_index(name)], caps.a[i], caps.b[i])
            assert d == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("shape", [(8, 3), (9, 2), (9,), (2, 9, 3)])
def test_wrong_shape_raises(shape: tuple[int, ...]) -> None:
    body = BodyModel()
    for call in (body.capsules, body.missing_parts, body.segments):
        with pytest.raises(BodyModelError, match=r"keypoints must have shape \(9, 3\)"):
            call(np.zeros(shape))


@pytest.mark.parametrize(
    ("field", "value"),
    [("head_radius", 0.0), ("hand_length", -0.1), ("scale", np.nan), ("head_axis_start", 1.0)],
)
def test_bad_body_model_parameters_raise(field: str, value: float) -> None:
    with pytest.raises(BodyModelError, match=field):
        BodyModel(**{field: value})  # type: ignore[arg-type]


def test_unknown_part_radius_raises() -> None:
    with pytest.raises(BodyModelError, match="unknown body part"):
        BodyModel().radius("tail")

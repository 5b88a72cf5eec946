"""Reader and world placement of the recorded Human_Assembly_Data trials."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.errors import PerceptionError
from proact.human.body import KEYPOINTS, BodyModel, keypoint_index
from proact.human.recorded import (
    RecordedPlacement,
    read_recording,
    rotation_world_camera,
)

DATA = Path(__file__).parents[1] / "data" / "human_assembly"
SHARED = Path(__file__).parents[2] / ".." / "shared" / "data" / "human_assembly_data"
NAN_EXCERPT = DATA / "task3_human2_trial2_rows181-260.txt"
CLEAN_EXCERPT = DATA / "task1_human1_trial1_rows1-120.txt"


def test_excerpts_carry_the_licence_notice() -> None:
    assert "MIT License" in (DATA / "LICENSE").read_text()


def test_reads_excerpt_shape_and_keeps_nan_rows() -> None:
    """0-based file rows 211-212 (excerpt rows 31-32) have NaN right wrist and elbow: kept."""
    rec = read_recording(NAN_EXCERPT)
    assert rec.points_cam.shape == (80, 6, 3)
    nan_frames = np.flatnonzero(np.isnan(rec.point("r_wrist")).any(axis=1))
    assert nan_frames.tolist() == [31, 32]
    assert np.isnan(rec.point("r_elbow")[[31, 32]]).all()
    assert np.isfinite(rec.point("l_wrist")).all()


def test_zero_triples_become_nan() -> None:
    """The all-zero right shoulder of Task3/Human2/trial2 is OpenPose's 'not detected': NaN."""
    rec = read_recording(NAN_EXCERPT)
    assert rec.zero_points == 80
    assert np.isnan(rec.point("r_shoulder")).all()


def test_rotation_is_proper_and_maps_camera_axes_for_a_worker_facing_minus_x() -> None:
    R = rotation_world_camera()
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 0], [0, -1, 0], atol=1e-12)  # camera x = worker's left = -y
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-12)  # camera y = down
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)  # depth = away from the robot


def test_camera_pitch_tilts_the_optical_axis_down() -> None:
    R = rotation_world_camera(camera_pitch=0.3)
    np.testing.assert_allclose(R[:, 2], [np.cos(0.3), 0, -np.sin(0.3)], atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_world_keypoints_are_anatomically_placed() -> None:
    """Neck at the placement; right side on +y; hands in front (-x) of and below the shoulders;
    head above the neck and hip below it; segment lengths preserved by the rigid transform."""
    rec = read_recording(CLEAN_EXCERPT)
    place = RecordedPlacement(neck=(0.8, 0.1, 0.5))
    kp = rec.to_world(place)
    assert kp.shape == (80 + 40, len(KEYPOINTS), 3)
    k = {n: kp[:, keypoint_index(n)] for n in KEYPOINTS}
    np.testing.assert_allclose(np.median(k["neck"], axis=0), [0.8, 0.1, 0.5], atol=1e-12)
    assert (k["r_shoulder"][:, 1] > k["l_shoulder"][:, 1]).all()
    assert (k["r_wrist"][:, 0] < k["r_shoulder"][:, 0]).mean() > 0.9
    assert (k["r_wrist"][:, 2] < k["r_shoulder"][:, 2]).all()
    assert (k["nose"][:, 2] > k["neck"][:, 2]).all()
    assert (k["nose"][:, 0] < k["neck"][:, 0]).all()  # the face looks toward the robot
    hip_drop = k["neck"][:, 2] - k["mid_hip"][:, 2]
    np.testing.assert_allclose(hip_drop, (0.818 - 0.530) * 1.75)
    fore_cam = np.linalg.norm(rec.point("r_wrist") - rec.point("r_elbow"), axis=1)
    fore_world = np.linalg.norm(k["r_wrist"] - k["r_elbow"], axis=1)
    np.testing.assert_allclose(fore_world, fore_cam, atol=1e-12)
    assert len(BodyModel().capsules(kp[0])) == 8


def test_derived_keypoints_are_nan_when_a_shoulder_is_missing() -> None:
    """Nothing is invented: a NaN shoulder makes neck, nose and mid_hip NaN, and NaN rows stay."""
    kp = read_recording(NAN_EXCERPT).to_world()
    for name in ("neck", "nose", "mid_hip", "r_shoulder"):
        assert np.isnan(kp[:, keypoint_index(name)]).all()
    assert np.isnan(kp[[31, 32], keypoint_index("r_wrist")]).all()
    assert np.isfinite(kp[:, keypoint_index("l_wrist")]).all()
    # The seen left shoulder is still placed half a shoulder width to the worker's left.
    assert np.median(kp[:, keypoint_index("l_shoulder"), 1]) == pytest.approx(-0.175)


@pytest.mark.parametrize(
    ("text", "what"),
    [
        ("1 2 3\n", "line 1: expected 18 values"),
        ("0.1 " * 18 + "\n" + "0.1 " * 17 + "x\n", "line 2: not a number"),
        ("", "no data rows"),
        ("inf " * 18 + "\n", "infinite"),
    ],
)
def test_malformed_files_raise_perception_error_naming_the_file(
    tmp_path: Path, text: str, what: str
) -> None:
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(PerceptionError) as err:
        read_recording(path)
    assert str(path) in str(err.value)
    assert what in str(err.value)


def test_missing_file_raises() -> None:
    with pytest.raises(PerceptionError, match="file not found"):
        read_recording(DATA / "nope.txt")


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/data/human_assembly_data not present")
def test_every_shared_recording_reads_and_places() -> None:
    """All 20 trials read; the shared NaN file has NaN exactly at 0-based rows 211-212."""
    files = sorted(SHARED.glob("Task*/Human*/trial*.txt"))
    assert len(files) == 20
    for f in files:
        kp = read_recording(f).to_world()
        assert kp.shape[1:] == (9, 3)
        assert not np.isinf(kp).any()
    kp = read_recording(SHARED / "Task3" / "Human2" / "trial2.txt").to_world()
    bad = np.flatnonzero(np.isnan(kp[:, keypoint_index("r_wrist")]).any(axis=1))
    assert bad.tolist() == [211, 212]

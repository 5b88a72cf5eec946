"""Recorded human motion (the Human_Assembly_Data format) placed in the world frame.

The recordings (Intel RealSense D415 + OpenPose, `../shared/data/human_assembly_data`, MIT
licence) are text files of T rows x 18 whitespace-separated floats [m] in the camera frame:

    left wrist xyz, right wrist xyz, left elbow xyz, right elbow xyz,
    left shoulder xyz, right shoulder xyz

Camera frame (as the data show): x to the image right (= the worker's left, the camera faces
the worker), y down, z = depth away from the camera (toward the worker). Frame rate is not
stated; 30 Hz (the camera's usual rate) is the default.

Faults are kept, never repaired: NaN stays NaN, and an exact (0, 0, 0) triple (OpenPose's "not
detected", e.g. the right shoulder of Task3/Human2/trial2) becomes NaN. Glitches (jumps of
0.1-0.3 m) are left in: rejecting them is the perception filter's job.

`Recording.to_world(placement)` gives (T, 9, 3) keypoints in `proact.human.body.KEYPOINTS`
order in the world frame (base_link, z up; the worker across the table on +x, facing -x):

- rotation: camera x -> worker's left, camera y -> down, camera z -> the worker's backward
  direction (for a worker facing -x: x_cam -> -y, y_cam -> -z, z_cam -> +x), optionally
  after a camera pitch (a camera tilted down by `camera_pitch` [rad]);
- translation: the trial's median neck (shoulder midpoint) is put at `placement.neck`.

The three keypoints the recording lacks are derived from the shoulders with anthropometric
offsets (fractions of stature H, Drillis & Contini 1966 as tabulated by Winter, "Biomechanics
and Motor Control of Human Movement", Fig. 4.1):

- neck = midpoint of the shoulders (OpenPose's neck lies between the shoulders);
- mid_hip = neck - (0.818 - 0.530) H up (shoulder height 0.818 H, hip joint 0.530 H:
  0.50 m for H = 1.75 m), straight below the neck;
- nose = neck + (0.910 - 0.818) H up + 0.045 H forward (nose height ~0.91 H; the nose is
  ~0.08 m in front of the shoulder line for H = 1.75 m).

A derived keypoint is NaN whenever a shoulder it needs is NaN in that frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from proact.config import Config
from proact.errors import PerceptionError
from proact.human.body import KEYPOINTS

__all__ = [
    "MAX_RANGE",
    "RECORDED_COLUMNS",
    "RecordedPlacement",
    "Recording",
    "check_metres",
    "derive_body_keypoints",
    "read_recording",
    "rotation_world_camera",
]

FloatArray = NDArray[np.float64]

# The file's six points, in file order.
RECORDED_COLUMNS: tuple[str, ...] = (
    "l_wrist",
    "r_wrist",
    "l_elbow",
    "r_elbow",
    "l_shoulder",
    "r_shoulder",
)

# Anthropometric fractions of stature (see module docstring).
SHOULDER_HEIGHT = 0.818
HIP_HEIGHT = 0.530
NOSE_HEIGHT = 0.910
NOSE_FORWARD = 0.045


class RecordedPlacement(Config):
    """Where a recording is put in the world frame.

    `neck` [m]: world position of the trial's median neck; default: over the simulated
    worker's mid-hip (`proact.human.worker`: x = 1.50 m, centred) at its neck height, 0.48 m
    above the table top (stature 1.75 m at a 0.95 m bench). The recorded wrists then sit
    ~0.13 m in front of and ~0.34 m below the shoulders, as in the recording.
    `facing_yaw` [rad]: heading of the worker's forward direction (pi: facing -x, toward the
    robot). `camera_pitch` [rad]: how far the camera looks down (0: horizontal).
    `stature` [m]: H for the derived nose/neck/mid_hip offsets. `fps` [Hz]: frame rate.
    """

    neck: tuple[float, float, float] = (1.50, 0.0, 0.48)
    facing_yaw: float = float(np.pi)
    camera_pitch: float = Field(0.0, ge=-np.pi / 2, le=np.pi / 2)
    stature: float = Field(1.75, gt=1.0, lt=2.5)
    fps: float = Field(30.0, gt=0.0)


def rotation_world_camera(
    facing_yaw: float = float(np.pi), camera_pitch: float = 0.0
) -> FloatArray:
    """R_world_cam (3, 3) for a camera in front of a worker whose forward has heading `facing_yaw`.

    The camera looks at the worker (its z axis = the worker's backward direction, tilted down
    by `camera_pitch`), its x axis is the worker's left and its y axis points down.
    """
    fwd = np.array([np.cos(facing_yaw), np.sin(facing_yaw), 0.0])  # worker's forward
    up = np.array([0.0, 0.0, 1.0])
    left = np.cross(up, fwd)
    back = -fwd
    # Untilted camera axes in the world: x = left, y = down, z = back.
    R = np.column_stack([left, -up, back])
    # Pitch the camera down about its own x axis: z turns toward -up.
    c, s = np.cos(camera_pitch), np.sin(camera_pitch)
    R_tilt = np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])
    return np.asarray(R @ R_tilt)


def derive_body_keypoints(
    r_shoulder: FloatArray,
    l_shoulder: FloatArray,
    *,
    up: FloatArray,
    forward: FloatArray,
    stature: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Nose, neck and mid_hip (each (T, 3)) from the shoulders (T, 3) [world frame].

    `up` and `forward` (3,) are unit vectors. NaN shoulders give NaN results.
    """
    neck = 0.5 * (r_shoulder + l_shoulder)
    mid_hip = neck - (SHOULDER_HEIGHT - HIP_HEIGHT) * stature * up
    nose = neck + (NOSE_HEIGHT - SHOULDER_HEIGHT) * stature * up + NOSE_FORWARD * stature * forward
    return nose, neck, mid_hip


@dataclass(frozen=True)
class Recording:
    """One recorded trial: `points_cam` (T, 6, 3) [m] in file order (`RECORDED_COLUMNS`)."""

    points_cam: FloatArray
    path: Path | None = None
    zero_points: int = 0  # how many exact (0,0,0) triples were turned into NaN

    def __len__(self) -> int:
        return int(self.points_cam.shape[0])

    def times(self, fps: float = 30.0) -> FloatArray:
        """Frame times (T,) [s] from 0 at `fps` [Hz]."""
        return np.arange(len(self)) / fps

    def point(self, name: str) -> FloatArray:
        """(T, 3) camera-frame track of one of `RECORDED_COLUMNS`."""
        return self.points_cam[:, RECORDED_COLUMNS.index(name)]

    def to_world(self, placement: RecordedPlacement | None = None) -> FloatArray:
        """(T, 9, 3) world-frame keypoints in `KEYPOINTS` order (see module docstring)."""
        placement = placement or RecordedPlacement()
        R = rotation_world_camera(placement.facing_yaw, placement.camera_pitch)
        pts = self.points_cam @ R.T  # (T, 6, 3), rotated, not yet translated
        fwd = np.array([np.cos(placement.facing_yaw), np.sin(placement.facing_yaw), 0.0])
        up = np.array([0.0, 0.0, 1.0])
        left = np.cross(up, fwd)
        ls, rs = pts[:, 4], pts[:, 5]
        neck_track = 0.5 * (ls + rs)
        ok = np.isfinite(neck_track).all(axis=1)
        if ok.any():
            anchor = np.median(neck_track[ok], axis=0)
        else:
            # No frame with both shoulders: anchor on the seen shoulder, half a typical
            # shoulder width (0.2 x stature) to the side. Only the placement uses this; the
            # missing keypoints stay NaN.
            half = 0.1 * placement.stature
            cand = np.concatenate([ls - half * left, rs + half * left])
            good = np.isfinite(cand).all(axis=1)
            if not good.any():
                raise PerceptionError(
                    f"{self.path or '<recording>'}: no shoulder is ever seen; cannot place it"
                )
            anchor = np.median(cand[good], axis=0)
        shift = np.asarray(placement.neck, dtype=float) - anchor
        pts = pts + shift
        nose, neck, mid_hip = derive_body_keypoints(
            pts[:, 5], pts[:, 4], up=up, forward=fwd, stature=placement.stature
        )
        out = np.empty((len(self), len(KEYPOINTS), 3))
        rows = {
            "nose": nose,
            "neck": neck,
            "r_shoulder": pts[:, 5],
            "r_elbow": pts[:, 3],
            "r_wrist": pts[:, 1],
            "l_shoulder": pts[:, 4],
            "l_elbow": pts[:, 2],
            "l_wrist": pts[:, 0],
            "mid_hip": mid_hip,
        }
        for i, name in enumerate(KEYPOINTS):
            out[:, i] = rows[name]
        return out


# [m] no coordinate of a person seen by a depth camera is farther than this from the camera.
MAX_RANGE = 10.0


def check_metres(points: FloatArray, source: str | Path) -> None:
    """Raise `PerceptionError` naming `source` if any finite coordinate of `points` (any shape,
    [m]) exceeds `MAX_RANGE` in magnitude: millimetres (values in the hundreds), or garbage
    such as 1e300, would otherwise run and report distances of hundreds of metres."""
    finite = np.abs(points[np.isfinite(points)])
    if finite.size == 0:
        return
    big = float(finite.max())
    if big > MAX_RANGE:
        hint = (
            " (it looks like millimetres: divide by 1000)"
            if 100.0 <= big <= 1e5 and float(np.median(finite)) > MAX_RANGE
            else ""
        )
        raise PerceptionError(
            f"{source}: a coordinate of {big:.4g} m, beyond the {MAX_RANGE:.0f} m a camera sees; "
            f"coordinates must be in metres{hint}"
        )


def read_recording(path: str | Path) -> Recording:
    """Read a T x 18 Human_Assembly_Data file [m]; malformed files raise `PerceptionError`
    naming the file (and line): not text, wrong column count, not numbers, no rows, infinite
    values, coordinates beyond `MAX_RANGE` (e.g. millimetres)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PerceptionError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PerceptionError(f"{path}: cannot read file ({exc})") from None
    rows: list[list[float]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 18:
            raise PerceptionError(
                f"{path}: line {lineno}: expected 18 values (6 points x xyz), got {len(fields)}"
            )
        try:
            rows.append([float(f) for f in fields])
        except ValueError:
            raise PerceptionError(f"{path}: line {lineno}: not a number in {line[:60]!r}") from None
    if not rows:
        raise PerceptionError(f"{path}: no data rows")
    pts = np.asarray(rows, dtype=np.float64).reshape(-1, 6, 3)
    if np.isinf(pts).any():
        raise PerceptionError(f"{path}: contains infinite values")
    check_metres(pts, path)
    zero = (pts == 0.0).all(axis=2)
    pts[zero] = np.nan
    return Recording(pts, path, int(zero.sum()))

"""Write `openpose_task1/`: OpenPose-style JSON frames made from task1_human1_trial1_rows1-120.txt.

    python tests/data/human_assembly/make_openpose.py

Every 10th row of the recording, placed in the world frame by `Recording.to_world()` (default
placement), is seen by a camera at `camera.json`'s pose `T_world_cam` (0.5 m in front of the
robot base, 0.9 m up, looking at the worker, tilted 0.3 rad down) and written as one OpenPose
BODY_25 file per frame: `pose_keypoints_3d` in millimetres (x, y, z, score) and
`pose_keypoints_2d` in pixels (u, v, score) through `camera.json`'s intrinsics. Slots 9-24
are zero (undetected). In frame 4 the left wrist is scored 0.05 (below the reader's 0.1: an
occlusion). `camera.json` also holds `depth` [m]: each keypoint's median camera depth, the
per-keypoint depth to back-project the 2-D keypoints with.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from proact.human.recorded import read_recording, rotation_world_camera

HERE = Path(__file__).parent
OUT = HERE / "openpose_task1"


def main() -> None:
    world = read_recording(HERE / "task1_human1_trial1_rows1-120.txt").to_world()[::10]
    T = np.eye(4)
    T[:3, :3] = rotation_world_camera(float(np.pi), 0.3)
    T[:3, 3] = [0.5, 0.0, 0.9]
    fx, fy, cx, cy = 615.0, 615.0, 320.0, 240.0
    cam = (world - T[:3, 3]) @ T[:3, :3]  # (T, 9, 3) camera frame [m]
    OUT.mkdir(exist_ok=True)
    for i, P in enumerate(cam):
        score = np.full(9, 0.9)
        if i == 4:
            score[7] = 0.05
        k3 = np.zeros((25, 4))
        k3[:9, :3] = np.round(P * 1000.0, 3)
        k3[:9, 3] = score
        k2 = np.zeros((25, 3))
        k2[:9, 0] = np.round(fx * P[:, 0] / P[:, 2] + cx, 3)
        k2[:9, 1] = np.round(fy * P[:, 1] / P[:, 2] + cy, 3)
        k2[:9, 2] = score
        doc = {
            "version": 1.3,
            "people": [
                {
                    "person_id": [-1],
                    "pose_keypoints_2d": k2.ravel().tolist(),
                    "pose_keypoints_3d": k3.ravel().tolist(),
                }
            ],
        }
        (OUT / f"task1_{i:012d}_keypoints.json").write_text(json.dumps(doc) + "\n")
    calib = {
        "intrinsics": {"fx": fx, "fy": fy, "cx": cx, "cy": cy},
        "T_world_cam": T.tolist(),
        "depth": np.round(np.median(cam[:, :, 2], axis=0), 4).tolist(),
    }
    (OUT / "camera.json").write_text(json.dumps(calib, indent=1) + "\n")


if __name__ == "__main__":
    main()

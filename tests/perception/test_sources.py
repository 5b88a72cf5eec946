"""Keypoint sources: simulated sensor statistics, recorded replay, OpenPose JSON parsing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from proact.config import config_from_mapping
from proact.errors import ConfigError, PerceptionError
from proact.human.recorded import RecordedPlacement, read_recording, rotation_world_camera
from proact.perception.sources import (
    CameraIntrinsics,
    RawFrame,
    RecordedSource,
    SensorConfig,
    SimulatedSensor,
    read_openpose_json,
    read_openpose_sequence,
)

DATA = Path(__file__).parents[1] / "data" / "human_assembly"
TRUTH = np.arange(27, dtype=float).reshape(9, 3) / 30.0


def collect(cfg: SensorConfig, seed: int, duration: float = 60.0, dt: float = 0.01):
    rng = np.random.default_rng(seed)
    sensor = SimulatedSensor(cfg, rng, keep_history=True)
    frames: list[RawFrame] = []
    t = 0.0
    for i in range(int(duration / dt)):
        t = i * dt
        frames.extend(sensor.observe(t, TRUTH))
    return sensor, frames


def test_perfect_sensor_returns_the_truth_at_the_frame_rate() -> None:
    _, frames = collect(SensorConfig.perfect(), 0, duration=2.0)
    assert 59 <= len(frames) <= 61
    for f in frames:
        np.testing.assert_array_equal(f.keypoints, TRUTH)
        assert f.arrival == f.stamp
    stamps = np.array([f.stamp for f in frames])
    np.testing.assert_allclose(np.diff(stamps), 1 / 30, atol=0.011)


def test_sensor_fault_rates_match_the_configuration() -> None:
    """Noise std, latency, drop, occlusion and glitch rates agree with the config (1 minute)."""
    cfg = SensorConfig(
        noise_std=0.02, latency=0.08, latency_jitter=0.01, drop_prob=0.1, miss_prob=0.02,
        miss_mean_frames=3.0, jump_prob=0.01, jump_mean_frames=1.5,
    )  # fmt: skip
    sensor, frames = collect(cfg, 1)
    hist = sensor.history
    n = len(hist)
    drops = np.mean([h.dropped for h in hist])
    assert abs(drops - 0.1) < 4 * np.sqrt(0.1 * 0.9 / n)
    delivered = sum(not h.dropped for h in hist)
    assert delivered - 5 <= len(frames) <= delivered  # the last few are still in flight
    delays = np.array([f.arrival - f.stamp for f in frames])
    assert abs(delays.mean() - 0.08) < 0.004  # arrival is quantised by the 10 ms tick
    missed = np.array([h.missed for h in hist])
    # Stationary fraction of an on/off chain: p L / (1 + p L) with mean length L.
    expect = 0.02 * 3.0 / (1 + 0.02 * 3.0)
    assert abs(missed.mean() - expect) < 0.01
    by_stamp = {h.stamp: h for h in hist}
    resid, jumps = [], []
    for f in frames:
        h = by_stamp[f.stamp]
        ok = ~h.missed & ~h.jumped
        assert np.isnan(f.keypoints[h.missed]).all()
        resid.append(f.keypoints[ok] - TRUTH[ok])
        if h.jumped.any():
            jumps.extend(np.linalg.norm(f.keypoints[h.jumped] - TRUTH[h.jumped], axis=1))
    r = np.concatenate(resid)
    assert abs(r.std() - 0.02) < 0.001
    assert 0.1 - 0.08 < min(jumps) and max(jumps) < 0.3 + 0.1
    jumped = np.array([h.jumped for h in hist])
    assert 0.005 < jumped.mean() < 0.03


def test_sensor_is_deterministic_per_seed() -> None:
    cfg = SensorConfig(jump_prob=0.05, miss_prob=0.05)
    _, a = collect(cfg, 5, duration=5.0)
    _, b = collect(cfg, 5, duration=5.0)
    _, c = collect(cfg, 6, duration=5.0)
    assert [f.stamp for f in a] == [f.stamp for f in b]
    assert all(
        np.array_equal(x.keypoints, y.keypoints, equal_nan=True) for x, y in zip(a, b, strict=True)
    )
    assert not all(
        np.array_equal(x.keypoints, y.keypoints, equal_nan=True) for x, y in zip(a, c, strict=False)
    )


def test_sensor_config_rejects_bad_values() -> None:
    with pytest.raises(ConfigError, match="jump_max"):
        config_from_mapping({"jump_min": 0.3, "jump_max": 0.1}, SensorConfig, source="s.yaml")
    with pytest.raises(ConfigError, match="drop_prob"):
        config_from_mapping({"drop_prob": 1.5}, SensorConfig, source="s.yaml")


def test_recorded_source_replays_frames_in_time_with_latency() -> None:
    kp = read_recording(DATA / "task3_human2_trial2_rows181-260.txt").to_world()
    src = RecordedSource(kp, fps=30.0, latency=0.1)
    assert src.frames_until(0.05) == []
    got = src.frames_until(0.1 + 2 / 30)
    assert [round(f.stamp * 30) for f in got] == [0, 1, 2]
    rest = src.frames_until(100.0)
    assert len(got) + len(rest) == len(kp)
    assert np.isnan(rest[31 - 3].keypoints).any()  # the recorded NaN row is passed on


def test_raw_frame_rejects_wrong_shape() -> None:
    with pytest.raises(PerceptionError, match=r"\(9, 3\)"):
        RawFrame(0.0, np.zeros((6, 3)))


# ------------------------------------------------------------------ OpenPose JSON

INTR = CameraIntrinsics(fx=600.0, fy=610.0, cx=320.0, cy=240.0)


def body25(points: np.ndarray, conf: np.ndarray, width: int) -> list[float]:
    """A flat BODY_25 list with `points` (9, width-1) in the first nine slots."""
    out = np.zeros((25, width))
    out[:9, :-1] = points
    out[:9, -1] = conf
    return out.ravel().tolist()


def write(tmp_path: Path, data: object, name: str = "f_000000000000_keypoints.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return p


def test_3d_keypoints_are_read_scaled_and_transformed(tmp_path: Path) -> None:
    pts = np.random.default_rng(0).uniform(-500, 1500, (9, 3))  # [mm]
    conf = np.full(9, 0.9)
    conf[3] = 0.0  # undetected
    path = write(tmp_path, {"version": 1.3, "people": [
        {"pose_keypoints_3d": body25(pts, conf, 4)}]})  # fmt: skip
    T = np.eye(4)
    T[:3, :3] = rotation_world_camera()
    T[:3, 3] = [1.0, 0.0, 0.5]
    kp = read_openpose_json(path, units_per_metre=1000.0, T_world_cam=T)
    expect = (pts / 1000.0) @ T[:3, :3].T + T[:3, 3]
    ok = np.arange(9) != 3
    np.testing.assert_allclose(kp[ok], expect[ok])
    assert np.isnan(kp[3]).all()


def test_2d_keypoints_are_back_projected_with_depth(tmp_path: Path) -> None:
    """Projecting known camera points and reading them back with their depth recovers them."""
    rng = np.random.default_rng(1)
    P = np.column_stack(
        [rng.uniform(-0.3, 0.3, 9), rng.uniform(-0.3, 0.3, 9), rng.uniform(0.5, 1.2, 9)]
    )
    uv = np.column_stack(
        [INTR.fx * P[:, 0] / P[:, 2] + INTR.cx, INTR.fy * P[:, 1] / P[:, 2] + INTR.cy]
    )
    path = write(tmp_path, {"people": [{"pose_keypoints_2d": body25(uv, np.full(9, 0.8), 3)}]})
    kp = read_openpose_json(path, depth=P[:, 2], intrinsics=INTR)
    np.testing.assert_allclose(kp, P, atol=1e-9)
    depth25 = np.concatenate([P[:, 2], np.ones(16)])
    np.testing.assert_allclose(read_openpose_json(path, depth=depth25, intrinsics=INTR), P)
    flat = read_openpose_json(path, depth=0.8, intrinsics=INTR)
    np.testing.assert_allclose(flat[:, 2], 0.8)


def test_2d_keypoints_with_a_depth_image(tmp_path: Path) -> None:
    """Depth is taken from an aligned depth image (median of valid pixels near each keypoint);
    a keypoint over a hole (0 = no depth) or outside the image is NaN."""
    img = np.full((480, 640), 0.9)
    img[100:120, 200:220] = 0.0  # no depth here
    uv = np.column_stack([np.linspace(50, 600, 9), np.linspace(40, 440, 9)])
    uv[2] = [210.0, 110.0]
    uv[5] = [700.0, 100.0]  # outside
    path = write(tmp_path, {"people": [{"pose_keypoints_2d": body25(uv, np.full(9, 0.8), 3)}]})
    kp = read_openpose_json(path, depth=img, intrinsics=INTR)
    ok = ~np.isin(np.arange(9), [2, 5])
    np.testing.assert_allclose(kp[ok, 2], 0.9)
    np.testing.assert_allclose(kp[ok, 0], (uv[ok, 0] - INTR.cx) / INTR.fx * 0.9)
    assert np.isnan(kp[[2, 5]]).all()


def test_most_confident_person_is_chosen(tmp_path: Path) -> None:
    a, b = np.zeros((9, 3)), np.ones((9, 3))
    path = write(tmp_path, {"people": [
        {"pose_keypoints_3d": body25(a, np.full(9, 0.2), 4)},
        {"pose_keypoints_3d": body25(b, np.full(9, 0.9), 4)},
    ]})  # fmt: skip
    np.testing.assert_allclose(read_openpose_json(path), b)
    np.testing.assert_allclose(read_openpose_json(path, person=0), a)


def test_no_person_gives_all_nan(tmp_path: Path) -> None:
    path = write(tmp_path, {"version": 1.3, "people": []})
    assert np.isnan(read_openpose_json(path)).all()


@pytest.mark.parametrize(
    ("content", "kwargs", "what"),
    [
        ("{not json", {}, "invalid JSON"),
        ({"persons": []}, {}, "'people' list"),
        ([1, 2], {}, "'people' list"),
        ({"people": [{"pose_keypoints_3d": [1, 2, 3]}]}, {}, "keypoints x 4"),
        ({"people": [{"pose_keypoints_3d": ["a"] * 100}]}, {}, "not numbers"),
        ({"people": [{"pose_keypoints_2d": [0.0] * 75}]}, {"depth": 1.0}, "intrinsics"),
        (
            {"people": [{"pose_keypoints_2d": [0.0] * 75}]},
            {"depth": [1.0, 2.0], "intrinsics": INTR},
            "depth",
        ),
        ({"people": [{"pose_keypoints_3d": [0.0] * 100}]}, {"person": 3}, "person 3"),
        ({"people": [7]}, {}, "people[0]"),
        ({"people": [{}]}, {}, "pose_keypoints_3d"),
    ],
)
def test_malformed_openpose_files_name_the_file(
    tmp_path: Path, content: object, kwargs: dict, what: str
) -> None:
    path = write(tmp_path, content)
    with pytest.raises(PerceptionError) as err:
        read_openpose_json(path, **kwargs)
    assert str(path) in str(err.value)
    assert what in str(err.value)


def test_missing_openpose_file(tmp_path: Path) -> None:
    with pytest.raises(PerceptionError, match="file not found"):
        read_openpose_json(tmp_path / "none.json")


def test_openpose_sequence_is_sorted_and_stamped(tmp_path: Path) -> None:
    paths = []
    for i in (2, 0, 1):
        pts = np.full((9, 3), float(i))
        paths.append(
            write(tmp_path, {"people": [{"pose_keypoints_3d": body25(pts, np.ones(9), 4)}]},
                  f"v_{i:012d}_keypoints.json")
        )  # fmt: skip
    frames = read_openpose_sequence(paths, fps=10.0, t0=1.0)
    assert [f.stamp for f in frames] == pytest.approx([1.0, 1.1, 1.2])
    assert [f.keypoints[0, 0] for f in frames] == [0.0, 1.0, 2.0]


def test_recorded_placement_is_a_validated_config() -> None:
    with pytest.raises(ConfigError, match="stature"):
        config_from_mapping({"stature": 3.0}, RecordedPlacement, source="p.yaml")

"""Contract tests that every keypoint source passes (the KeypointSource protocol of sources.py).

Every source (the simulated sensor watching a simulated worker, the recorded-file reader, the
OpenPose JSON reader in 3-D and 2-D + depth) goes through `check_keypoint_source`; the checker
itself is shown to catch each fault it names. Data: small files in tests/data only.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from proact.human.body import KEYPOINTS
from proact.human.recorded import RecordedPlacement
from proact.human.worker import SimulatedWorker
from proact.perception.sources import (
    CameraIntrinsics,
    KeypointSource,
    RawFrame,
    RecordedSource,
    SensorConfig,
    SimulatedSensor,
    SimulatedSource,
    SourceContractError,
    check_keypoint_source,
    read_openpose_sequence,
)

DATA = Path(__file__).parents[1] / "data" / "human_assembly"
OPENPOSE = DATA / "openpose_task1"
K = {n: i for i, n in enumerate(KEYPOINTS)}

# The simulated worker's rest pose, its right hand reaching 0.25 m toward the robot in 2 s.
REST = SimulatedWorker().reset(np.random.default_rng(0)).keypoints


def reach(t: float) -> np.ndarray:
    s = float(np.clip(t / 2.0, 0.0, 1.0))
    s = s * s * (3 - 2 * s)
    k = REST.copy()
    k[K["r_wrist"]] += s * np.array([-0.25, 0.0, 0.05])
    k[K["r_elbow"]] += s * np.array([-0.12, 0.0, 0.03])
    return k


def simulated(config: SensorConfig, seed: int = 3) -> Callable[[], KeypointSource]:
    return lambda: SimulatedSource(SimulatedSensor(config, np.random.default_rng(seed)), reach)


def openpose(two_d: bool, latency: float = 0.0) -> Callable[[], KeypointSource]:
    calib = json.loads((OPENPOSE / "camera.json").read_text())
    paths = sorted(OPENPOSE.glob("*_keypoints.json"))
    if two_d:
        extra = {"depth": calib["depth"], "intrinsics": CameraIntrinsics(**calib["intrinsics"])}
    else:
        extra = {"units_per_metre": 1000.0}
    return lambda: RecordedSource.from_openpose(
        paths, fps=3.0, latency=latency, T_world_cam=calib["T_world_cam"], **extra
    )


FAULTY = SensorConfig(drop_prob=0.1, miss_prob=0.05, jump_prob=0.05, latency_jitter=0.02)

# name: (factory, duration [s], frames delivered in capture order)
SOURCES: dict[str, tuple[Callable[[], KeypointSource], float, bool]] = {
    "simulated_perfect": (simulated(SensorConfig.perfect()), 3.0, True),
    "simulated_default": (simulated(SensorConfig()), 3.0, False),
    "simulated_faulty": (simulated(FAULTY), 3.0, False),
    "recorded_clean": (
        lambda: RecordedSource.from_recording(DATA / "task1_human1_trial1_rows1-120.txt"),
        4.5,
        True,
    ),
    "recorded_nan_rows": (
        lambda: RecordedSource.from_recording(
            DATA / "task3_human2_trial2_rows181-260.txt", latency=0.1
        ),
        3.0,
        True,
    ),
    "recorded_glitches_25hz": (
        lambda: RecordedSource.from_recording(
            DATA / "task5_human2_trial2_rows91-190.txt", RecordedPlacement(fps=25.0)
        ),
        4.5,
        True,
    ),
    "openpose_3d": (openpose(two_d=False), 4.0, True),
    "openpose_2d_depth": (openpose(two_d=True, latency=0.05), 4.0, True),
}


@pytest.fixture(scope="module", params=sorted(SOURCES))
def name(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="module")
def frames(name: str) -> list[RawFrame]:
    make, duration, ordered = SOURCES[name]
    return check_keypoint_source(make, duration=duration, ordered=ordered)


def test_every_source_passes_the_checker(frames: list[RawFrame]) -> None:
    """(9, 3) float64 world-frame metres in KEYPOINTS order, NaN rows for unseen keypoints,
    finite stamps, arrivals in order and never ahead of the clock, same seed/file -> same frames."""
    assert frames


def test_every_source_is_a_keypoint_source(name: str) -> None:
    assert isinstance(SOURCES[name][0](), KeypointSource)


@pytest.mark.parametrize("file_source", [n for n in sorted(SOURCES) if "simulated" not in n])
def test_file_sources_deliver_every_frame_once_at_its_rate(file_source: str) -> None:
    """A file source replays all its frames, stamped t0 + i / fps (the simulated sensor drops
    some by design)."""
    make, duration, ordered = SOURCES[file_source]
    src = make()
    assert isinstance(src, RecordedSource)
    got = check_keypoint_source(make, duration=duration, ordered=ordered)
    assert len(got) == len(src)
    assert [f.stamp for f in got] == [src.stamp(i) for i in range(len(src))]


def test_nan_rows_reach_the_consumer() -> None:
    """Unseen keypoints arrive as NaN rows, never as zeros or partial rows: the recorded
    right shoulder that OpenPose never saw, the occluded OpenPose wrist, sensor occlusions."""
    make, duration, _ = SOURCES["recorded_nan_rows"]
    k = np.stack([f.keypoints for f in check_keypoint_source(make, duration=duration)])
    assert np.isnan(k[:, K["r_shoulder"]]).all()
    for two_d in (False, True):
        f = check_keypoint_source(openpose(two_d), duration=4.0)
        assert np.isnan(f[4].keypoints[K["l_wrist"]]).all()
        assert np.isfinite(f[4].keypoints[K["r_wrist"]]).all()
    k = np.stack(
        [f.keypoints for f in check_keypoint_source(simulated(FAULTY), duration=6, ordered=False)]
    )
    assert np.isnan(k).all(axis=2).any()


def test_openpose_3d_and_2d_readings_of_the_same_frames_agree() -> None:
    """Back-projecting the 2-D keypoints with each keypoint's median depth lands within 10 cm
    of the 3-D keypoints (a wrist moves in depth too), stamps equal: the same frames through
    OpenPose's two outputs."""
    a = check_keypoint_source(openpose(two_d=False), duration=4.0)
    b = check_keypoint_source(openpose(two_d=True), duration=4.0)
    assert [f.stamp for f in a] == [f.stamp for f in b]
    ka = np.stack([f.keypoints for f in a])
    kb = np.stack([f.keypoints for f in b])
    ok = np.isfinite(ka).all(axis=2)
    assert np.max(np.linalg.norm(ka - kb, axis=2)[ok]) < 0.1


def test_openpose_source_replays_read_openpose_sequence() -> None:
    """`RecordedSource.from_openpose` delivers exactly `read_openpose_sequence`'s frames."""
    calib = json.loads((OPENPOSE / "camera.json").read_text())
    paths = sorted(OPENPOSE.glob("*_keypoints.json"))
    want = read_openpose_sequence(
        paths, fps=3.0, T_world_cam=calib["T_world_cam"], units_per_metre=1000.0
    )
    got = openpose(two_d=False)().frames_until(10.0)
    assert [f.stamp for f in got] == [f.stamp for f in want]
    for f, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(f.keypoints, w.keypoints)


# ----------------------------------------------------------- the checker catches each fault


@dataclass
class Broken:
    """A good source whose frames are changed by `change(index, frame)` on the way out."""

    inner: KeypointSource
    change: Callable[[int, RawFrame], RawFrame]
    count: int = 0

    def frames_until(self, t: float) -> list[RawFrame]:
        out = []
        for f in self.inner.frames_until(t):
            out.append(self.change(self.count, f))
            self.count += 1
        return out


GOOD = SOURCES["recorded_clean"][0]


def broken(change: Callable[[int, RawFrame], RawFrame]) -> Callable[[], KeypointSource]:
    return lambda: Broken(GOOD(), change)


def kp(f: RawFrame, k: np.ndarray) -> RawFrame:
    return RawFrame(f.stamp, k, f.arrival)


def single_precision(i: int, f: RawFrame) -> RawFrame:
    g = kp(f, f.keypoints)
    object.__setattr__(g, "keypoints", f.keypoints.astype(np.float32))  # past RawFrame's cast
    return g


def partial_nan(i: int, f: RawFrame) -> RawFrame:
    k = f.keypoints.copy()
    k[K["r_wrist"], 2] = np.nan
    return kp(f, k)


def to_camera(i: int, f: RawFrame) -> RawFrame:
    # world -> a camera 1 m in front of the worker, looking at it (x left, y down, z depth)
    R = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    return kp(f, (f.keypoints - [0.5, 0.0, 0.5]) @ R.T)


def swap(a: str, b: str) -> Callable[[int, RawFrame], RawFrame]:
    def change(i: int, f: RawFrame) -> RawFrame:
        k = f.keypoints.copy()
        k[[K[a], K[b]]] = k[[K[b], K[a]]]
        return kp(f, k)

    return change


def nose_down(i: int, f: RawFrame) -> RawFrame:
    k = f.keypoints.copy()
    k[K["nose"], 2] -= 0.3
    return kp(f, k)


def turned_around(i: int, f: RawFrame) -> RawFrame:
    # the whole body turned by pi about the vertical through its neck (facing +x)
    neck = f.keypoints[K["neck"]]
    return kp(f, (f.keypoints - neck) * [-1.0, -1.0, 1.0] + neck)


def swap_sides(i: int, f: RawFrame) -> RawFrame:
    k = f.keypoints.copy()
    for part in ("shoulder", "elbow", "wrist"):
        k[[K["r_" + part], K["l_" + part]]] = k[[K["l_" + part], K["r_" + part]]]
    return kp(f, k)


class NotASource:
    def frames(self, t: float) -> list[RawFrame]:
        return []


class Unseeded:
    """Draws its noise from a fresh unseeded generator: differs run to run."""

    def __init__(self) -> None:
        self.inner = GOOD()
        self.rng = np.random.default_rng()

    def frames_until(self, t: float) -> list[RawFrame]:
        return [
            kp(f, f.keypoints + self.rng.normal(0, 1e-3, (9, 3)))
            for f in self.inner.frames_until(t)
        ]


@pytest.mark.parametrize(
    ("make", "what"),
    [
        (NotASource, "does not implement KeypointSource"),
        (lambda: RecordedSource(np.zeros((0, 9, 3))), "no frame"),
        (broken(lambda i, f: kp(f, f.keypoints * 1000.0)), "workspace"),  # millimetres
        (broken(single_precision), "float64"),
        (broken(partial_nan), "neither finite nor all NaN"),
        (broken(lambda i, f: kp(f, np.where(f.keypoints > 1.4, np.inf, f.keypoints))), "neither"),
        (broken(to_camera), "neck above mid_hip"),
        (broken(swap_sides), "in front of the neck"),
        (broken(swap("nose", "neck")), "neck to shoulder midpoint"),
        (broken(swap("r_elbow", "r_shoulder")), "shoulder"),
        (broken(nose_down), "nose above neck"),
        (broken(turned_around), "facing the robot"),
        (broken(lambda i, f: kp(f, f.keypoints - [2.0, 0.0, 0.0])), "neck x > 0"),
        (broken(lambda i, f: RawFrame(10.0 - i / 30, f.keypoints, 10.0)), "arrival"),
        (broken(lambda i, f: RawFrame(f.stamp - i / 15, f.keypoints, f.arrival)), "stamp earlier"),
        (
            broken(lambda i, f: RawFrame(f.stamp - i / 15, f.keypoints, f.arrival - i / 15)),
            "arrived before",
        ),
        (broken(lambda i, f: RawFrame(0.0, f.keypoints, f.arrival)), "returned twice"),
        (Unseeded, "not deterministic"),
    ],
)
def test_checker_names_each_fault(make: Callable[[], KeypointSource], what: str) -> None:
    with pytest.raises(SourceContractError, match=what):
        check_keypoint_source(make, duration=4.5)


def test_unordered_stamps_are_allowed_only_when_declared() -> None:
    """The simulated sensor with latency jitter delivers some late frames after newer ones
    (the filter copes); the checker accepts it only with ordered=False."""
    make = simulated(SensorConfig(latency_jitter=0.03), seed=1)
    with pytest.raises(SourceContractError, match="stamp earlier"):
        check_keypoint_source(make, duration=3.0)
    got = check_keypoint_source(make, duration=3.0, ordered=False)
    stamps = [f.stamp for f in got]
    assert stamps != sorted(stamps)

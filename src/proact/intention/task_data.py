"""Intention data for the container task, from the simulated workers (`proact.human.worker`).

`sequence_from_steps(steps, block_positions, dt)` turns one rollout (a list of
`WorkerStep`s) into a `Sequence`: all 9 keypoints per frame, the true intention per frame
(0 = other, i = reaching block i), and the blocks on the table per frame as context (a block
is NaN from its grasp until it is dropped back; inserted blocks stay NaN).

`container_dataset(workers, n_trials, rng)` runs each worker for `n_trials` trials, each on a
fresh random block layout (`proact.layout.sample_block_layout`). With `perceived=True` every
trial's keypoints are what the closed loop's robot believes (`perceive_sequence`): the true
keypoints pass the same simulated sensor (`proact.perception.SimulatedSensor`: 1 cm noise,
latency, drops, occlusions, glitches) and the same people tracker / keypoint filter
(`proact.perception.PeopleTracker`) as in every simulated episode, sampled each
`CONTROL_DT` [s] tick, so that training and closed loop see the same kind of windows.
"""

from __future__ import annotations

from collections.abc import Sequence as Seq

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.container import N_BLOCKS
from proact.errors import ModelError
from proact.human.body import KEYPOINTS, keypoint_index
from proact.human.scene import WorkerStep
from proact.intention.dataset import IntentionDataset, Sequence
from proact.intention.features import FeatureSpec
from proact.perception.multi import PeopleTracker, TrackerConfig
from proact.perception.sources import SensorConfig, SimulatedSensor

__all__ = [
    "CONTAINER_CLASSES",
    "CONTROL_DT",
    "WRISTS",
    "container_dataset",
    "container_spec",
    "perceive_sequence",
    "sequence_from_steps",
]

FloatArray = NDArray[np.float64]
N_KP = len(KEYPOINTS)
CONTAINER_CLASSES: tuple[str, ...] = ("other", *(f"reach block {i}" for i in range(1, 13)))
WRISTS: tuple[int, int] = (keypoint_index("r_wrist"), keypoint_index("l_wrist"))
CONTROL_DT = 0.03  # [s] the simulator's control tick (`proact.sim.scenario.RatesConfig`)


def container_spec() -> FeatureSpec:
    """The container task's features: the active wrist, 12 blocks, 6 samples 0.1 s apart.

    Of the two wrists, the one that moved most over the last 3 s is the active hand;
    a left hand is mirrored in y so that left- and right-handed reaches look alike.
    """
    return FeatureSpec(
        arch="per_object",
        n_points=2,
        n_objects=N_BLOCKS,
        point_indices=WRISTS,
        n_samples=6,
        spacing=0.1,
        select="most_moving",
        select_horizon=3.0,
        mirror_y=(False, True),
    )


def sequence_from_steps(
    steps: Seq[WorkerStep],
    block_positions: ArrayLike,
    dt: float,
    group: str = "",
    layout: str = "",
) -> Sequence:
    """One rollout -> a `Sequence` (step i at time i * dt [s]); see module docstring."""
    pos0 = np.asarray(block_positions, dtype=float)
    pos = pos0.copy()
    T = len(steps)
    ctx = np.empty((T, N_BLOCKS, 3))
    kp = np.empty((T, 9, 3))
    lab = np.empty(T, dtype=np.int64)
    for i, st in enumerate(steps):
        kp[i] = st.keypoints
        lab[i] = st.intention
        ctx[i] = pos  # what was on the table when this frame was seen
        for e in st.events:
            if e.block is None:
                continue
            if e.kind in ("grasp", "insert"):
                pos[e.block - 1] = np.nan
            elif e.kind == "drop":
                pos[e.block - 1] = pos0[e.block - 1]
    times = np.arange(T, dtype=np.float64) * dt
    return Sequence(times, kp, lab, ctx, group=group, layout=layout)


def perceive_sequence(
    seq: Sequence,
    rng: np.random.Generator,
    sensor: SensorConfig | None = None,
    tracker: TrackerConfig | None = None,
) -> Sequence:
    """`seq` as the closed loop perceives it: same times, labels and context, keypoints
    (T, 9, 3) [m, world frame] = the tracker's belief at each frame time (NaN: unknown).

    Each frame's true keypoints go into a `SimulatedSensor(sensor)` (default: the scenario
    default `SensorConfig()`, all draws from `rng`) at that frame's time, the frames that have
    arrived by then into a `PeopleTracker(tracker)` (default: `TrackerConfig()`), and the
    worker's keypoints are read at that time, as `proact.sim.system.FilteredPerception` does
    every control tick. `seq.points` must hold all 9 keypoints.
    """
    pts = np.asarray(seq.points)
    if pts.shape[1:] != (N_KP, 3):
        raise ModelError(
            f"perceive_sequence {seq.group!r}: needs all {N_KP} keypoints per frame, "
            f"got points {pts.shape}"
        )
    cam = SimulatedSensor(sensor if sensor is not None else SensorConfig(), rng)
    people = PeopleTracker(tracker if tracker is not None else TrackerConfig())
    out = np.empty_like(pts)
    for i, t in enumerate(seq.times.tolist()):
        people.update_all(cam.observe(t, pts[i]))
        out[i] = people.keypoints(t).position
    return Sequence(seq.times, out, seq.labels, seq.context, group=seq.group, layout=seq.layout)


def container_dataset(
    workers: Seq[object],
    n_trials: int,
    rng: np.random.Generator,
    names: Seq[str] | None = None,
    dt: float = 1.0 / 30.0,
    perceived: bool = False,
) -> IntentionDataset:
    """Roll out each worker (`WorkerParams`) `n_trials` times on fresh layouts, `dt` [s] per
    frame; `perceived`: through the simulated sensor and filter (`perceive_sequence`, its
    draws from `rng` after each rollout's)."""
    from proact.human.worker import SimulatedWorker, WorkerParams
    from proact.layout import sample_block_layout
    from proact.sim.ideal import standalone_rollout

    seqs = []
    for w, params in enumerate(workers):
        assert isinstance(params, WorkerParams)
        name = names[w] if names is not None else f"worker{w}"
        for k in range(n_trials):
            layout = sample_block_layout(rng)
            steps = standalone_rollout(SimulatedWorker(params), layout, rng, dt=dt)
            seq = sequence_from_steps(
                steps, layout, dt, group=f"{name}/trial{k}", layout=f"{name}/layout{k}"
            )
            seqs.append(perceive_sequence(seq, rng) if perceived else seq)
    return IntentionDataset(tuple(seqs), CONTAINER_CLASSES)

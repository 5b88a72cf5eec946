"""Coverage harness: true keypoint motion -> simulated sensor -> filter; how often the bounds
hold the truth, and how large they are.

`worker_motion` gives the keypoints of `proact.human.worker.SimulatedWorker` (statures and
speeds as asked) against the idealised robot of `proact.sim.ideal`. `run` feeds them
through `SimulatedSensor` into a `KeypointFilter` (or `PeopleTracker`) tick by tick and asks
for the estimate at the time the command applies (tick time + `lead`), then compares the
worker's parts (person 0) with the true capsules at that time.

Run as a script for the numbers in the report::

    PYTHONPATH=src python tests/perception/harness.py
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from proact.human.body import PARTS, BodyModel
from proact.human.estimate import HumanEstimate, check_estimate
from proact.human.worker import SimulatedWorker, WorkerParams
from proact.layout import sample_block_layout
from proact.perception.filter import FilterConfig, KeypointFilter
from proact.perception.sources import RawFrame, SensorConfig, SimulatedSensor
from proact.sim.ideal import standalone_rollout

FloatArray = NDArray[np.float64]
DT = 0.03  # [s] the control tick
BODY = BodyModel()


class Estimator(Protocol):
    def update(self, frame: RawFrame) -> None: ...

    def estimate(self, t: float) -> HumanEstimate: ...


def worker_motion(stature: float, speed: float, seed: int, t_max: float = 60.0) -> FloatArray:
    """(T, 9, 3) [m] keypoints every DT of a simulated worker of `stature` [m] at `speed`
    (the worker model's speed factor; 1.6 gives keypoint speeds up to ~1.4-1.5 m/s)."""
    rng = np.random.default_rng(seed)
    worker = SimulatedWorker(WorkerParams(stature=stature, speed=speed))
    steps = standalone_rollout(worker, sample_block_layout(rng), rng, dt=DT, t_max=t_max)
    return np.stack([s.keypoints for s in steps])


@dataclass(frozen=True)
class Coverage:
    """Per evaluated tick and worker part (N, 8): bounds hold the truth (position, velocity),
    the bounds [m], [m/s]; `untracked` ticks (after the start) with no valid estimate."""

    hit: NDArray[np.bool_]
    hit_v: NDArray[np.bool_]
    pos_bound: FloatArray
    vel_bound: FloatArray
    untracked: int
    lost: int
    # (N, 8) each end within its own bound (`HumanEstimate.bound_a`, `bound_b`; pos_bound where
    # None), and those bounds' mean (e_a + e_b) / 2 [m]
    hit_ends: NDArray[np.bool_] | None = None
    end_bound: FloatArray | None = None

    @property
    def rate_ends(self) -> float:
        h = self.hit_ends
        return float(h.mean()) if h is not None and h.size else 1.0

    @property
    def rate(self) -> float:
        return float(self.hit.mean()) if self.hit.size else 1.0

    @property
    def rate_v(self) -> float:
        return float(self.hit_v.mean()) if self.hit_v.size else 1.0

    @staticmethod
    def join(parts: list[Coverage]) -> Coverage:
        return Coverage(
            np.concatenate([p.hit for p in parts]),
            np.concatenate([p.hit_v for p in parts]),
            np.concatenate([p.pos_bound for p in parts]),
            np.concatenate([p.vel_bound for p in parts]),
            sum(p.untracked for p in parts),
            sum(p.lost for p in parts),
            np.concatenate([p.hit_ends for p in parts if p.hit_ends is not None]),
            np.concatenate([p.end_bound for p in parts if p.end_bound is not None]),
        )


def run(
    kp: FloatArray,
    sensor: SensorConfig,
    seed: int,
    *,
    estimator: Estimator | None = None,
    lead: float = DT,
    t_start: float = 1.0,
    check: bool = False,
    hide: tuple[int, ...] = (),
) -> Coverage:
    """Feed `kp` (T, 9, 3) (one frame of truth per tick DT) through the sensor into the
    estimator; evaluate the estimate at tick time + `lead` (a multiple of DT) against the
    truth then, for ticks after `t_start` [s]. Keypoint rows `hide` are never seen."""
    f = estimator if estimator is not None else KeypointFilter(FilterConfig())
    sim = SimulatedSensor(sensor, np.random.default_rng(seed))
    a_all, b_all, _ = _segments(kp)
    va = np.gradient(a_all, DT, axis=0)
    vb = np.gradient(b_all, DT, axis=0)
    k = round(lead / DT)
    hit, hit_v, pb, vbnd, hit_ends, end_bound = [], [], [], [], [], []
    untracked = lost = 0
    for i in range(len(kp) - k):
        t = i * DT
        for fr in sim.observe(t, kp[i]):
            if hide:
                fr.keypoints[list(hide)] = np.nan
            f.update(fr)
        est = f.estimate(t + lead)
        if check:
            check_estimate(est)
        if t < t_start:
            continue
        if not est.valid:
            untracked += 1
            continue
        lost += int(bool(est.lost))
        j = i + k
        sel = _worker_rows(est)
        assert est.safe_a is not None and est.safe_b is not None
        e = np.maximum(
            np.linalg.norm(est.safe_a[sel] - a_all[j], axis=1),
            np.linalg.norm(est.safe_b[sel] - b_all[j], axis=1),
        )
        ev = np.maximum(
            np.linalg.norm(est.vel_a[sel] - va[j], axis=1),
            np.linalg.norm(est.vel_b[sel] - vb[j], axis=1),
        )
        ba = est.pos_bound if est.bound_a is None else est.bound_a
        bb = est.pos_bound if est.bound_b is None else est.bound_b
        hit_ends.append(
            (np.linalg.norm(est.safe_a[sel] - a_all[j], axis=1) <= ba[sel])
            & (np.linalg.norm(est.safe_b[sel] - b_all[j], axis=1) <= bb[sel])
        )
        end_bound.append(0.5 * (ba[sel] + bb[sel]))
        hit.append(e <= est.pos_bound[sel])
        hit_v.append(ev <= est.vel_bound[sel])
        pb.append(est.pos_bound[sel])
        vbnd.append(est.vel_bound[sel])
    n = len(PARTS)
    return Coverage(
        np.array(hit, dtype=bool).reshape(-1, n),
        np.array(hit_v, dtype=bool).reshape(-1, n),
        np.array(pb).reshape(-1, n),
        np.array(vbnd).reshape(-1, n),
        untracked,
        lost,
        np.array(hit_ends, dtype=bool).reshape(-1, n),
        np.array(end_bound).reshape(-1, n),
    )


def _segments(kp: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    out = [BODY.segments(k) for k in kp]
    return np.stack([o[0] for o in out]), np.stack([o[1] for o in out]), out[0][2]


def _worker_rows(est: HumanEstimate) -> NDArray[np.intp]:
    names = est.capsules.names or ()
    return np.array([names.index(p) for p in PARTS], dtype=np.intp)


# The fault cases of the coverage tests: name -> sensor config (the default rig plus faults).
FAULTS: dict[str, SensorConfig] = {
    "default": SensorConfig(),
    "dropouts": SensorConfig(dropout_prob=0.01, dropout_min=0.2, dropout_max=2.0),
    "nonfinite": SensorConfig(nonfinite_prob=0.02),
    "jumps": SensorConfig(jump_prob=0.02, jump_min=0.1, jump_max=0.5, jump_mean_frames=2.0),
    "latency_300ms": SensorConfig(latency=0.3, latency_jitter=0.0),
    "latency_150ms": SensorConfig(latency=0.15, latency_jitter=0.03),
    "bad_first": SensorConfig(
        bad_first_prob=1.0, dropout_prob=0.005, dropout_min=0.2, dropout_max=1.0
    ),
    "ghosts": SensorConfig(ghost_prob=0.02, ghost_min=0.5, ghost_max=1.0),
    "never_seen_nose": SensorConfig(),  # with hide=(0,): the nose occluded from the start
}
HIDE: dict[str, tuple[int, ...]] = {"never_seen_nose": (0,)}
WORKERS: tuple[tuple[float, float], ...] = ((1.55, 1.0), (1.75, 1.3), (1.95, 1.6))


def report(t_max: float = 60.0, seeds: tuple[int, ...] = (0,)) -> None:  # pragma: no cover
    """Print coverage and median bounds per fault over the three workers."""
    from proact.perception.multi import PeopleTracker

    motions = {(s, v, seed): worker_motion(s, v, seed, t_max) for s, v in WORKERS for seed in seeds}
    total = []
    for name, cfg in FAULTS.items():
        parts = []
        for (_, _, seed), kp in motions.items():
            est = PeopleTracker() if name == "ghosts" else None
            parts.append(run(kp, cfg, seed + 100, estimator=est, hide=HIDE.get(name, ())))
        c = Coverage.join(parts)
        total.append(c)
        print(
            f"{name:14s} pos {c.rate:.5f} vel {c.rate_v:.5f}"
            f"  median pb {np.median(c.pos_bound):.3f}"
            f" p99 {np.percentile(c.pos_bound, 99):.3f}  median vb {np.median(c.vel_bound):.2f}"
            f"  n {c.hit.size} untracked {c.untracked} lost {c.lost}"
        )
    c = Coverage.join(total)
    print(f"{'all':14s} pos {c.rate:.5f} vel {c.rate_v:.5f}  n {c.hit.size}")


if __name__ == "__main__":  # pragma: no cover
    report()

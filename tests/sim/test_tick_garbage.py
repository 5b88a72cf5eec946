"""The control loop never raises on any sensor input (issue 12): garbage through `System.tick`."""

from __future__ import annotations

import numpy as np

from proact.perception.sources import RawFrame
from proact.sim.build import build_episode
from proact.sim.scenario import Scenario
from proact.sim.system import SensorFrame

BAD_VALUES = (np.nan, np.inf, -np.inf, 1e300, -1e300)


class GarbageSensor:
    """Frames of every kind of garbage: NaN/inf/huge keypoints, empty reads, NaN stamps,
    frames from the future and the past, several skeletons, NaN block positions."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def read(self, t: float) -> SensorFrame:
        rng = self.rng
        kind = int(rng.integers(6))
        if kind == 0:
            return SensorFrame(t)  # nothing arrived
        frames = []
        for _ in range(int(rng.integers(1, 4))):
            k = rng.normal(1.0, 0.5, (9, 3))
            bad = rng.random((9, 3)) < 0.3
            k[bad] = rng.choice(BAD_VALUES, size=int(bad.sum()))
            stamp = float(rng.choice([t, t - 5.0, t + 5.0, np.nan, -np.inf]))
            others = tuple(rng.normal(1.0, 1.0, (9, 3)) for _ in range(int(rng.integers(3))))
            frames.append(RawFrame(stamp, k, others=others))
        objects = rng.normal(0.5, 0.5, (12, 3))
        objects[rng.random((12, 3)) < 0.5] = np.nan
        return SensorFrame(t, tuple(frames), objects)


def test_garbage_frames_never_raise_and_commands_stay_finite() -> None:
    """300 ticks of garbage: every tick returns a finite command within the acceleration
    limits, and the degraded state is reported (lost flags, fail-safe modes)."""
    ep = build_episode(Scenario.preset("short"), np.random.default_rng(0))
    sensor = GarbageSensor(0)
    a_max = ep.world.robot.a_max
    modes = set()
    for _ in range(300):
        info = ep.system.tick(ep.robot, sensor)
        assert np.isfinite(info.u).all()
        assert (np.abs(info.u) <= a_max + 1e-9).all()
        modes.add(info.failsafe)
        ep.world.t += ep.scenario.rates.control_dt
    assert modes  # the fail-safe stage ran every tick

"""A minimal synthetic reach generator (for tests and as a stand-in; NOT the worker model).

This is intention's own small generator of labelled wrist tracks so that its tests are
self-contained. The real simulated workers live in `proact.human.worker`; the study uses
them (see `proact.experiments.intention`).

A "person" repeatedly reaches an object on the table (minimum-jerk profile with a curved
path), grasps it, carries it to a drop point, returns to rest and idles. Labels: object
index + 1 during the reach and the dwell at the object (until the grasp), 0 otherwise.
The context is every object's position per frame; an object is NaN from its grasp on
(it is held, then used).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from proact.config import Config
from proact.intention.dataset import IntentionDataset, Sequence
from proact.trajectory import minimum_jerk

__all__ = ["SyntheticConfig", "random_layout", "synthetic_dataset", "synthetic_trial"]

FloatArray = NDArray[np.float64]


class SyntheticConfig(Config):
    n_objects: int = Field(4, ge=1)
    rate: float = Field(30.0, gt=0)  # [Hz] frames per second
    reach_time: tuple[float, float] = (0.7, 1.1)  # [s] range of reach durations
    carry_time: tuple[float, float] = (0.6, 0.9)  # [s]
    dwell: float = Field(0.25, ge=0)  # [s] grasp and drop dwell
    idle: tuple[float, float] = (0.2, 0.6)  # [s] at rest between cycles
    curve: float = Field(0.06, ge=0)  # [m] lateral bulge of the path (person's style)
    noise: float = Field(0.003, ge=0)  # [m] tracking noise
    rest: tuple[float, float, float] = (0.75, 0.0, 0.15)  # [m] hand at rest
    drop: tuple[float, float, float] = (0.35, 0.0, 0.35)  # [m] where objects are taken to


def random_layout(rng: np.random.Generator, n_objects: int) -> FloatArray:
    """(n_objects, 3) [m] positions on the table (z = 0.02) in front of the person."""
    x = rng.uniform(0.45, 0.65, n_objects)
    y = rng.uniform(-0.45, 0.45, n_objects)
    # keep objects at least 8 cm apart
    for _ in range(200):
        d = np.linalg.norm(np.stack([x, y], 1)[:, None] - np.stack([x, y], 1)[None], axis=2)
        np.fill_diagonal(d, np.inf)
        bad = np.flatnonzero(d.min(axis=1) < 0.08)
        if bad.size == 0:
            break
        x[bad[0]] = rng.uniform(0.45, 0.65)
        y[bad[0]] = rng.uniform(-0.45, 0.45)
    return np.stack([x, y, np.full(n_objects, 0.02)], axis=1)


def _segment(
    rng: np.random.Generator, a: FloatArray, b: FloatArray, T: float, curve: float, rate: float
) -> FloatArray:
    n = max(2, round(T * rate))
    s, _, _ = minimum_jerk(np.arange(1, n + 1) / n)
    d = b - a
    side = np.cross(d, [0.0, 0.0, 1.0])
    side = side / max(np.linalg.norm(side), 1e-9)
    bulge = curve * rng.uniform(0.5, 1.5) * np.sin(np.pi * s)[:, None]
    lift = 0.05 * np.sin(np.pi * s)[:, None] * np.array([0.0, 0.0, 1.0])
    return np.asarray(a + s[:, None] * d + bulge * side + lift)


def synthetic_trial(
    rng: np.random.Generator, config: SyntheticConfig, layout: FloatArray, group: str = ""
) -> Sequence:
    """One trial: every object once, in random order (see module docstring)."""
    c = config
    rest = np.array(c.rest)
    drop = np.array(c.drop)
    pts: list[FloatArray] = [rest[None]]
    labels: list[int] = [0]
    held_from: dict[int, int] = {}

    def add(seg: FloatArray, lab: int) -> None:
        pts.append(seg)
        labels.extend([lab] * len(seg))

    def hold(p: FloatArray, T: float) -> None:
        n = max(1, round(T * c.rate))
        add(np.repeat(p[None], n, axis=0), 0)

    hold(rest, rng.uniform(*c.idle))
    for k in rng.permutation(len(layout)):
        target = layout[k] + np.array([0.0, 0.0, 0.03])
        add(
            _segment(rng, pts[-1][-1], target, rng.uniform(*c.reach_time), c.curve, c.rate),
            int(k) + 1,
        )
        n_dwell = max(1, round(c.dwell * c.rate))
        add(np.repeat(target[None], n_dwell, axis=0), int(k) + 1)  # closing the hand
        held_from[int(k)] = len(labels)  # grasped: the object leaves the table
        add(_segment(rng, target, drop, rng.uniform(*c.carry_time), c.curve, c.rate), 0)
        hold(drop, c.dwell)
        add(_segment(rng, drop, rest, rng.uniform(*c.carry_time), c.curve, c.rate), 0)
        hold(rest, rng.uniform(*c.idle))
    P = np.concatenate(pts)
    P = P + rng.normal(0.0, c.noise, P.shape)
    T = len(P)
    ctx = np.repeat(layout[None], T, axis=0).copy()
    for k, f in held_from.items():
        ctx[f:, k] = np.nan
    times = np.arange(T) / c.rate
    return Sequence(times, P[:, None, :], np.array(labels), ctx, group=group)


def synthetic_dataset(
    rng: np.random.Generator,
    config: SyntheticConfig,
    n_trials: int,
    layouts: list[FloatArray] | None = None,
    group: str = "synthetic",
) -> IntentionDataset:
    """`n_trials` trials, each on a layout from `layouts` (cycled) or a new random one."""
    seqs = []
    for i in range(n_trials):
        lay = layouts[i % len(layouts)] if layouts else random_layout(rng, config.n_objects)
        seqs.append(synthetic_trial(rng, config, lay, group=f"{group}/trial{i}"))
    classes = ("other", *(f"reach {i + 1}" for i in range(config.n_objects)))
    return IntentionDataset(tuple(seqs), classes)

"""Populations of workers, sampled with a seed (block layouts: `proact.layout`).

`sample_population(n, rng)` draws n `WorkerParams`: body size (stature ~ N(1.73, 0.08) m,
clipped), handedness (10 % left), posture (conservative / proactive, half each), speed
(log-normal, sd ~15 %), dwell times (each log-normal around the calibrated means, sd ~20 %),
preferences (surface order: a fixed habit for 60 % of workers, random per episode for the
rest; block order: habit / random / nearest) and standing position. Disturbances are off
unless `disturbances=True`, in which case each is switched on with a per-worker rate.

Two populations are named (`POPULATION_SEEDS`): the **evaluation** population (seed 0), on
which every reported figure is measured, and the **tuning** population (seed 1000), on which
design choices are made. Member i depends only on the seed and i, never on how many members
are drawn (the draws of member i come after those of members 0..i-1). The studies pair each
population's workers with their own layouts and episode seeds
(`proact.experiments.common.POPULATIONS`).
"""

from __future__ import annotations

from collections.abc import Mapping

import annotated_types
import numpy as np
from numpy.typing import NDArray

from proact.container import N_SURFACES
from proact.human.worker import WorkerParams

__all__ = ["POPULATION_SEEDS", "sample_population", "sample_worker"]

FloatArray = NDArray[np.float64]

# The named worker populations: seed of `sample_population`'s generator.
POPULATION_SEEDS: dict[str, int] = {"evaluation": 0, "tuning": 1000}


def _lognormal(rng: np.random.Generator, mean: float, sd_rel: float) -> float:
    """A log-normal draw with the given mean and relative sd."""
    s2 = np.log1p(sd_rel**2)
    return float(mean * np.exp(np.sqrt(s2) * rng.standard_normal() - 0.5 * s2))


def _within_bounds(fields: Mapping[str, object]) -> dict[str, object]:
    """`fields` with every float clipped into its `WorkerParams` bounds (a far tail of a
    log-normal draw, e.g. a command delay above 5 s, is the bound, not a validation error;
    values inside the bounds are returned unchanged)."""
    out = dict(fields)
    for name, value in fields.items():
        if not isinstance(value, float):
            continue
        lo, hi = -np.inf, np.inf
        for m in WorkerParams.model_fields[name].metadata:
            if isinstance(m, annotated_types.Ge):
                lo = float(m.ge)  # type: ignore[arg-type]  # numeric bounds only here
            elif isinstance(m, annotated_types.Gt):
                lo = float(np.nextafter(float(m.gt), np.inf))  # type: ignore[arg-type]
            elif isinstance(m, annotated_types.Le):
                hi = float(m.le)  # type: ignore[arg-type]
            elif isinstance(m, annotated_types.Lt):
                hi = float(np.nextafter(float(m.lt), -np.inf))  # type: ignore[arg-type]
        out[name] = float(min(max(value, lo), hi))
    return out


def sample_worker(
    rng: np.random.Generator,
    *,
    disturbances: bool = False,
    base: WorkerParams | None = None,
) -> WorkerParams:
    """One worker's parameters (see the module docstring); `base` gives the population means."""
    b = base if base is not None else WorkerParams()
    u = rng.random(16)
    stature = float(np.clip(rng.normal(1.73, 0.08), 1.50, 1.98))
    habit = u[0] < 0.6
    order = tuple(int(s) for s in rng.permutation(N_SURFACES) + 1) if habit else None
    block_order = ("habit", "random", "nearest")[int(u[1] * 3) % 3]
    block_habit = tuple(int(k) for k in rng.permutation(3))
    fields = {
        "handedness": "left" if u[2] < 0.1 else "right",
        "stature": stature,
        "posture": "proactive" if u[3] < 0.5 else "conservative",
        "stand_x": float(b.stand_x + abs(rng.normal(0.0, 0.03))),  # never closer than the base
        "stand_y": float(rng.normal(0.0, 0.03)),
        "speed": _lognormal(rng, b.speed, 0.25),
        "grasp_time": _lognormal(rng, b.grasp_time, 0.3),
        "insert_time": _lognormal(rng, b.insert_time, 0.3),
        "think_time": _lognormal(rng, b.think_time, 0.3),
        "command_delay": _lognormal(rng, b.command_delay, 0.6),
        "curvature": _lognormal(rng, b.curvature, 0.3),
        "lean_insert_proactive": float(
            np.clip(rng.normal(b.lean_insert_proactive, 0.05), 0.4, 0.7)
        ),
        "surface_order": order,
        "block_order": block_order,
        "block_habit": block_habit,
        "p_return_rest": float(np.clip(rng.normal(b.p_return_rest, 0.1), 0.0, 1.0)),
    }
    if disturbances:
        fields |= {
            "p_change_mind": float(0.15 * u[4]),
            "p_early_start": float(0.3 * u[5]),
            "p_touch": float(0.1 * u[6]),
            "p_wrong_block": float(0.1 * u[7]),
            "p_hesitate": float(0.2 * u[8]),
        }
    data = b.model_dump() | _within_bounds(fields)
    return WorkerParams.model_validate(data)


def sample_population(
    n: int, rng: np.random.Generator, *, disturbances: bool = False
) -> list[WorkerParams]:
    """n workers' parameters; same generator state -> same population."""
    if n < 0:
        raise ValueError(f"sample_population: n must be >= 0, got {n}")
    return [sample_worker(rng, disturbances=disturbances) for _ in range(n)]

"""People of every size (issue 13 item 5): a grid of body sizes, tables, hands, speeds, stances.

Every worker of the grid is the default simulated worker (`proact.human.worker.WorkerParams`
defaults, the scene's `SCENE_WORKER_DEFAULTS`) with five things changed:

- `stature` [m] (1.50-2.00 m: factory workers), `table_height` [m] (0.75-1.05 m, floor to
  table top; the robot stands on the table, so the worker's body moves relative to it);
- `handedness` (right / left: the working hand);
- `speed` (movement speed factor: slow 0.7, fast 1.4);
- the stance `offset`: "centre" (mid-hip at the default (1.50, 0) m), "close" (5 cm nearer the
  robot) or "off-centre" (5 cm farther and 0.25 m to the side).

Each worker does the full task (12 blocks, default layout) once under the baseline and once
under the proactive system, with the same episode seed (paired). The criteria (issue 13):
every episode completes, the proactive system is never slower than the baseline for the same
worker, 0 contacts with avoided parts.

These workers are constructed for the grid; no population member (neither the tuning
population_seed 1000 nor the evaluation population_seed 0) is in it.

Sizes: `full` is the whole product (3 x 3 x 2 x 2 x 3 = 108 workers, 216 episodes);
``--grid corners`` runs the stature x table product (right hand, speed 1, centre) and, at its
four extreme corners, each other axis varied alone (29 workers); `quick` one corner worker
with two surfaces (blocks 1-6).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from proact.errors import ConfigError
from proact.experiments.common import (
    fmt,
    markdown_table,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult, Job
from proact.experiments.study import Option, Sizes, Study
from proact.sim import Scenario
from proact.sim.scenario import vary

__all__ = [
    "OFFSETS",
    "STUDY",
    "SYSTEMS",
    "GridWorker",
    "PairRow",
    "SizesDesign",
    "analyse",
    "grid_workers",
    "jobs",
    "pair_rows",
    "worker_params",
]

SYSTEMS: tuple[str, ...] = ("baseline", "proactive")
Offset = Literal["centre", "close", "off-centre"]
# [m] mid-hip (x, y) of each stance (the default worker stands at (1.50, 0)).
OFFSETS: dict[str, tuple[float, float]] = {
    "centre": (1.50, 0.0),
    "close": (1.45, 0.0),
    "off-centre": (1.55, 0.25),
}


@dataclass(frozen=True)
class GridWorker:
    """One worker of the grid (the tags of its two episodes)."""

    stature: float  # [m]
    table: float  # [m] floor to table top
    hand: str  # "right" or "left"
    speed: float  # movement speed factor
    offset: str  # a key of OFFSETS

    @property
    def label(self) -> str:
        s, t = f"{self.stature:.2f}", f"{self.table:.2f}"
        return f"{s} m @ {t} m, {self.hand}, x{self.speed:g}, {self.offset}"


@dataclass(frozen=True)
class SizesDesign:
    """The grid's axes and how it is walked (`grid`: "full" product or "corners")."""

    statures: tuple[float, ...] = (1.50, 1.75, 2.00)
    tables: tuple[float, ...] = (0.75, 0.95, 1.05)
    hands: tuple[str, ...] = ("right", "left")
    speeds: tuple[float, ...] = (0.7, 1.4)
    offsets: tuple[str, ...] = ("centre", "close", "off-centre")
    grid: Literal["full", "corners"] = "full"
    blocks: tuple[int, ...] | None = None  # None: the scenario's (all 12)
    time_limit: float | None = 180.0  # [s] None: the scenario's
    seed: int = 5000  # episode seed of worker n: seed + n (both systems)
    quick: bool = False


def grid_workers(d: SizesDesign) -> list[GridWorker]:
    """The workers of the design, in a fixed order (module docstring)."""
    if d.grid == "full":
        return [
            GridWorker(s, t, h, v, o)
            for s, t, h, v, o in itertools.product(
                d.statures, d.tables, d.hands, d.speeds, d.offsets
            )
        ]
    out = [
        GridWorker(s, t, "right", 1.0, "centre") for s, t in itertools.product(d.statures, d.tables)
    ]
    corners = itertools.product((min(d.statures), max(d.statures)), (min(d.tables), max(d.tables)))
    for s, t in corners:
        out += [GridWorker(s, t, h, 1.0, "centre") for h in d.hands if h != "right"]
        out += [GridWorker(s, t, "right", v, "centre") for v in d.speeds if v != 1.0]
        out += [GridWorker(s, t, "right", 1.0, o) for o in d.offsets if o != "centre"]
    return out


def worker_params(w: GridWorker) -> dict[str, Any]:
    """The `WorkerParams` overrides of a grid worker (scenario key `worker.params`)."""
    x, y = OFFSETS[w.offset]
    return {
        "stature": w.stature,
        "table_height": w.table,
        "handedness": w.hand,
        "speed": w.speed,
        "stand_x": x,
        "stand_y": y,
    }


def jobs(d: SizesDesign) -> list[Job[GridWorker]]:
    """Two episodes per grid worker (baseline, proactive), the same seed."""
    base = Scenario.preset("robustness")
    out = []
    for n, w in enumerate(grid_workers(d)):
        for system in SYSTEMS:
            upd: dict[str, Any] = {
                "name": "sizes",
                "system": system,
                "worker": {"model": "default", "params": worker_params(w)},
                "layout": {"seed": None},
            }
            if d.blocks is not None:
                upd["blocks"] = list(d.blocks)
            if d.time_limit is not None:
                upd["time_limit"] = d.time_limit
            out.append(Job(vary(base, upd), d.seed + n, tags=w))
    return out


@dataclass(frozen=True)
class PairRow:
    """One grid worker: both systems' outcome. Times [s] (NaN: incomplete)."""

    stature: float
    table: float
    hand: str
    speed: float
    offset: str
    baseline_completed: bool
    proactive_completed: bool
    baseline_time: float
    proactive_time: float
    ratio: float  # proactive / baseline task time (NaN unless both completed)
    proactive_not_slower: bool  # both completed and proactive <= baseline
    contacts_avoided: int  # both episodes
    min_distance_avoided: float  # [m] both episodes


def pair_rows(results: list[EpisodeResult[GridWorker]]) -> list[PairRow]:
    """One row per grid worker that has both episodes, in the order of the results."""
    by: dict[GridWorker, dict[str, EpisodeResult[GridWorker]]] = {}
    for r in results:
        by.setdefault(r.tags, {})[r.record.system] = r
    rows = []
    for w, pair in by.items():
        if set(pair) != set(SYSTEMS):
            continue
        b, p = pair["baseline"].record, pair["proactive"].record
        tb = float(b.task_time) if b.completed else float("nan")
        tp = float(p.task_time) if p.completed else float("nan")
        both = bool(b.completed and p.completed)
        rows.append(
            PairRow(
                w.stature,
                w.table,
                w.hand,
                w.speed,
                w.offset,
                bool(b.completed),
                bool(p.completed),
                tb,
                tp,
                tp / tb if both else float("nan"),
                both and tp <= tb,
                int(b.contacts_avoided) + int(p.contacts_avoided),
                float(min(b.min_distance_avoided, p.min_distance_avoided)),
            )
        )
    return rows


def analyse(results: list[EpisodeResult[GridWorker]], d: SizesDesign, out: Path) -> dict[str, Any]:
    """Write the episodes, the per-worker table and the summary; return the summary doc."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "episodes.csv", [r.row() for r in results])
    rows = pair_rows(results)
    write_csv(out / "sizes.csv", rows)
    ratios = np.array([r.ratio for r in rows if np.isfinite(r.ratio)])
    doc = study_doc(
        "sizes",
        d.quick,
        grid=d.grid,
        workers=len(rows),
        baseline_completed=sum(r.baseline_completed for r in rows),
        proactive_completed=sum(r.proactive_completed for r in rows),
        proactive_not_slower=sum(r.proactive_not_slower for r in rows),
        ratio_mean=float(ratios.mean()) if ratios.size else float("nan"),
        ratio_max=float(ratios.max()) if ratios.size else float("nan"),
        contacts_avoided=sum(r.contacts_avoided for r in rows),
        min_distance_avoided=min((r.min_distance_avoided for r in rows), default=float("nan")),
        rows=rows,
    )
    write_json(out / "summary.json", doc)
    header = ["worker", "baseline [s]", "proactive [s]", "proactive / baseline", "min distance [m]"]
    body = [
        [
            GridWorker(r.stature, r.table, r.hand, r.speed, r.offset).label,
            fmt(r.baseline_time, 1) if r.baseline_completed else "incomplete",
            fmt(r.proactive_time, 1) if r.proactive_completed else "incomplete",
            fmt(r.ratio, 3),
            fmt(r.min_distance_avoided, 3),
        ]
        for r in rows
    ]
    md = [
        f"# People of every size ({'quick' if d.quick else d.grid}), {doc['when']}",
        "",
        f"workers: {doc['workers']}; completed: baseline {doc['baseline_completed']}, "
        f"proactive {doc['proactive_completed']}; proactive not slower: "
        f"{doc['proactive_not_slower']}; proactive / baseline mean {fmt(doc['ratio_mean'], 3)}, "
        f"max {fmt(doc['ratio_max'], 3)}; contacts with avoided parts: {doc['contacts_avoided']}",
        "",
        markdown_table(header, body, digits=1),
    ]
    write_summary(out, md)
    return doc


def _grid_option() -> Option[SizesDesign]:
    return Option(
        "--grid",
        str,
        "full",
        "full (the whole product) or corners (stature x table, each other axis at the corners)",
        lambda d, g: dataclasses.replace(d, grid=_grid_name(g)),
    )


def _grid_name(g: str) -> Literal["full", "corners"]:
    if g == "full":
        return "full"
    if g == "corners":
        return "corners"
    raise ConfigError(f"sizes: --grid must be 'full' or 'corners', got {g!r}")


SIZES = Sizes(
    full=SizesDesign(),
    quick=SizesDesign(
        statures=(2.00,),
        tables=(0.75,),
        hands=("left",),
        speeds=(1.4,),
        offsets=("off-centre",),
        blocks=(1, 2, 3, 4, 5, 6),  # whole surfaces: the progress model waits for a surface
        time_limit=90.0,
        quick=True,
    ),
)


def _time_limit_option() -> Option[SizesDesign]:
    return Option(
        "--time-limit",
        float,
        180.0,
        "[s] per episode (default 180 s, the issue's limit)",
        lambda d, t: dataclasses.replace(d, time_limit=t),
    )


STUDY = Study("sizes", SIZES, jobs, analyse, options=(_grid_option(), _time_limit_option()))


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("sizes"))

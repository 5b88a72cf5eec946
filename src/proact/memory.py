"""What the robot remembers of one worker from trial to trial: surface-order habit, timing.

Beyond the paper (whose workers each did two trials with a robot that forgot them in between):
the robot keeps, per worker, what it *saw* in earlier trials and uses it in the next one.

- `TrialObservation`: what the system observed in one trial (`proact.sim.system.System.
  observation`): the insertions its progress tracker accepted, with their times and sources
  (the insertion detector's report, or inferred by the held-block tracker), the blocks it
  retracted, and when it first saw each block leave the table (the held-block tracker). Never
  the simulator's ground truth.
- `WorkerMemory`: the record of every observed trial, frozen and JSON-serialisable
  (`save` / `load`, validated like every `proact.config.Config`); `observe(obs, graph)`
  returns the memory with one more trial, a deterministic, seed-free update. It holds

  - `orders`: the order of the one-at-a-time groups (the container's surfaces) in each trial:
    by the median time of each group's accepted, unretracted insertions (a group's blocks go
    in one after another, so one false report of a block of another group, e.g. a block
    hidden by the hand taken for inserted, does not move that group ahead);
  - `grasp_to_insert`: per group, the times [s] from a block seen leaving the table to its
    insertion reported, for the blocks of a group after its first (the container then
    already showed the surface, so the time is the worker's own: carry, align, push);
    the first block of a group and inferred insertions are left out.

- `HabitModel`: the surface-order habit as counts with a Dirichlet (Laplace) prior,
  P(next = g | groups done D) = (n(D, g) + a) / (sum_g' n(D, g') + a |open|) over the open
  groups (a = the prior's pseudo-count per open group); `WorkerMemory.habits(a)` builds it.
- `WorkerMemory.slack()`: per group, the median of its grasp-to-insert times: the time the
  robot has, once it sees which block the worker took, before the worker is at the hole.

The policy (`proact.policy.CollaborationPolicy`) anticipates from the habit and times its
pre-positioning with the slack; `proact.experiments.trials` measures what it buys.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from proact.config import Config, config_from_mapping
from proact.errors import ConfigError
from proact.task.graph import TaskGraph

__all__ = [
    "MEMORY_VERSION",
    "HabitModel",
    "InsertSource",
    "TrialObservation",
    "WorkerMemory",
    "group_order",
]

MEMORY_VERSION = 1

InsertSource = Literal["reported", "inferred"]


class HabitModel:
    """A worker's habit over the order of one-at-a-time groups, learned by counting.

    P(next = g | groups done D) = (n(D, g) + prior) / (sum_g' n(D, g') + prior * |open|) over
    the open (unstarted) groups; with one group left it is 1 whatever the data. `prior` is the
    Dirichlet pseudo-count per open group (0: the empirical frequencies; no data and no prior:
    uniform).
    """

    def __init__(self, prior: float = 0.5) -> None:
        if not prior >= 0:
            raise ConfigError(f"HabitModel: prior must be >= 0, got {prior}")
        self.prior = prior
        self._counts: dict[frozenset[str], dict[str, float]] = defaultdict(
            lambda: defaultdict(float)
        )
        self.n_trials = 0

    def observe(self, order: Sequence[str]) -> None:
        """Learn from one trial's order of groups (first to last started)."""
        for t, g in enumerate(order):
            self._counts[frozenset(order[:t])][g] += 1.0
        self.n_trials += 1

    def counts(self, done: Iterable[str]) -> dict[str, float]:
        """Group -> times it came next after the groups `done` (no prior; {}: no data)."""
        return dict(self._counts.get(frozenset(done), {}))

    def probabilities(self, done: Iterable[str], open_groups: Sequence[str]) -> dict[str, float]:
        """P(next group) over `open_groups` given the groups `done`."""
        if not open_groups:
            return {}
        counts = self._counts.get(frozenset(done), {})
        raw = np.array([counts.get(g, 0.0) + self.prior for g in open_groups])
        total = raw.sum()
        if total <= 0:
            raw, total = np.ones(len(open_groups)), float(len(open_groups))
        return {g: float(v / total) for g, v in zip(open_groups, raw, strict=True)}


def group_order(graph: TaskGraph, ops: Iterable[object]) -> list[str]:
    """Order in which the one-at-a-time groups were started by the operation sequence `ops`
    (operation ids, block numbers or events; unknown ones are skipped)."""
    order: list[str] = []
    for op in ops:
        op_id = graph.resolve(op)
        g = graph.group_of(op_id, exclusive_only=True) if op_id is not None else None
        if g is not None and g not in order:
            order.append(g)
    return order


@dataclass(frozen=True)
class TrialObservation:
    """What the robot observed in one trial (module docstring). Times [s] from the trial's
    start.

    `insertions`: (t, block, source) of every insertion its progress tracker accepted, in
    order; `retracted`: blocks it took back afterwards (a false report), in order; `pickups`:
    (t, block) each time the held-block tracker saw a new block leave the table.
    """

    insertions: tuple[tuple[float, int, InsertSource], ...] = ()
    retracted: tuple[int, ...] = ()
    pickups: tuple[tuple[float, int], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able document (`from_dict` reads it back)."""
        return {
            "insertions": [[t, b, s] for t, b, s in self.insertions],
            "retracted": list(self.retracted),
            "pickups": [[t, b] for t, b in self.pickups],
        }

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], *, source: str = "observation") -> TrialObservation:
        """Read `to_dict`'s document; a malformed one raises `ConfigError` naming `source`."""
        try:
            ins = tuple((float(t), int(b), _insert_source(str(s))) for t, b, s in doc["insertions"])
            ret = tuple(int(b) for b in doc["retracted"])
            pick = tuple((float(t), int(b)) for t, b in doc["pickups"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{source}: malformed trial observation ({exc})") from None
        return cls(ins, ret, pick)

    def kept_insertions(self) -> list[tuple[float, int, InsertSource]]:
        """The accepted insertions minus the retracted ones (the latest acceptance of a block
        is taken back by each retraction of it)."""
        kept = list(self.insertions)
        for b in self.retracted:
            for i in range(len(kept) - 1, -1, -1):
                if kept[i][1] == b:
                    del kept[i]
                    break
        return kept


def _insert_source(s: str) -> InsertSource:
    if s == "reported":
        return "reported"
    if s == "inferred":
        return "inferred"
    raise ValueError(f"insertion source must be 'reported' or 'inferred', got {s!r}")


class WorkerMemory(Config):
    """The robot's memory of one worker (module docstring): frozen, validated, JSON."""

    version: int = MEMORY_VERSION
    trials: int = Field(0, ge=0)  # trials observed
    # per observed trial: the groups in the order they were started (a trial may end early)
    orders: list[list[str]] = Field(default_factory=list)
    # group -> [s] grasp-to-insertion times of its blocks after the first (all trials)
    grasp_to_insert: dict[str, list[float]] = Field(default_factory=dict)

    @field_validator("version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != MEMORY_VERSION:
            raise ValueError(f"memory version {v} is not supported (this proact reads 1)")
        return v

    @field_validator("orders")
    @classmethod
    def _orders(cls, v: list[list[str]]) -> list[list[str]]:
        for order in v:
            if len(set(order)) != len(order):
                raise ValueError(f"a group order names a group twice: {order}")
        return v

    @field_validator("grasp_to_insert")
    @classmethod
    def _times(cls, v: dict[str, list[float]]) -> dict[str, list[float]]:
        for g, xs in v.items():
            if any(not (np.isfinite(x) and x >= 0) for x in xs):
                raise ValueError(f"grasp-to-insert times of {g!r} must be finite and >= 0")
        return v

    @property
    def empty(self) -> bool:
        """No trial observed (the policy then acts exactly as without a memory)."""
        return self.trials == 0

    def observe(self, obs: TrialObservation, graph: TaskGraph) -> WorkerMemory:
        """This memory with the trial `obs` added (deterministic; `obs` as seen by the robot).

        The trial's group order is by the median time of each group's kept insertions (module
        docstring; ties: the earlier first insertion); its timing samples are,
        for every kept insertion reported by the detector of a block that was not the first of
        its group in this trial, the time from the last pickup of that block before it."""
        kept = obs.kept_insertions()
        when: dict[str, list[float]] = {}
        for t, b, _ in kept:
            op = graph.resolve(b)
            g = graph.group_of(op, exclusive_only=True) if op is not None else None
            if g is not None:
                when.setdefault(g, []).append(float(t))
        order = sorted(when, key=lambda g: (float(np.median(when[g])), min(when[g])))
        times = {g: list(xs) for g, xs in self.grasp_to_insert.items()}
        started: set[str] = set()
        for t, b, src in kept:
            op = graph.resolve(b)
            g = graph.group_of(op, exclusive_only=True) if op is not None else None
            if g is None:
                continue
            first = g not in started
            started.add(g)
            if first or src != "reported":
                continue
            picks = [tp for tp, bp in obs.pickups if bp == b and tp <= t]
            if picks:
                times.setdefault(g, []).append(float(t - picks[-1]))
        return WorkerMemory(
            trials=self.trials + 1,
            orders=[*self.orders, order],
            grasp_to_insert=times,
        )

    def habits(self, prior: float) -> HabitModel:
        """The surface-order habit (`HabitModel` with Dirichlet pseudo-count `prior`) counted
        from every observed order."""
        h = HabitModel(prior)
        for order in self.orders:
            h.observe(order)
        return h

    def slack(self) -> dict[str, float]:
        """Group -> [s] median grasp-to-insert time (groups without samples left out)."""
        return {g: float(np.median(xs)) for g, xs in sorted(self.grasp_to_insert.items()) if xs}

    def save(self, path: str | Path) -> Path:
        """Write the memory as JSON to `path` (parents created)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.model_dump(mode="json"), indent=1), encoding="utf-8")
        return path

    @classmethod
    def load(cls, path: str | Path) -> WorkerMemory:
        """Read a memory written by `save`; a missing, non-JSON or invalid file raises
        `ConfigError` naming the file (and the key)."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"{path}: cannot read the worker memory ({exc})") from None
        return config_from_mapping(doc, cls, source=str(path))

"""More than one person: one `KeypointFilter` per person, skeletons associated by consistency.

A frame may hold several skeletons (`RawFrame.skeletons`: a second person, or a ghost of the
worker 0.5-1 m away), in any order. `PeopleTracker` keeps one track (a `KeypointFilter`) per
person and never lets a track silently switch to another skeleton:

- **Association.** Each skeleton is scored against each track (`match_cost`), over the
  keypoints both have, with d the distance of the measured keypoint from the track's ball
  centre at the frame's stamp, r that ball's radius (it holds the truth) and g the gate's noise
  allowance: compatible when the median of d / (r + g) is <= 1 (most of its keypoints lie
  where that person can be), ranked by the median of d + r (a track unseen for long, its balls
  grown large, explains a skeleton worse than a fresh one). Pairs are assigned greedily, best
  first, one skeleton per track; a skeleton compatible with no track starts a new one (up to
  `max_people`). So a ghost next to a tracked worker (balls of a few cm) never enters the
  worker's track, and while it lasts it is a second person, an obstacle like the first.
- **The worker.** Person 0 is the first person tracked (the earliest track to be confirmed);
  the estimate lists its parts under the plain names of `PARTS`, then every other tracked
  person's with names suffixed ``#1``, ``#2`` (`proact.human.estimate.person_part`). `age`,
  `lost` and the keypoints (for intention) are the worker's.
- **Forgetting.** The worker's track is never dropped (its region grows at the envelope while it
  is not seen, see `KeypointFilter`). Another person's track is dropped when it has not been
  seen for `retire_after` [s] while the worker was seen meanwhile (it left the view, or was a
  ghost); a track never confirmed is dropped as soon as the worker is seen without it.

Limits: a ghost that appears while the worker is not seen at all and lies within the worker's
grown region is taken for the worker (nothing in one skeleton tells them apart); the real worker
then returns as a second person. Both stay obstacles.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from proact.config import Config
from proact.geometry import Capsules
from proact.human.body import PARTS, BodyModel
from proact.human.estimate import HumanEstimate, person_part
from proact.perception.filter import FilterConfig, FilterStats, KeypointFilter, KeypointState
from proact.perception.sources import RawFrame

__all__ = ["PeopleTracker", "TrackerConfig", "match_cost"]

FloatArray = NDArray[np.float64]


class TrackerConfig(Config):
    """Parameters of `PeopleTracker` (module docstring); `filter` is every track's filter."""

    filter: FilterConfig = FilterConfig()
    max_people: int = Field(4, ge=1)  # tracks kept at most (the worker included)
    retire_after: float = Field(1.0, gt=0.0)  # [s] another person unseen this long is dropped
    min_keypoints: int = Field(3, ge=1)  # finite keypoints a skeleton needs to start a track


def match_cost(f: KeypointFilter, z: FloatArray, t: float) -> float:
    """`KeypointFilter.match_cost`: how well skeleton `z` (9, 3) at `t` fits the person of `f`
    (inf: incompatible; else [m], lower is better)."""
    return f.match_cost(z, t)


@dataclass
class _Person:
    filter: KeypointFilter
    last_seen: float  # [s] stamp of the newest skeleton given to it


class PeopleTracker:
    """Several people, one `KeypointFilter` each (module docstring). Same interface as
    `KeypointFilter`: `update(frame)`, `step(t, frames)`, `estimate(t)`, `predict(t, taus)`,
    `keypoints(t)` (the worker's), `stats` (the worker's filter's)."""

    def __init__(self, config: TrackerConfig | None = None, body: BodyModel | None = None) -> None:
        self.config = config or TrackerConfig()
        self.body = body or BodyModel()
        self.reset()

    def reset(self) -> None:
        """Forget every person."""
        self._people: list[_Person] = [self._new(-np.inf)]
        self._cache: tuple[tuple[float, int], HumanEstimate] | None = None
        self._frames = 0

    def _new(self, t: float) -> _Person:
        return _Person(KeypointFilter(self.config.filter, self.body), t)

    @property
    def people(self) -> int:
        """Tracks held (the worker's, even before anything is seen, and the others')."""
        return len(self._people)

    @property
    def worker(self) -> KeypointFilter:
        """The worker's filter (person 0)."""
        return self._people[0].filter

    @property
    def stats(self) -> FilterStats:
        return self.worker.stats

    # ------------------------------------------------------------------ update

    def update(self, frame: RawFrame) -> None:
        """Associate the frame's skeletons with the people and update their filters."""
        self._frames += 1
        t = float(frame.stamp)
        skels = frame.skeletons
        if not np.isfinite(t):
            self.worker.update(frame)  # counted there as a bad stamp
            return
        n_min = self.config.min_keypoints
        usable = [int(np.isfinite(s).all(axis=1).sum()) >= n_min for s in skels]
        cost = np.full((len(self._people), len(skels)), np.inf)
        for i, p in enumerate(self._people):
            for j, z in enumerate(skels):
                if usable[j]:
                    cost[i, j] = match_cost(p.filter, z, t)
        taken: dict[int, int] = {}  # skeleton -> person
        free_people = set(range(len(self._people)))
        while cost.size:  # greedy, lowest cost first (a few people x a few skeletons)
            pi, sj = (int(k) for k in np.unravel_index(int(np.argmin(cost)), cost.shape))
            if not np.isfinite(cost[pi, sj]):
                break
            taken[sj] = pi
            free_people.discard(pi)
            cost[pi, :] = np.inf
            cost[:, sj] = np.inf
        for j in range(len(skels)):
            if j in taken or not usable[j]:
                continue
            # No person fits: the worker's track if it has no data yet, else a new person.
            spare = [i for i in sorted(free_people) if not self._people[i].filter.stats.frames]
            if spare:
                taken[j] = spare[0]
                free_people.discard(spare[0])
            elif len(self._people) < self.config.max_people:
                self._people.append(self._new(t))
                taken[j] = len(self._people) - 1
        for j, i in taken.items():
            p = self._people[i]
            p.filter.update(RawFrame(t, skels[j], frame.arrival))
            p.last_seen = max(p.last_seen, t)
        if 0 not in taken.values():  # the worker saw nothing: count the frame as missing
            self.worker.update(RawFrame(t, np.full_like(frame.keypoints, np.nan), frame.arrival))
        self._tidy(t)

    def _tidy(self, t: float) -> None:
        """Promote the first tracked person to worker if the worker is not tracked; drop the
        other people who are gone (module docstring)."""
        if not self.worker.tracked:
            first = next((k for k, p in enumerate(self._people) if p.filter.tracked), None)
            if first is not None:
                self._people.insert(0, self._people.pop(first))
        seen = self._people[0].last_seen
        keep = [self._people[0]]
        for p in self._people[1:]:
            gone = seen - p.last_seen > (self.config.retire_after if p.filter.tracked else 0.0)
            if not gone:
                keep.append(p)
        self._people = keep

    def update_all(self, frames: Iterable[RawFrame]) -> None:
        for f in frames:
            self.update(f)

    def step(self, t: float, frames: Iterable[RawFrame] = ()) -> HumanEstimate:
        """Take the frames that arrived by `t` [s], return the estimate at `t`."""
        self.update_all(frames)
        return self.estimate(t)

    def take(
        self, t: float, frames: Iterable[RawFrame] = (), *, ahead: float | None = None
    ) -> None:
        """`step` without building its estimate (`KeypointFilter.take` per person, with
        `ahead`, the time of the estimate likely asked for next): every later call gives what
        it gives after `step`, bit for bit."""
        self.update_all(frames)
        if self._cache is not None and self._cache[0] == (float(t), self._frames):
            return  # `estimate(t)` would hand out its cached estimate and change nothing
        for p in self._people:
            p.filter.take(t, ahead=ahead)

    # ------------------------------------------------------------------ output

    def keypoints(self, t: float | FloatArray) -> KeypointState:
        """The worker's keypoints at `t` (see `KeypointFilter.keypoints`)."""
        return self.worker.keypoints(t)

    def estimate(self, t: float) -> HumanEstimate:
        """Every tracked person's parts at `t` [s], the worker first (module docstring)."""
        key = (float(t), self._frames)
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, _join([p.filter.estimate(t) for p in self._people]))
        return self._cache[1]

    def predict(self, t: float, taus: Sequence[float]) -> list[HumanEstimate]:
        """Estimates at t + tau of every tracked person (see `KeypointFilter.predict`)."""
        per = [p.filter.predict(t, taus) for p in self._people]
        return [_join(list(ests)) for ests in zip(*per, strict=True)]


def _join(ests: list[HumanEstimate]) -> HumanEstimate:
    """One estimate of several people: the first's parts as they are, then every other valid
    one's with suffixed names; validity, stamp, age and lost of the first."""
    first = ests[0]
    others = [e for e in ests[1:] if e.valid]
    if not others or not first.valid:
        return first
    people = [first, *others]
    names: list[str] = []
    for k, e in enumerate(people):
        names.extend(person_part(n, k) for n in (e.capsules.names or PARTS))
    cat = np.concatenate

    def safe(e: HumanEstimate, end: str) -> FloatArray:
        v = getattr(e, end)
        assert v is not None
        return np.asarray(v)

    return HumanEstimate(
        Capsules(
            cat([e.capsules.a for e in people]),
            cat([e.capsules.b for e in people]),
            cat([e.capsules.radius for e in people]),
            tuple(names),
        ),
        cat([e.vel_a for e in people]),
        cat([e.vel_b for e in people]),
        cat([e.pos_bound for e in people]),
        cat([e.vel_bound for e in people]),
        True,
        first.stamp,
        first.age,
        cat([safe(e, "safe_a") for e in people]),
        cat([safe(e, "safe_b") for e in people]),
        first.lost,
        cat([np.full(len(e.capsules), k, dtype=np.intp) for k, e in enumerate(people)]),
        bound_a=cat([e.pos_bound if e.bound_a is None else e.bound_a for e in people]),
        bound_b=cat([e.pos_bound if e.bound_b is None else e.bound_b for e in people]),
    )

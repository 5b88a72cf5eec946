"""The human state the controller acts on: capsules, their velocities and uncertainty bounds.

A `HumanEstimate` is what perception hands to the safety controller and the planner each
tick, for the time `stamp` it is asked for (ask for the time the command applies, e.g. now +
the control period: the estimate is predicted to it). The contract (`check_estimate` checks the
parts of it that one estimate can show; tests/perception measure the rest):

- **Validity.** `valid` is True when there is a usable estimate: a person has been tracked
  (confirmed keypoints) since the filter started. With nothing seen at all it is False, with no
  capsules, and `lost` is True.
- **Every part, always.** While valid, every part of `proact.human.body.PARTS` of the tracked
  person is present, whatever was seen: a part whose keypoints were never seen (e.g. the nose
  occluded from the start) or are not believed yet is placed from the body model relative to
  what is seen, with a bound that holds every body of stature 1.50-2.00 m
  (`proact.perception.bodyprior`). Nothing is ever NaN or inf.
- **Covering bounds.** The true capsule axis end points of each part lie within `pos_bound`
  (n,) [m] of `safe_a`, `safe_b` (n, 3) [m], and their velocities within `vel_bound` (n,) [m/s]
  of `vel_a`, `vel_b` (n, 3) [m/s], with the probability the filter states and the tests
  measure (target 99.9 % per tick and part, over the simulated sensor's faults), as long as
  the person moves within the modelled envelope (keypoint speed <= 2 m/s, acceleration
  <= 25 m/s^2, segment lengths in the anthropometric ranges).
- **Honest growth.** While no data arrive the bounds grow at that envelope and never shrink
  (successive estimates at non-decreasing times): there is no timeout to "no human". `age` [s]
  is the time since the newest accepted measurement; `lost` is True once it exceeds the
  filter's `lost_after` (the control side's cue for its fail-safe retreat), while `valid` stays
  True and the region keeps growing.
- **Two centres.** `capsules` holds the planning centres: a smooth best estimate that does not
  jump with a glitch, an occlusion or a body-model placement. The safety balls are `safe_a`,
  `safe_b` + `pos_bound` (+ the capsule radius): the tightest balls known to hold the truth,
  whose centres may lie elsewhere (e.g. on the neighbour keypoint of a long-hidden wrist, or
  between an established track and a not yet confirmed re-acquisition). A safety controller uses
  `safe_capsules` (or `for_safety()`); `plan_bound` is the covering radius around the planning
  centres. By default (`safe_a`/`safe_b` not given) both are the same, as for ground truth.
- **More than one person.** `person` (n,) numbers the person each capsule belongs to: 0 is the
  tracked worker (part names as in `PARTS`), further people (a second person, or a ghost
  skeleton that could not be ruled out) follow with names suffixed ``#1``, ``#2``, ... (e.g.
  ``head#1``). A safety spec does not know those names, so they count as avoided with the
  largest d_min. `parts(names)` keeps every person's parts of the named kinds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from proact.errors import PerceptionError
from proact.geometry import Capsules
from proact.human.body import PARTS

__all__ = ["HumanEstimate", "base_part", "check_estimate", "person_part"]

FloatArray = NDArray[np.float64]


def _zeros3() -> FloatArray:
    return np.zeros((0, 3))


def _zeros() -> FloatArray:
    return np.zeros(0)


def person_part(part: str, person: int) -> str:
    """Capsule name of `part` of person `person` (0: the worker, plain name; else ``part#k``)."""
    return part if person == 0 else f"{part}#{person}"


def base_part(name: str) -> str:
    """The part kind of a capsule name: ``"head#1"`` -> ``"head"``."""
    return name.split("#", 1)[0]


@dataclass(frozen=True)
class HumanEstimate:
    """Human capsules with velocities and bounds at time `stamp` (see module docstring)."""

    capsules: Capsules = field(default_factory=Capsules.empty)
    vel_a: FloatArray = field(default_factory=_zeros3)  # (n, 3) [m/s]
    vel_b: FloatArray = field(default_factory=_zeros3)  # (n, 3) [m/s]
    pos_bound: FloatArray = field(default_factory=_zeros)  # (n,) [m] around safe_a / safe_b
    vel_bound: FloatArray = field(default_factory=_zeros)  # (n,) [m/s]
    valid: bool = False
    stamp: float = 0.0  # [s]
    age: float = 0.0  # [s]
    safe_a: FloatArray | None = None  # (n, 3) [m] safety-ball centres; None: capsules.a
    safe_b: FloatArray | None = None  # (n, 3) [m]; None: capsules.b
    lost: bool | None = None  # no data for longer than lost_after; None: `not valid`
    person: NDArray[np.intp] | None = None  # (n,) person of each capsule; None: all 0
    # (n,) [m] per-end position bounds around safe_a, resp. safe_b (each <= pos_bound, which
    # stays the bound of both ends); None: pos_bound for that end. A true axis point
    # a' + t (b' - a') then lies within (1 - t) bound_a + t bound_b of safe_a + t (safe_b -
    # safe_a) (convexity), so the part lies in a tapered capsule (`proact.control.ssa`).
    bound_a: FloatArray | None = None
    bound_b: FloatArray | None = None

    def __post_init__(self) -> None:
        n = len(self.capsules)
        for name in ("vel_a", "vel_b"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), float).reshape(n, 3))
        for name in ("pos_bound", "vel_bound"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), float).reshape(n))
        for name, default in (("safe_a", self.capsules.a), ("safe_b", self.capsules.b)):
            v = getattr(self, name)
            object.__setattr__(
                self, name, default if v is None else np.asarray(v, float).reshape(n, 3)
            )
        if self.lost is None:
            object.__setattr__(self, "lost", not self.valid)
        p = np.zeros(n, np.intp) if self.person is None else np.asarray(self.person, np.intp)
        object.__setattr__(self, "person", p.reshape(n))
        for name in ("bound_a", "bound_b"):
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, float).reshape(n)
                if (v > self.pos_bound + 1e-12).any():
                    raise PerceptionError(f"HumanEstimate: {name} exceeds pos_bound")
                object.__setattr__(self, name, v)

    @classmethod
    def _trusted(
        cls,
        capsules: Capsules,
        vel_a: FloatArray,
        vel_b: FloatArray,
        pos_bound: FloatArray,
        vel_bound: FloatArray,
        valid: bool,
        stamp: float,
        age: float,
        safe_a: FloatArray,
        safe_b: FloatArray,
        lost: bool,
        bound_a: FloatArray | None = None,
        bound_b: FloatArray | None = None,
        person: NDArray[np.intp] | None = None,
    ) -> HumanEstimate:
        """An estimate from arrays an internal producer guarantees (float64; vel_a, vel_b,
        safe_a, safe_b (n, 3) and the bounds (n,) for the n capsules; bound_a, bound_b each
        <= pos_bound; `person` (n,) intp, None: person 0 for every capsule), without the
        conversions and reshapes of the checked constructor: for the perception loop, which
        builds every estimate from arrays it owns, and `parts`."""
        est = object.__new__(cls)
        for name, value in (
            ("capsules", capsules),
            ("vel_a", vel_a),
            ("vel_b", vel_b),
            ("pos_bound", pos_bound),
            ("vel_bound", vel_bound),
            ("valid", valid),
            ("stamp", stamp),
            ("age", age),
            ("safe_a", safe_a),
            ("safe_b", safe_b),
            ("lost", lost),
            ("person", np.zeros(len(capsules), np.intp) if person is None else person),
            ("bound_a", bound_a),
            ("bound_b", bound_b),
        ):
            object.__setattr__(est, name, value)
        return est

    @property
    def n_people(self) -> int:
        """Number of people the estimate holds (0 when it holds no capsule)."""
        assert self.person is not None
        return int(self.person.max()) + 1 if self.person.size else 0

    @property
    def safe_capsules(self) -> Capsules:
        """The capsules on the safety-ball centres (inflate by `pos_bound` to cover the truth)."""
        assert self.safe_a is not None and self.safe_b is not None
        if self.safe_a is self.capsules.a and self.safe_b is self.capsules.b:
            return self.capsules
        c = self.capsules
        return Capsules(self.safe_a, self.safe_b, c.radius, c.names)

    @property
    def plan_bound(self) -> FloatArray:
        """(n,) [m] covering radius around the planning centres `capsules`:
        pos_bound + the distance from each planning end point to its safety centre."""
        assert self.safe_a is not None and self.safe_b is not None
        if self.safe_a is self.capsules.a and self.safe_b is self.capsules.b:
            return self.pos_bound
        da = np.linalg.norm(self.capsules.a - self.safe_a, axis=1)
        db = np.linalg.norm(self.capsules.b - self.safe_b, axis=1)
        return np.asarray(self.pos_bound + np.maximum(da, db))

    def for_safety(self) -> HumanEstimate:
        """This estimate with the safety-ball centres as its capsules (what a safety filter
        that reads `capsules` and `pos_bound` should be given)."""
        caps = self.safe_capsules
        if caps is self.capsules:
            return self
        return HumanEstimate(
            caps,
            self.vel_a,
            self.vel_b,
            self.pos_bound,
            self.vel_bound,
            self.valid,
            self.stamp,
            self.age,
            lost=self.lost,
            person=self.person,
            bound_a=self.bound_a,
            bound_b=self.bound_b,
        )

    @classmethod
    def exact(
        cls,
        capsules: Capsules,
        vel_a: FloatArray | None = None,
        vel_b: FloatArray | None = None,
        stamp: float = 0.0,
    ) -> HumanEstimate:
        """A perfectly known human (ground truth): zero bounds."""
        n = len(capsules)
        return cls(
            capsules,
            np.zeros((n, 3)) if vel_a is None else vel_a,
            np.zeros((n, 3)) if vel_b is None else vel_b,
            np.zeros(n),
            np.zeros(n),
            True,
            stamp,
            0.0,
        )

    @classmethod
    def none(cls, stamp: float = 0.0, age: float = float("inf")) -> HumanEstimate:
        """No usable estimate (nothing tracked): the controller must act on the worst case."""
        return cls(valid=False, stamp=stamp, age=age, lost=True)

    def parts(self, names: tuple[str, ...] | list[str]) -> HumanEstimate:
        """The estimate restricted to the parts of the named kinds (of every person) present.

        When every present part is kept the estimate itself is returned (no copy: the
        planner restricts an already restricted estimate every tick).
        """
        have = self.capsules.names or ()
        wanted = set(names)
        idx = [i for i, n in enumerate(have) if base_part(n) in wanted]
        if self.capsules.names is not None and len(idx) == len(have):
            return self
        assert self.safe_a is not None and self.safe_b is not None and self.person is not None
        assert self.lost is not None
        same = self.safe_a is self.capsules.a and self.safe_b is self.capsules.b
        caps = self.capsules.subset(idx)
        # Rows of a checked estimate are a checked estimate: no re-validation (a per-tick call).
        return HumanEstimate._trusted(
            caps,
            self.vel_a[idx],
            self.vel_b[idx],
            self.pos_bound[idx],
            self.vel_bound[idx],
            self.valid,
            self.stamp,
            self.age,
            caps.a if same else self.safe_a[idx],
            caps.b if same else self.safe_b[idx],
            self.lost,
            None if self.bound_a is None else self.bound_a[idx],
            None if self.bound_b is None else self.bound_b[idx],
            self.person[idx],
        )


def check_estimate(est: HumanEstimate, parts: tuple[str, ...] = PARTS) -> None:
    """Raise `PerceptionError` naming every violated clause of the contract one estimate can
    show (module docstring): finite arrays of consistent shapes, non-negative bounds, a finite
    stamp and age >= 0, valid -> every part of `parts` of person 0 present once (and every
    other person's too), not valid -> lost and no capsules, names unique."""
    problems: list[str] = []
    n = len(est.capsules)
    arrays = {
        "capsules.a": est.capsules.a,
        "capsules.b": est.capsules.b,
        "safe_a": est.safe_a,
        "safe_b": est.safe_b,
        "vel_a": est.vel_a,
        "vel_b": est.vel_b,
        "pos_bound": est.pos_bound,
        "vel_bound": est.vel_bound,
    }
    for name in ("bound_a", "bound_b"):
        v = getattr(est, name)
        if v is not None:
            arrays[name] = v
            if (v < 0).any():
                problems.append(f"negative {name}")
    for name, arr in arrays.items():
        if arr is None or not np.isfinite(arr).all():
            problems.append(f"{name} is not finite")
    if (est.pos_bound < 0).any() or (est.vel_bound < 0).any():
        problems.append("negative bound")
    if not np.isfinite(est.stamp):
        problems.append(f"stamp {est.stamp} is not finite")
    if not est.age >= 0:
        problems.append(f"age {est.age} is not >= 0")
    names = est.capsules.names
    if n and names is None:
        problems.append("capsules have no names")
    names = names or ()
    if len(set(names)) != len(names):
        problems.append(f"duplicate part names {names}")
    if est.valid:
        assert est.person is not None
        for k in range(est.n_people):
            want = {person_part(p, k) for p in parts}
            missing = sorted(want - set(names))
            if missing:
                problems.append(f"valid estimate lacks parts {missing}")
    else:
        if n:
            problems.append("invalid estimate holds capsules")
        if not est.lost:
            problems.append("invalid estimate is not lost")
    if problems:
        raise PerceptionError("HumanEstimate contract: " + "; ".join(problems))

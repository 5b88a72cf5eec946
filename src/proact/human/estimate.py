"""The human state the controller acts on: capsules, their velocities and uncertainty bounds.

A `HumanEstimate` is what perception hands to the safety controller and the planner each
tick. Its guarantees (the contract the perception filter must honour):

- `capsules` holds only parts with a current estimate (names from `proact.human.body.PARTS`);
  no NaN ever.
- `vel_a`, `vel_b` (n, 3) [m/s] are the velocities of each capsule's axis end points.
- `pos_bound` (n,) [m]: the true axis end points lie within this distance of the estimate;
  `vel_bound` (n,) [m/s]: likewise for their velocities. The safety controller inflates the
  capsules by `pos_bound` and takes the worst case over `vel_bound` (robust SSA).
- `valid` is False when there is no usable estimate at all (no data for too long): the
  safety controller must then act on the worst case (brake).
- `stamp` [s] is the time the estimate refers to; `age` [s] how stale its newest data are.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from proact.geometry import Capsules

__all__ = ["HumanEstimate"]

FloatArray = NDArray[np.float64]


def _zeros3() -> FloatArray:
    return np.zeros((0, 3))


def _zeros() -> FloatArray:
    return np.zeros(0)


@dataclass(frozen=True)
class HumanEstimate:
    """Human capsules with velocities and bounds at time `stamp` (see module docstring)."""

    capsules: Capsules = field(default_factory=Capsules.empty)
    vel_a: FloatArray = field(default_factory=_zeros3)  # (n, 3) [m/s]
    vel_b: FloatArray = field(default_factory=_zeros3)  # (n, 3) [m/s]
    pos_bound: FloatArray = field(default_factory=_zeros)  # (n,) [m]
    vel_bound: FloatArray = field(default_factory=_zeros)  # (n,) [m/s]
    valid: bool = False
    stamp: float = 0.0  # [s]
    age: float = 0.0  # [s]

    def __post_init__(self) -> None:
        n = len(self.capsules)
        for name in ("vel_a", "vel_b"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), float).reshape(n, 3))
        for name in ("pos_bound", "vel_bound"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), float).reshape(n))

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
        """No usable estimate: the controller must act on the worst case."""
        return cls(valid=False, stamp=stamp, age=age)

    def parts(self, names: tuple[str, ...] | list[str]) -> HumanEstimate:
        """The estimate restricted to the named parts that are present.

        When every present part is named the estimate itself is returned (no copy: the
        planner restricts an already restricted estimate every tick).
        """
        have = self.capsules.names or ()
        wanted = set(names)
        idx = [i for i, n in enumerate(have) if n in wanted]
        if self.capsules.names is not None and len(idx) == len(have):
            return self
        return HumanEstimate(
            self.capsules.subset(idx),
            self.vel_a[idx],
            self.vel_b[idx],
            self.pos_bound[idx],
            self.vel_bound[idx],
            self.valid,
            self.stamp,
            self.age,
        )

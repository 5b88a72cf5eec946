"""Time laws of point-to-point motion: the minimum-jerk profile and the rest-ending quintic.

One home for the two polynomials every mover in proact uses (the planner's first guess and
fallback, the simulated worker's reaches and container turns, the synthetic reach generators):

- `minimum_jerk(s)`: the minimum-jerk phase p(s) = 10 s^3 - 15 s^4 + 6 s^5 of a rest-to-rest
  move (Flash & Hogan 1985) and its derivatives dp/ds, d^2p/ds^2, with s clipped to [0, 1].
  Its peaks: dp/ds = 1.875 at s = 1/2 (`MINIMUM_JERK_PEAK_VELOCITY`), |d^2p/ds^2| = 10/sqrt(3)
  at s = 1/2 -+ sqrt(3)/6 (`MINIMUM_JERK_PEAK_ACCELERATION` = 5.7735, 5e-7 relative below it).
- `minimum_jerk_duration(delta, v_max, a_max)`: the shortest duration T [s] of such a move by
  `delta` whose peak speed 1.875 |delta| / T and peak acceleration 5.7735 |delta| / T^2 stay
  within the limits.
- `Quintic`: q(tau) = c0 + c1 tau + ... + c5 tau^5 from (q0, v0, zero acceleration) at tau = 0
  to q1 at rest (zero velocity and acceleration) at tau = T; with v0 = 0 it is the minimum-jerk
  move q0 + (q1 - q0) p(tau / T).

Units follow the caller: positions in [rad] or [m], times in [s]. Arrays are (dof,) vectors
of independent coordinates sharing one time law.

Floating point: a Python float s is evaluated with scalar arithmetic (s^3 as (s s) s), an
array with NumPy's (s**3 is a correctly rounded power); the two can differ in the last bit,
and each caller's results depend on the one it uses, so both are kept.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "MINIMUM_JERK_PEAK_ACCELERATION",
    "MINIMUM_JERK_PEAK_VELOCITY",
    "Quintic",
    "minimum_jerk",
    "minimum_jerk_duration",
]

FloatArray = NDArray[np.float64]

MINIMUM_JERK_PEAK_VELOCITY = 1.875  # max dp/ds (exact: 15/8)
MINIMUM_JERK_PEAK_ACCELERATION = 5.7735  # max |d^2p/ds^2| (10/sqrt(3) = 5.7735027), 5 digits


@overload
def minimum_jerk(s: float) -> tuple[float, float, float]: ...


@overload
def minimum_jerk(s: NDArray[np.floating]) -> tuple[FloatArray, FloatArray, FloatArray]: ...


def minimum_jerk(
    s: float | NDArray[np.floating],
) -> tuple[float, float, float] | tuple[FloatArray, FloatArray, FloatArray]:
    """Minimum-jerk phase p(s) = 10 s^3 - 15 s^4 + 6 s^5, dp/ds and d^2p/ds^2, s clipped to [0, 1].

    A scalar (Python or NumPy float) gives three floats by scalar arithmetic; an array gives
    three arrays of its shape.
    """
    if isinstance(s, (float, int)):
        t = min(max(s, 0.0), 1.0)
        t2 = t * t
        t3 = t2 * t
        p = t3 * (10.0 - 15.0 * t + 6.0 * t2)
        dp = 30.0 * t2 * (1.0 - t) ** 2
        ddp = 60.0 * t * (1.0 - 3.0 * t + 2.0 * t2)
        return p, dp, ddp
    u = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    pa = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
    dpa = 30.0 * u**2 * (1.0 - u) ** 2
    ddpa = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u**2)
    return pa, dpa, ddpa


def minimum_jerk_duration(delta: ArrayLike, v_max: ArrayLike, a_max: ArrayLike) -> float:
    """Shortest duration T [s] of a rest-to-rest minimum-jerk move by `delta` (dof,) whose peak
    speed 1.875 |delta| / T stays within `v_max` (dof,) and peak acceleration
    5.7735 |delta| / T^2 within `a_max` (dof,; inf or nan: unlimited; the true peak is 5e-7
    relative above that). 0 for no move."""
    d = np.abs(np.asarray(delta, dtype=np.float64))
    a = np.asarray(a_max, dtype=np.float64)
    t_v = MINIMUM_JERK_PEAK_VELOCITY * d / np.asarray(v_max, dtype=np.float64)
    t_a = np.sqrt(MINIMUM_JERK_PEAK_ACCELERATION * d / np.where(np.isfinite(a), a, np.inf))
    return float(max(np.max(t_v), np.max(t_a), 0.0))


@dataclass(frozen=True)
class Quintic:
    """q(tau) = c0 + c1 tau + c2 tau^2 + ... + c5 tau^5 on tau in [0, T] [s].

    coef: (6, dof) the coefficients c0..c5; T: the duration [s]. Build it from boundary
    conditions with `Quintic.to_rest`.
    """

    coef: FloatArray
    T: float

    @classmethod
    def to_rest(cls, q0: FloatArray, v0: FloatArray, q1: FloatArray, T: float) -> Quintic:
        """The quintic from q0 with velocity v0 and zero acceleration at tau = 0 to q1 with
        zero velocity and acceleration at tau = T > 0 (q0, v0, q1 (dof,))."""
        # q(tau) = q0 + v0 tau + c3 tau^3 + c4 tau^4 + c5 tau^5 (c2 = 0: zero start
        # acceleration); q(T) = q1, q'(T) = 0, q''(T) = 0 for c3, c4, c5.
        d = q1 - q0 - v0 * T
        A = np.array(
            [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
        )
        rhs = np.stack([d, -v0, np.zeros_like(v0)])
        c345 = np.linalg.solve(A, rhs)
        return cls(np.vstack([q0, v0, np.zeros_like(q0), c345]), T)

    def evaluate(self, tau: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q, dq/dtau, d^2q/dtau^2 at times `tau` (...,) [s] (not clipped): each (..., dof)."""
        tau_ = np.asarray(tau, dtype=np.float64)[..., None]
        c0, c1, c2, c3, c4, c5 = self.coef
        q = c0 + tau_ * (c1 + tau_ * (c2 + tau_ * (c3 + tau_ * (c4 + tau_ * c5))))
        dq = c1 + tau_ * (2 * c2 + tau_ * (3 * c3 + tau_ * (4 * c4 + tau_ * 5 * c5)))
        ddq = 2 * c2 + tau_ * (6 * c3 + tau_ * (12 * c4 + tau_ * 20 * c5))
        return q, dq, ddq

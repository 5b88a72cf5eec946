"""Human-like movement primitives: minimum-jerk segments, movement times, arm IK, trunk posture.

Everything here is a pure function of its arguments (no random state); the worker model
(`proact.human.worker`) draws the random parts and calls these.

- `Segment`: a quintic from (p0, v0, a0) to p1 at rest over a duration T, the minimum-jerk
  profile when v0 = a0 = 0 (Flash & Hogan 1985: s(τ) = 10τ³ - 15τ⁴ + 6τ⁵, peak speed
  1.875 D / T). A via-point offset `bump` bends the path: p += bump · 4σ(1 - σ), σ the
  minimum-jerk phase, which keeps zero velocity and acceleration at both ends. A new
  segment started from another's (pos, vel, acc) continues it smoothly (a change of mind).
- `movement_time`: Fitts' law in Shannon form, T = a + b log2(D / W + 1) [s].
- `elbow_position`: two-link arm inverse kinematics (shoulder fixed, upper-arm and forearm
  lengths given); the elbow lies on the circle of solutions, on the side of a hint direction.
- `trunk_keypoints`: nose, neck, shoulders and mid-hip of an upright-or-leaning trunk.

Frames: the worker's *canonical* frame is the world frame with y multiplied by the side
sign (+1 right-handed, -1 left-handed), so the working arm is always on +y; forward is -x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from proact.trajectory import minimum_jerk as min_jerk  # re-export: the worker's name for it

__all__ = [
    "BodyDims",
    "Segment",
    "elbow_position",
    "min_jerk",
    "movement_time",
    "trunk_keypoints",
]

FloatArray = NDArray[np.float64]


def movement_time(distance: float, width: float, a: float, b: float) -> float:
    """Fitts' law (Shannon form) T = a + b log2(D / W + 1) [s] for `distance`, `width` [m]."""
    return a + b * math.log2(max(distance, 0.0) / width + 1.0)


@dataclass
class Segment:
    """A quintic movement of a point (or any vector) from `p0` to `p1` starting at `t0` [s].

    Boundary conditions: position p0, velocity v0 [/s] and acceleration a0 [/s²] at t0;
    position p1 at rest at t0 + T. With v0 = a0 = 0 this is the minimum-jerk movement.
    `bump` (same shape as p0) is the via-point offset at mid-movement (path curvature).
    Before t0 the segment is at p0, after t0 + T at p1.
    """

    t0: float  # [s]
    T: float  # [s] duration, > 0
    p0: FloatArray
    p1: FloatArray
    v0: FloatArray | None = None
    a0: FloatArray | None = None
    bump: FloatArray | None = None

    @classmethod
    def hold(cls, t0: float, p: FloatArray) -> Segment:
        """Stay at `p` (a zero-length movement)."""
        return cls(t0, 1e-6, p.copy(), p.copy())

    @property
    def t_end(self) -> float:
        return self.t0 + self.T

    def done(self, t: float) -> bool:
        return t >= self.t0 + self.T - 1e-9

    def _tau(self, t: float) -> float:
        return (t - self.t0) / self.T

    def pos(self, t: float) -> FloatArray:
        tau = self._tau(t)
        if tau >= 1.0:
            return self.p1.copy()
        if tau <= 0.0:
            return self.p0.copy()
        s, _, _ = min_jerk(tau)
        p = self.p0 + (self.p1 - self.p0) * s
        if self.v0 is not None or self.a0 is not None:
            t2, t3 = tau * tau, tau**3
            if self.v0 is not None:
                p = p + self.v0 * (self.T * (tau - 6.0 * t3 + 8.0 * t3 * tau - 3.0 * t3 * t2))
            if self.a0 is not None:
                h2 = 0.5 * t2 - 1.5 * t3 + 1.5 * t3 * tau - 0.5 * t3 * t2
                p = p + self.a0 * (self.T**2 * h2)
        if self.bump is not None:
            p = p + self.bump * (4.0 * s * (1.0 - s))
        return p

    def vel(self, t: float) -> FloatArray:
        """Velocity [/s] at `t` (zero outside the segment)."""
        tau = self._tau(t)
        if tau <= 0.0 or tau >= 1.0:
            return np.zeros_like(self.p0)
        s, ds, _ = min_jerk(tau)
        v = (self.p1 - self.p0) * (ds / self.T)
        t2, t3 = tau * tau, tau**3
        if self.v0 is not None:
            v = v + self.v0 * (1.0 - 18.0 * t2 + 32.0 * t3 - 15.0 * t2 * t2)
        if self.a0 is not None:
            v = v + self.a0 * (self.T * (tau - 4.5 * t2 + 6.0 * t3 - 2.5 * t2 * t2))
        if self.bump is not None:
            v = v + self.bump * (4.0 * (1.0 - 2.0 * s) * ds / self.T)
        return v

    def acc(self, t: float) -> FloatArray:
        """Acceleration [/s²] at `t` (zero outside the segment)."""
        tau = self._tau(t)
        if tau <= 0.0 or tau >= 1.0:
            return np.zeros_like(self.p0)
        s, ds, dds = min_jerk(tau)
        T2 = self.T**2
        a = (self.p1 - self.p0) * (dds / T2)
        t2 = tau * tau
        if self.v0 is not None:
            a = a + self.v0 * ((-36.0 * tau + 96.0 * t2 - 60.0 * t2 * tau) / self.T)
        if self.a0 is not None:
            a = a + self.a0 * (1.0 - 9.0 * tau + 18.0 * t2 - 10.0 * t2 * tau)
        if self.bump is not None:
            a = a + self.bump * (4.0 * ((1.0 - 2.0 * s) * dds - 2.0 * ds * ds) / T2)
        return a


@dataclass(frozen=True)
class BodyDims:
    """Segment lengths [m] of one person, from stature after Drillis & Contini (Winter's table).

    Heights are above the table top (z = 0), for a person standing at a table of
    `table_height` [m] (floor to table top).
    """

    upper_arm: float  # shoulder to elbow [m]
    forearm: float  # elbow to wrist [m]
    shoulder_half_width: float  # neck to each shoulder joint [m]
    trunk: float  # mid-hip to neck [m]
    neck_nose: float  # neck to nose [m]
    hip_height: float  # mid-hip above the table top [m]

    @classmethod
    def from_stature(cls, stature: float, table_height: float) -> BodyDims:
        """Dimensions of a person of `stature` [m] at a table `table_height` [m] high."""
        H = stature
        return cls(
            upper_arm=0.186 * H,
            forearm=0.146 * H,
            shoulder_half_width=0.105 * H,
            trunk=0.290 * H,
            neck_nose=0.115 * H,
            hip_height=0.530 * H - table_height,
        )

    @property
    def reach(self) -> float:
        """Shoulder-to-wrist length of the straight arm [m]."""
        return self.upper_arm + self.forearm


def elbow_position(
    shoulder: FloatArray,
    wrist: FloatArray,
    upper_arm: float,
    forearm: float,
    hint: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Elbow (3,) and the reachable wrist (3,) for a wrist target, by two-link IK.

    The elbow lies on the circle of points `upper_arm` from the shoulder and `forearm` from
    the wrist, at the point nearest the direction `hint` (3,) (e.g. down and outward). A
    target beyond reach is pulled onto the reachable sphere (straight arm, slightly bent) and
    one too close is pushed out; the returned wrist is the one the elbow fits.
    """
    sx, sy, sz = float(shoulder[0]), float(shoulder[1]), float(shoulder[2])
    dx, dy, dz = float(wrist[0]) - sx, float(wrist[1]) - sy, float(wrist[2]) - sz
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    d_max = 0.999 * (upper_arm + forearm)
    d_min = abs(upper_arm - forearm) + 1e-3
    if d < 1e-9:
        dx, dy, dz, d = 0.0, 0.0, -1.0, 1.0
    ux, uy, uz = dx / d, dy / d, dz / d
    if d > d_max or d < d_min:
        d = min(max(d, d_min), d_max)
        wrist = np.array([sx + ux * d, sy + uy * d, sz + uz * d])
    # Distance from the shoulder to the circle's centre along u, and the circle's radius.
    a = (upper_arm**2 - forearm**2 + d * d) / (2.0 * d)
    r = math.sqrt(max(upper_arm**2 - a * a, 0.0))
    hx0, hy0, hz0 = float(hint[0]), float(hint[1]), float(hint[2])
    hu = hx0 * ux + hy0 * uy + hz0 * uz
    hx, hy, hz = hx0 - hu * ux, hy0 - hu * uy, hz0 - hu * uz
    hn = math.sqrt(hx * hx + hy * hy + hz * hz)
    if hn < 1e-6 * math.sqrt(hx0 * hx0 + hy0 * hy0 + hz0 * hz0) + 1e-12:
        # The hint lies along the arm: any perpendicular will do.
        hx, hy, hz = (0.0, uz, -uy) if abs(ux) < 0.9 else (-uz, 0.0, ux)
    # Second Gram-Schmidt pass: h exactly perpendicular to u, to rounding.
    hu = hx * ux + hy * uy + hz * uz
    hx, hy, hz = hx - hu * ux, hy - hu * uy, hz - hu * uz
    hn = math.sqrt(hx * hx + hy * hy + hz * hz)
    k = r / hn
    elbow = np.array([sx + ux * a + hx * k, sy + uy * a + hy * k, sz + uz * a + hz * k])
    return elbow, wrist


def trunk_keypoints(
    dims: BodyDims,
    hip: FloatArray,
    flexion: float,
    bend: float,
    twist: float,
    head_pitch: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Nose, neck, working-side shoulder, free-side shoulder (each (3,)) in the canonical frame.

    `hip` (3,) is the mid-hip point; the trunk leans forward (toward -x) by `flexion` [rad],
    sideways toward +y by `bend` [rad] and turns by `twist` [rad] about the vertical
    (positive turns the working shoulder forward). `head_pitch` [rad] tilts the head down.
    """
    cf, sf = math.cos(flexion), math.sin(flexion)
    cb, sb = math.cos(bend), math.sin(bend)
    ux, uy, uz = -sf * cb, sb, cf * cb  # trunk axis, hip -> neck (unit)
    hx, hy, hz = float(hip[0]), float(hip[1]), float(hip[2])
    L = dims.trunk
    nx, ny, nz = hx + L * ux, hy + L * uy, hz + L * uz
    ct, st = math.cos(twist), math.sin(twist)
    # Toward the working side, turned by the twist, made perpendicular to the trunk axis.
    lx, ly, lz = -st, ct, 0.0
    dot = lx * ux + ly * uy
    lx, ly, lz = lx - dot * ux, ly - dot * uy, lz - dot * uz
    ln = math.sqrt(lx * lx + ly * ly + lz * lz)
    lx, ly, lz = lx / ln, ly / ln, lz / ln
    # forward = up x lateral: -x for an upright, untwisted trunk.
    fx, fy, fz = uy * lz - uz * ly, uz * lx - ux * lz, ux * ly - uy * lx
    drop = 0.04 * L  # shoulder joints sit slightly below the neck point
    w = dims.shoulder_half_width
    ang = 0.45 + head_pitch  # nose direction from the trunk axis, toward forward [rad]
    ca, sa = dims.neck_nose * math.cos(ang), dims.neck_nose * math.sin(ang)
    nose = np.array([nx + ca * ux + sa * fx, ny + ca * uy + sa * fy, nz + ca * uz + sa * fz])
    neck = np.array([nx, ny, nz])
    sx, sy, sz = nx - drop * ux, ny - drop * uy, nz - drop * uz
    sh_work = np.array([sx + w * lx, sy + w * ly, sz + w * lz])
    sh_free = np.array([sx - w * lx, sy - w * ly, sz - w * lz])
    return nose, neck, sh_work, sh_free

"""The safety index of the paper and its time derivative, per robot capsule x human part.

For a pair (robot capsule i, avoided human part j) with surface distance D [m] (from
`proact.robot.pair_distances`), unit normal n (human -> robot), robot witness point p with
linear Jacobian J_p, and human witness point velocity v_h [m/s]:

    Ddot     = n . (J_p dq - v_h) = g . dq - n . v_h,          g = n^T J_p  (dof,)
    phi      = d_min^2 - D^2 - lambda * Ddot                     [m^2]
    phi_dot  = -2 D Ddot - lambda * Dddot                        [m^2/s]
    Dddot    = g . u + c - n . a_h

where u = ddq is the joint acceleration (the control), a_h the acceleration of the human
witness point, and c the *drift*: the second derivative of D along the current motion with
u = 0 and a_h = 0 (robot coasting at constant joint velocity dq, human end points at constant
velocity). c holds every velocity-squared term: the derivative of the gradient along dq
(Jdot dq, centripetal terms), the turning of the normal and the sliding of the witness points
along the capsule axes.

What this module uses for c (`drift="analytic"`, the default): its closed form per pair
(`analytic_drift`): the relative acceleration of the two closest material points (the robot's
from the Lie brackets of the world joint twists, Jdot dq), the turning of the normal, and the
sliding of the closest points along the axes (parameter rates from differentiating the
closest-point conditions; zero where a parameter is clamped at an end). It needs no second
evaluation and is computed only for the pairs that get a row. Tests check it against central
differences of Ddot along the coasting motion (agreement ~1e-6 relative).

`drift="finite_difference"` (the former default, kept as a reference) takes one forward
difference of Ddot along that coasting motion,

    c = (Ddot(q + h dq, x_h + h v_h; dq, v_h) - Ddot(q, x_h; dq, v_h)) / h,

with h = `fd_step` [s]. Its truncation error is O(h |d^3D/dt^3|): measured on the Gen3 at
joint speeds of 1 rad/s, at most 3e-4 m/s^2 for h = 1e-6 s (3e-2 m/s^2 for 1e-4 s),
far below the control's effect; round-off stays near 1e-9 m/s^2. It costs one more FK +
distance evaluation. Both are exact (up to that error) for every pair, including sliding
witness points, wherever the pair distance is smooth (it is not where the closest points jump,
e.g. parallel axes; there the difference quotient is arbitrary and the closed form drops the
parameter rates). `drift="none"` sets c = 0 (the first-order
formulation common in SSA implementations; it ignores the centripetal terms, so the index can
rise faster than predicted on a rotating arm).

Robust bounds (`robust_terms`): with the human end points known to within `pos_bound` eps_p [m]
and their velocities within `vel_bound` eps_v [m/s], the true D lies in [D - eps_p, D + eps_p]
and the true Ddot in [Ddot - eps_v', Ddot + eps_v'], where eps_v' = eps_v + (eps_p / r) |v_rel|
adds the effect of the normal turning by up to ~eps_p / r (r the axis distance) on the relative
velocity v_rel. Details and the remaining assumptions are in `proact.control.ssa`.

The class `SafetyIndex` follows pink's Barrier layout: `compute_barrier` (phi per pair),
`compute_jacobian` (d phi_dot / d u per pair); the QP inequalities are built in
`proact.control.ssa`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.control import _pair_kernel
from proact.geometry import Capsules, capsule_distance_arrays
from proact.robot.model import CapsuleKinematics, Robot

__all__ = [
    "PairGeometry",
    "PairState",
    "RobustTerms",
    "SafetyIndex",
    "analytic_drift",
    "capsule_spin",
    "coasting_point_acceleration",
    "evaluate_pairs",
    "robust_terms",
]

FloatArray = NDArray[np.float64]
DriftMethod = Literal["analytic", "finite_difference", "none"]


class PairState(NamedTuple):
    """Distances and rates of every robot capsule (n) x human capsule (m) pair."""

    D: FloatArray  # (n, m) surface distance [m]
    Ddot: FloatArray  # (n, m) its rate [m/s]
    grad: FloatArray  # (n, m, dof) dD/dq
    normal: FloatArray  # (n, m, 3) unit normal, human -> robot
    t: FloatArray  # (n, m) axis parameter in [0, 1] of the human witness point
    J_points: FloatArray  # (n, m, 3, dof) linear Jacobian of the robot witness point
    r_sum: FloatArray  # (n, m) sum of the two radii [m] (axis distance = D + r_sum)

    def robot_velocity(self, dq: FloatArray) -> FloatArray:
        """(n, m, 3) velocity of every robot witness point at joint velocity dq [m/s]."""
        return self.J_points @ dq

    def columns(self, idx: NDArray[np.intp]) -> PairState:
        """The pairs of the human capsules `idx` only."""
        return PairState(*(x[:, idx] for x in self))


# Rows/columns of the cross-product matrix: (w x p)_a = sum_b sign[b, a] w[comp[b, a]] p_b.
_CROSS_COMP = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_CROSS_SIGN = np.array([[0.0, 1.0, -1.0], [-1.0, 0.0, 1.0], [1.0, -1.0, 0.0]])[:, :, None]


class PairGeometry(NamedTuple):
    """What the analytic drift needs besides `PairState`, from the same evaluation."""

    J: FloatArray  # (6, dof) world-frame joint twists (linear part at the world origin)
    support: FloatArray  # (n, dof) 1.0 where joint k moves robot capsule i
    p: FloatArray  # (n, m, 3) closest point on the robot capsule's axis [m]
    s: FloatArray  # (n, m) its axis parameter in [0, 1]
    d1: FloatArray  # (n, 3) robot axis vectors b - a [m]
    a2: FloatArray  # (m, 3) human axis start points [m]
    d2: FloatArray  # (m, 3) human axis vectors [m]


def _evaluate_full(
    robot: Robot,
    q: ArrayLike,
    dq: FloatArray,
    a2: FloatArray,
    b2: FloatArray,
    r2: FloatArray,
    vel_a: FloatArray,
    vel_b: FloatArray,
) -> tuple[PairState, PairGeometry]:
    """`evaluate_pairs` on raw human arrays a2, b2 (m, 3), r2 (m,) (not validated), with the
    geometry the analytic drift uses."""
    kin = robot.capsule_kinematics(q)
    got = _pair_kernel.evaluate_arrays(
        kin.a, kin.b, kin.radius, a2, b2, r2, kin.J, kin.support, vel_a, vel_b
    )
    if got is not None:  # the compiled kernel, equal bit for bit (`proact.control._pair_kernel`)
        dist, normal, s, t, p, J_points, vn_h, r_sum, d1, d2 = got
        n, m = dist.shape
        # The two products whose rounding depends on the shapes stay NumPy's (module docstring
        # of `_pair_kernel`).
        grad = np.matmul(normal[:, :, None, :], J_points).reshape(n, m, kin.J.shape[1])
        pairs = PairState(dist, grad @ dq - vn_h, grad, normal, t, J_points, r_sum)
        return pairs, PairGeometry(kin.J, kin.support, p, s, d1, a2, d2)
    return _evaluate_numpy(kin, dq, a2, b2, r2, vel_a, vel_b)


def _evaluate_numpy(
    kin: CapsuleKinematics,
    dq: FloatArray,
    a2: FloatArray,
    b2: FloatArray,
    r2: FloatArray,
    vel_a: FloatArray,
    vel_b: FloatArray,
) -> tuple[PairState, PairGeometry]:
    """`_evaluate_full` in NumPy calls: the reference of the compiled kernel."""
    dist, pa, _, normal, s, t, p = capsule_distance_arrays(kin.a, kin.b, kin.radius, a2, b2, r2)
    n, m = dist.shape
    dof = kin.J.shape[1]
    # Witness-point Jacobians from the joints' world Jacobian columns (v_k; w_k):
    # J_p[:, k] = support_ik (v_k + w_k x p)  (the formula of `pair_distances`).
    Q = (_CROSS_SIGN * kin.J[3:][_CROSS_COMP]).reshape(3, 3 * dof)  # p @ Q -> (w_k x p)_k
    J_points = (pa.reshape(n * m, 3) @ Q).reshape(n, m, 3, dof)
    J_points += kin.J[:3]
    J_points *= kin.support[:, None, None, :]
    grad = np.matmul(normal[:, :, None, :], J_points).reshape(n, m, dof)
    # n . v_h with v_h = v_a + t (v_b - v_a), the human witness point's velocity.
    vn_h = t * np.vecdot(normal, vel_b - vel_a)
    vn_h += np.vecdot(normal, vel_a)
    r_sum = kin.radius[:, None] + r2[None, :]
    pairs = PairState(dist, grad @ dq - vn_h, grad, normal, t, J_points, r_sum)
    return pairs, PairGeometry(kin.J, kin.support, p, s, kin.b - kin.a, a2, b2 - a2)


def _evaluate(
    robot: Robot,
    q: ArrayLike,
    dq: FloatArray,
    a2: FloatArray,
    b2: FloatArray,
    r2: FloatArray,
    vel_a: FloatArray,
    vel_b: FloatArray,
) -> PairState:
    """`evaluate_pairs` on raw human arrays a2, b2 (m, 3), r2 (m,) (not validated)."""
    return _evaluate_full(robot, q, dq, a2, b2, r2, vel_a, vel_b)[0]


@lru_cache(maxsize=16)
def _joint_ancestors(robot: Robot) -> FloatArray:
    """(dof, dof) mask: [k, j] = 1.0 where joint j moves the axis of joint k (a strict
    ancestor). `Robot` lists its joints as pinocchio joints 1..dof, in that order."""
    model = robot.pinocchio_model
    anc = np.zeros((robot.dof, robot.dof))
    for k in range(robot.dof):
        for sj in model.supports[k + 1]:
            if 0 < int(sj) != k + 1:
                anc[k, int(sj) - 1] = 1.0
    anc.flags.writeable = False
    return anc


def analytic_drift(
    robot: Robot,
    pairs: PairState,
    geo: PairGeometry,
    dq: FloatArray,
    vel_a: FloatArray,
    vel_b: FloatArray,
    ii: NDArray[np.intp],
    jj: NDArray[np.intp],
) -> FloatArray:
    """The drift c (k,) [m/s^2] of the pairs (robot capsule ii, human capsule jj) in closed form.

    With delta = P(s) - H(t) between the closest axis points, f = |delta| (D = f - r_sum),
    n = delta / f and w = P'(s) - H'(t) the relative velocity of those material points
    (Ddot = n . w), along the coasting motion (ddq = 0, human end points at constant velocity):

        c = d/dt (n . w) = n' . w + n . (P''(s) + d1' s' - d2' t'),
        n' . w = (delta' . w - (n . delta') (n . w)) / f,   delta' = w + d1 s' - d2 t',

    P''(s) = vdot + wdot x P + w x P'(s) is the material acceleration of the robot point (link
    twist (v, w); its rate (vdot, wdot) = sum_k [V_parent(k), xi_k] dq_k from the Lie brackets
    of the world joint twists xi_k), d1' = w x d1, d2' = v_b - v_a, and s', t' are the rates of
    the closest-point parameters from differentiating their optimality conditions
    d1 . delta = 0 (s interior) and d2 . delta = 0 (t interior); a parameter at 0 or 1 keeps a
    zero rate. Exact wherever the pair distance is smooth (tested against finite differences).
    Where it is not, the closest points jump and no derivative exists: near-parallel axes with
    both parameters interior (|d1 x d2|^2 <= 1e-10 |d1|^2 |d2|^2: the parameter rates are set
    to zero) and touching axes (f <= 1e-12 m: n' is set to zero).
    """
    Jdq = geo.J * dq  # (6, dof) joint twists times joint speeds
    Vp = Jdq @ _joint_ancestors(robot).T  # (6, dof) twist of each joint's parent link
    # Rate of xi_k dq_k: the bracket [V_p, xi] = (w_p x v + v_p x w, w_p x w).
    dof = Jdq.shape[1]
    wp = Vp[3:]
    X = _cross0(
        np.concatenate([wp, Vp[:3], wp], axis=1),
        np.concatenate([Jdq[:3], Jdq[3:], Jdq[3:]], axis=1),
    )
    # Link twists (v, w) and their rates (av, aw) of the rows' robot capsules: (k, 12).
    VA = (
        geo.support[ii] @ np.concatenate((Jdq, X[:, :dof] + X[:, dof : 2 * dof], X[:, 2 * dof :])).T
    )
    v, w, av, aw = VA[:, :3], VA[:, 3:6], VA[:, 6:9], VA[:, 9:]
    nm = pairs.D.size
    flat = ii * pairs.D.shape[1] + jj  # 1-D gathers are cheaper than (ii, jj) ones
    P = geo.p.reshape(nm, 3)[flat]
    s = geo.s.reshape(nm)[flat]
    t = pairs.t.reshape(nm)[flat]
    d1 = geo.d1[ii]
    d2 = geo.d2[jj]
    va = vel_a[jj]
    d2dot = vel_b[jj] - va
    k = P.shape[0]
    c1 = _cross1(np.concatenate([w, aw]), np.concatenate([P, P]))  # w x P, aw x P
    Pdot = v + c1[:k]
    c2 = _cross1(np.concatenate([w, w]), np.concatenate([Pdot, d1]))  # w x Pdot, w x d1
    Pdd = av + c1[k:]
    Pdd += c2[:k]
    d1dot = c2[k:]
    # n, f = D + r_sum and n . w = Ddot come from the evaluation (n is the fallback normal
    # where the axes touch).
    n = pairs.normal.reshape(nm, 3)[flat]
    f = pairs.D.reshape(nm)[flat] + pairs.r_sum.reshape(nm)[flat]
    nw = pairs.Ddot.reshape(nm)[flat]
    delta = n * f[:, None]
    wrel = Pdot - va
    wrel -= t[:, None] * d2dot
    # Parameter rates (see the docstring): rhs of  d/dt (d1 . delta) = 0,  d/dt (d2 . delta) = 0.
    rs = -(np.vecdot(d1dot, delta) + np.vecdot(d1, wrel))
    rt = -(np.vecdot(d2dot, delta) + np.vecdot(d2, wrel))
    aa = np.vecdot(d1, d1)
    ee = np.vecdot(d2, d2)
    bb = np.vecdot(d1, d2)
    fs = (s > 0.0) & (s < 1.0)  # interior parameters (a clamped one keeps a zero rate)
    ft = (t > 0.0) & (t < 1.0)
    # Both free: [[aa, -bb], [bb, -ee]] (s', t') = (rs, rt); one free: its own condition
    # (s' = rs / aa, resp. t' = -rt / ee). One masked expression covers all four cases.
    E = np.where(ft, ee, 1.0)
    A = np.where(fs, aa, 1.0)
    fsb = fs * bb
    ftb = ft * bb
    AE = A * E
    den = AE - fsb * ftb
    inv = 1.0 / np.where(den > 1e-10 * AE, den, np.inf)  # near-parallel: no rates
    sd = fs * (E * rs - ftb * rt) * inv
    td = ft * (fsb * rs - A * rt) * inv
    ddelta = wrel + sd[:, None] * d1
    ddelta -= td[:, None] * d2
    smooth = f > 1e-12
    f_safe = np.where(smooth, f, 1.0)
    ndot_w = np.where(smooth, (np.vecdot(ddelta, wrel) - np.vecdot(n, ddelta) * nw) / f_safe, 0.0)
    Pdd += sd[:, None] * d1dot
    Pdd -= td[:, None] * d2dot
    return ndot_w + np.vecdot(n, Pdd)


def coasting_point_acceleration(
    robot: Robot, J: FloatArray, support: FloatArray, dq: FloatArray, points: FloatArray
) -> FloatArray:
    """(k, 3) [m/s^2] acceleration of material points along the coasting motion (ddq = 0).

    `points` (k, 3) [m] move rigidly with the links whose joints `support` (k, dof) masks; `J`
    (6, dof) are the world joint twists (`Robot.capsule_kinematics`). As in `analytic_drift`:
    P'' = vdot + wdot x P + w x P' with the link twist (v, w) and its rate from the Lie
    brackets of the joint twists. Used for the table rows of the safety filter (a fixed plane:
    the drift of the height is the z component).
    """
    Jdq = J * dq
    Vp = Jdq @ _joint_ancestors(robot).T
    dof = Jdq.shape[1]
    wp = Vp[3:]
    X = _cross0(
        np.concatenate([wp, Vp[:3], wp], axis=1),
        np.concatenate([Jdq[:3], Jdq[3:], Jdq[3:]], axis=1),
    )
    VA = support @ np.concatenate((Jdq, X[:, :dof] + X[:, dof : 2 * dof], X[:, 2 * dof :])).T
    v, w, av, aw = VA[:, :3], VA[:, 3:6], VA[:, 6:9], VA[:, 9:]
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    Pdot = v + _cross1(w, P)
    return av + _cross1(aw, P) + _cross1(w, Pdot)


_PERM1 = np.array([1, 2, 0])
_PERM2 = np.array([2, 0, 1])


def _cross1(x: FloatArray, y: FloatArray) -> FloatArray:
    """Row-wise cross products (k, 3) of x, y (k, 3) (np.cross has a large per-call cost)."""
    out = x[:, _PERM1] * y[:, _PERM2]
    out -= x[:, _PERM2] * y[:, _PERM1]
    return out


def _cross0(x: FloatArray, y: FloatArray) -> FloatArray:
    """Column-wise cross products (3, k) of x, y (3, k)."""
    out = x[_PERM1] * y[_PERM2]
    out -= x[_PERM2] * y[_PERM1]
    return out


def evaluate_pairs(
    robot: Robot,
    q: ArrayLike,
    dq: ArrayLike,
    caps: Capsules,
    vel_a: FloatArray,
    vel_b: FloatArray,
) -> PairState:
    """`PairState` of all robot capsules x `caps` (m); end points move at vel_a, vel_b (m, 3).

    One kinematics pass and one batched distance query (the fast paths under
    `proact.robot.pair_distances`, which the tests use as the reference).
    """
    dq = np.asarray(dq, dtype=np.float64)
    return _evaluate(robot, q, dq, caps.a, caps.b, caps.radius, vel_a, vel_b)


class RobustTerms(NamedTuple):
    """Worst-case pieces over the human-state uncertainty, per pair (n, m)."""

    D_lo: FloatArray  # [m] lower bound of the true distance
    D_hi: FloatArray  # [m] upper bound
    Ddot_lo: FloatArray  # [m/s]
    Ddot_hi: FloatArray  # [m/s]
    drift_margin: FloatArray  # [m/s^2] subtracted from the drift c (velocity error effect)


def robust_terms(
    pairs: PairState,
    dq: ArrayLike,
    vel_a: FloatArray,
    vel_b: FloatArray,
    pos_bound: FloatArray,
    vel_bound: FloatArray,
    r_min: float = 0.05,
    robot_velocity: FloatArray | None = None,
    *,
    spin: FloatArray | None = None,
    v_h_max: float | FloatArray | None = None,
) -> RobustTerms:
    """Bounds of D and Ddot (and the drift) over human end points within `pos_bound` (m,) [m]
    and velocities within `vel_bound` (m,) [m/s] of the estimate (vel_a, vel_b (m, 3)), for
    robot joint velocity dq (dof,).

    `r_min` [m] floors the axis distance in the normal-turning estimate eps_p / r. A position
    error shifts the robot witness point by about 2 eps_p (axes not near-parallel), changing its
    velocity by at most 2 eps_p sum|dq| (no link turns faster than sum|dq|). Where eps_p > 0 the
    human witness may sit anywhere on its capsule, so its normal velocity is bounded by the end
    points' (exact for the linear velocity field along a capsule).

    `robot_velocity` (n, m, 3) [m/s], if given, is ``pairs.robot_velocity(dq)`` already computed.

    `spin` (n,) [rad/s], if given, replaces sum|dq| in the witness-shift term: the angular
    speed of each robot capsule's link about axes normal to the capsule axis
    (`capsule_spin`); a shift delta along the axis d changes the point's velocity by
    w x delta, of norm |w x d| |delta| / |d| (exact for a rigid link; the spin about the
    capsule's own axis moves no axis point). `v_h_max` [m/s], if given, caps the human
    witness point's worst approach speed along the normal (-n . v_h_true <= v_h_max... as
    the normal points human -> robot, n . v_h_true <= v_h_max): the speed envelope bounds it
    whatever the velocity bound says (a held keypoint's bound is v_max + |v|); one value, or
    one per human capsule (m,).
    """
    dq = np.asarray(dq, dtype=np.float64)
    eps_p = np.broadcast_to(np.asarray(pos_bound, dtype=np.float64)[None, :], pairs.D.shape)
    eps_v = np.broadcast_to(np.asarray(vel_bound, dtype=np.float64)[None, :], pairs.D.shape)
    r = np.maximum(pairs.D + pairs.r_sum, r_min)
    v_h = vel_a[None] + pairs.t[..., None] * (vel_b - vel_a)[None]  # (n, m, 3)
    v_r = pairs.robot_velocity(dq) if robot_velocity is None else robot_velocity
    v_rel_vec = v_r - v_h
    v_rel = np.sqrt(np.vecdot(v_rel_vec, v_rel_vec))
    v_tan = np.sqrt(np.maximum(v_rel**2 - pairs.Ddot**2, 0.0))
    vn_a = np.vecdot(pairs.normal, vel_a)
    vn_b = np.vecdot(pairs.normal, vel_b)
    vn_h = vn_a + pairs.t * (vn_b - vn_a)
    uncertain = eps_p > 0
    spread_hi = np.where(uncertain, np.maximum(vn_a, vn_b) - vn_h, 0.0)
    spread_lo = np.where(uncertain, vn_h - np.minimum(vn_a, vn_b), 0.0)
    if spin is None:
        shift = 2.0 * float(np.abs(dq).sum()) * eps_p
    else:
        shift = 2.0 * np.asarray(spin, dtype=np.float64)[:, None] * eps_p
    turn = np.minimum(eps_p / r, 2.0) * v_rel
    common = eps_v + turn + shift
    # The drift's centripetal part |v_tan|^2 / r changes by at most (2 |v_tan| eps_v + eps_v^2) / r
    # when the relative velocity is off by eps_v (exact for two points, first order otherwise).
    drift_margin = (2.0 * v_tan * eps_v + eps_v**2) / r
    Ddot_lo = pairs.Ddot - common - spread_hi
    if v_h_max is not None:
        # Ddot_true = n . v_r_true - n . v_h_true >= (n . v_r - turn - shift) - v_h_max
        Ddot_lo = np.maximum(Ddot_lo, np.vecdot(pairs.normal, v_r) - turn - shift - v_h_max)
    return RobustTerms(
        pairs.D - eps_p,
        pairs.D + eps_p,
        Ddot_lo,
        pairs.Ddot + common + spread_lo,
        drift_margin,
    )


def capsule_spin(geo: PairGeometry, dq: FloatArray) -> FloatArray:
    """(n,) [rad/s] angular speed of each robot capsule's link about the axes normal to the
    capsule axis, |w x d| / |d| (|w| for a capsule of zero length), at joint velocity dq."""
    w = geo.support @ (geo.J[3:] * dq).T  # (n, 3) link angular velocities
    L = np.sqrt(np.vecdot(geo.d1, geo.d1))
    d = geo.d1 / np.where(L > 1e-12, L, 1.0)[:, None]
    along = np.where(L > 1e-12, np.vecdot(w, d), 0.0)
    return np.asarray(np.sqrt(np.maximum(np.vecdot(w, w) - along * along, 0.0)))


class SafetyIndex:
    """phi = d_min^2 - D^2 - lambda * Ddot over robot capsules x human parts (module docstring).

    lam [m s] is the paper's lambda; `drift` and `fd_step` [s] choose how the velocity-squared
    part c of Dddot is computed.
    """

    def __init__(
        self,
        robot: Robot,
        lam: float,
        *,
        drift: DriftMethod = "analytic",
        fd_step: float = 1e-6,
    ) -> None:
        if not (np.isfinite(lam) and lam >= 0):
            raise ValueError(f"SafetyIndex: lambda must be >= 0, got {lam}")
        if not (np.isfinite(fd_step) and fd_step > 0):
            raise ValueError(f"SafetyIndex: fd_step must be positive, got {fd_step}")
        self.robot = robot
        self.lam = float(lam)
        self.drift_method: DriftMethod = drift
        self.fd_step = float(fd_step)

    def pairs(
        self, q: ArrayLike, dq: ArrayLike, caps: Capsules, vel_a: FloatArray, vel_b: FloatArray
    ) -> PairState:
        """`evaluate_pairs` for this robot."""
        return evaluate_pairs(self.robot, q, dq, caps, vel_a, vel_b)

    def evaluate(
        self, q: ArrayLike, dq: FloatArray, caps: Capsules, vel_a: FloatArray, vel_b: FloatArray
    ) -> tuple[PairState, PairGeometry]:
        """`pairs` and the geometry `drift_rows` needs, from the same single evaluation."""
        return _evaluate_full(self.robot, q, dq, caps.a, caps.b, caps.radius, vel_a, vel_b)

    def drift_rows(
        self,
        pairs: PairState,
        geo: PairGeometry,
        dq: FloatArray,
        vel_a: FloatArray,
        vel_b: FloatArray,
        ii: NDArray[np.intp],
        jj: NDArray[np.intp],
    ) -> FloatArray:
        """The analytic drift (k,) [m/s^2] of the pairs (ii, jj) of an `evaluate` result (for
        ``drift="analytic"``; no further kinematics or distance evaluation)."""
        return analytic_drift(self.robot, pairs, geo, dq, vel_a, vel_b, ii, jj)

    def compute_barrier(
        self,
        D: FloatArray,
        Ddot: FloatArray,
        d_min: FloatArray,
        lam: float | FloatArray | None = None,
    ) -> FloatArray:
        """phi (n, m) [m^2] from distances D, rates Ddot (n, m), d_min (m,) [m] per human part;
        `lam` [s] one lambda or one per part (m,) (None: this index's `lam`)."""
        lam = self.lam if lam is None else lam
        if not isinstance(lam, float):
            lam = np.asarray(lam, dtype=np.float64)[None, :]
        return np.asarray(d_min)[None, :] ** 2 - D**2 - lam * Ddot

    def compute_jacobian(self, pairs: PairState) -> FloatArray:
        """d phi_dot / d u (n, m, dof): ``-lambda * g``."""
        return -self.lam * pairs.grad

    def compute_drift(
        self,
        q: ArrayLike,
        dq: ArrayLike,
        caps: Capsules,
        vel_a: FloatArray,
        vel_b: FloatArray,
        pairs: PairState,
        columns: NDArray[np.intp] | None = None,
    ) -> FloatArray:
        """The drift c (n, m) [m/s^2] of Dddot (zeros for ``drift="none"``).

        `pairs` is the evaluation at (q, dq) of all of `caps`; with `columns` only those human
        capsules are differenced and c has shape (n, len(columns)).
        """
        idx = np.arange(len(caps)) if columns is None else np.asarray(columns, dtype=np.intp)
        if self.drift_method == "none":
            return np.zeros((pairs.D.shape[0], idx.size))
        q = np.asarray(q, dtype=np.float64)
        dq = np.asarray(dq, dtype=np.float64)
        if self.drift_method == "analytic":
            full, geo = self.evaluate(q, dq, caps, vel_a, vel_b)
            n = pairs.D.shape[0]
            ii = np.repeat(np.arange(n), idx.size)
            jj = np.tile(idx, n)
            return self.drift_rows(full, geo, dq, vel_a, vel_b, ii, jj).reshape(n, idx.size)
        h = self.fd_step
        va, vb = vel_a[idx], vel_b[idx]
        a2, b2 = caps.a[idx] + h * va, caps.b[idx] + h * vb
        ahead = _evaluate(self.robot, q + h * dq, dq, a2, b2, caps.radius[idx], va, vb)
        return (ahead.Ddot - pairs.Ddot[:, idx]) / h

    def phi_dot(
        self,
        pairs: PairState,
        drift: FloatArray,
        u: ArrayLike,
        a_normal: FloatArray | float = 0.0,
    ) -> FloatArray:
        """phi_dot (n, m) [m^2/s] for joint acceleration u (dof,) and human witness acceleration
        along the normal `a_normal` [m/s^2] (n, m) or scalar."""
        Dddot = np.einsum("nmd,d->nm", pairs.grad, np.asarray(u, dtype=np.float64))
        Dddot = Dddot + drift - a_normal
        return -2.0 * pairs.D * pairs.Ddot - self.lam * Dddot

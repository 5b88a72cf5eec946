"""Batched capsule distances and joint gradients along a whole joint trajectory.

The planner needs, at every iteration and for every time step k = 1..n, the distance between
each robot capsule i and each obstacle capsule j and its joint gradient (the pieces CFS
linearises). `proact.robot.pair_distances` gives exactly that for one configuration, but
spends most of its time in per-call Python overhead; here the forward kinematics of all n
configurations is one vectorised chain product over the joints (the joint placements and
axes are read from the robot's pinocchio model once), followed by NumPy over all steps and
pairs at once. Revolute, continuous and prismatic joints about a coordinate axis are
supported (others raise `PlanningError` at construction).

Gradient: with witness point p on robot capsule i, unit normal n from the obstacle toward the
robot and, for each joint c, its world-frame motion (v_c, w_c) at the world origin (pinocchio's
WORLD Jacobian), the point moves with ``v_c + w_c x p`` and

    dd/dq_c = n . (v_c + w_c x p) = n . v_c + w_c . (p x n)      (joint c supports link i)

and 0 for joints that do not move link i. This is the same formula as `pair_distances`
(tests/planning check the two agree).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from proact.errors import PlanningError
from proact.geometry import segment_closest_parameters
from proact.robot.model import Robot

__all__ = ["TrajectoryDistances", "TrajectoryKinematics", "TrajectoryPairGeometry"]

FloatArray = NDArray[np.float64]


_AXES = {
    "X": np.array([1.0, 0.0, 0.0]),
    "Y": np.array([0.0, 1.0, 0.0]),
    "Z": np.array([0.0, 0.0, 1.0]),
}
_AXIS_KINDS = ("JointModelR", "JointModelRUB", "JointModelP")


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    """u x v over the last axis (faster than np.cross for small batches)."""
    out = np.empty(np.broadcast_shapes(u.shape, v.shape))
    out[..., 0] = u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1]
    out[..., 1] = u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2]
    out[..., 2] = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    return out


def _vdot(u: FloatArray, v: FloatArray) -> FloatArray:
    """u . v over the last axis."""
    return np.vecdot(u, v)


def _skew3(v: FloatArray) -> FloatArray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class TrajectoryDistances(NamedTuple):
    """Robot x obstacle distances along a trajectory of n configurations."""

    dist: FloatArray  # (n, nc, m) surface distance [m], negative on overlap
    grad: FloatArray  # (n, nc, m, dof) d dist / d q_k


class TrajectoryPairGeometry(NamedTuple):
    """Robot x obstacle pairs along a trajectory, before gradients (see `pair_gradients`)."""

    dist: FloatArray  # (n, nc, m) surface distance [m], negative on overlap
    pa: FloatArray  # (n, nc, m, 3) closest point on the robot capsule's axis [m]
    diff: FloatArray  # (n, nc, m, 3) from the obstacle's closest axis point to pa [m]
    axis: FloatArray  # (n, nc, m) |diff| [m]
    d1: FloatArray  # (n, nc, 3) robot capsule axes b - a [m]
    d2: FloatArray  # (n, m, 3) obstacle axes [m]
    J: FloatArray  # (n, 6, dof) WORLD joint Jacobians [v; w] at the world origin
    bound: FloatArray  # (n, nc) upper bound of |d dist / d q_k| (2-norm) for any obstacle


class TrajectoryKinematics:
    """Capsule distances and gradients of `robot` for many configurations at once.

    After construction the forward kinematics is plain NumPy on constant arrays (a chain
    product over the joint placements, checked against pinocchio in tests/planning), so one
    instance may be used from several threads and never touches the `Robot`'s pinocchio data.
    """

    def __init__(self, robot: Robot) -> None:
        # The Robot class keeps its pinocchio model private; a copy is taken once here.
        model: pin.Model = robot.pinocchio_model.copy()
        self.robot = robot
        self.dof = robot.dof
        self._model = model
        jids = list(range(1, model.njoints))
        self._idx_q = np.asarray([model.joints[j].idx_q for j in jids], dtype=np.intp)
        self._idx_v = np.asarray([model.joints[j].idx_v for j in jids], dtype=np.intp)
        self._continuous = np.asarray(robot.continuous, dtype=bool)
        self._nq = int(model.nq)
        specs = robot.capsule_specs
        if not specs:
            raise PlanningError(f"{robot.name}: the robot has no capsules to plan with")
        parent: list[int] = []
        a_j: list[FloatArray] = []
        b_j: list[FloatArray] = []
        for s in specs:
            f = model.frames[model.getFrameId(s.link)]
            M = f.placement  # frame in its parent joint's frame
            parent.append(int(f.parentJoint))
            a_j.append(np.asarray(M.act(np.asarray(s.a, dtype=np.float64))))
            b_j.append(np.asarray(M.act(np.asarray(s.b, dtype=np.float64))))
        self._parent = np.asarray(parent, dtype=np.intp)  # (nc,) pinocchio joint ids
        self._a_joint = np.asarray(a_j)  # (nc, 3) end points in the parent joint frame
        self._b_joint = np.asarray(b_j)
        self._ab_joint = np.stack([self._a_joint, self._b_joint], axis=-1)  # (nc, 3, 2)
        self.radius = np.asarray([s.radius for s in specs], dtype=np.float64)  # (nc,)
        # mask[c, i]: robot joint i moves capsule c.
        mask = np.zeros((len(specs), self.dof))
        for c, j in enumerate(parent):
            for sj in model.supports[j]:
                if sj > 0:
                    mask[c, sj - 1] = 1.0
        self._mask = mask
        # Joint placements and motion axes for the vectorised forward kinematics.
        self._joint_parent = [int(j) for j in model.parents]
        self._place_R = [np.asarray(M.rotation) for M in model.jointPlacements]
        self._place_p = [np.asarray(M.translation) for M in model.jointPlacements]
        self._axis = [np.zeros(3)]
        self._revolute = [False]
        for j in jids:
            kind = model.joints[j].shortname()
            ax = _AXES.get(kind[-1]) if kind.startswith(_AXIS_KINDS) else None
            if ax is None:
                raise PlanningError(
                    f"{robot.name}: joint {model.names[j]!r} is a {kind}; the planner supports "
                    "revolute, continuous and prismatic joints about the x, y or z axis"
                )
            self._axis.append(ax)
            self._revolute.append(not kind.startswith("JointModelP"))
        # Constant blocks (3, 5) per joint: [P Rq | t | P axis] = C0 + sin(q) C1 + cos(q) C2
        # for a revolute joint (P Rq = P (I + K^2) + s P K - c P K^2); for a prismatic one
        # [P | t + q P axis | P axis] = C0 + q (P axis in column 3).
        self._chain_const: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = []
        for j in range(model.njoints):
            P, t, ax = self._place_R[j], self._place_p[j], self._axis[j]
            K = _skew3(ax)
            u = P @ ax
            C0 = np.zeros((3, 5))
            C1 = np.zeros((3, 5))
            C2 = np.zeros((3, 5))
            C0[:, 3], C0[:, 4] = t, u
            if self._revolute[j]:
                C0[:, :3] = P @ (np.eye(3) + K @ K)
                C1[:, :3] = P @ K
                C2[:, :3] = -(P @ K @ K)
            else:
                C0[:, :3] = P
            self._chain_const.append((C0, C1, C2, u))
        self._C0 = np.asarray([c[0] for c in self._chain_const[1:]])  # (dof, 3, 5)
        self._C1 = np.asarray([c[1] for c in self._chain_const[1:]])
        self._C2 = np.asarray([c[2] for c in self._chain_const[1:]])
        self._u = np.asarray([c[3] for c in self._chain_const[1:]])  # (dof, 3)
        self._prismatic = ~np.asarray(self._revolute[1:], dtype=bool)  # (dof,)
        self._has_prismatic = bool(self._prismatic.any())
        dof = self.dof
        self._C0h = np.zeros((dof, 4, 5))
        self._C0h[:, :3] = self._C0
        self._C0h[:, 3, 3] = 1.0
        self._C1h = np.zeros((dof, 4, 5))
        self._C1h[:, :3] = self._C1
        self._C2h = np.zeros((dof, 4, 5))
        self._C2h[:, :3] = self._C2
        self._F0 = np.zeros((3, 5))
        self._F0[:, :3] = np.eye(3)
        self.n_capsules = len(specs)
        self.gradient_bound = self._gradient_bound()
        # Last forward kinematics: ((shape, bytes of Q), (a, b, J)); see `_segments_cached`.
        self._fk_cache: (
            tuple[tuple[tuple[int, ...], bytes], tuple[FloatArray, FloatArray, FloatArray]] | None
        ) = None

    def _gradient_bound(self) -> FloatArray:
        """(nc,) an upper bound of |d dist / dq| (2-norm over the joints) of capsule c to any
        obstacle, valid in every configuration.

        With unit normal n and witness point p on the capsule's axis, the derivative in a
        revolute joint c with origin o_c and unit axis w_c is n . (w_c x (p - o_c)), at most
        |p - o_c|; along the chain o_c -> o_{c+1} -> .. -> the capsule's joint -> p that
        distance is at most the sum of the (rigid) joint placement offsets plus the farther
        axis end, whatever the configuration. Prismatic joints change those offsets: a
        robot with one gets +inf (no bound: the planner keeps every pair).
        """
        if self._has_prismatic:
            return np.full(self.n_capsules, np.inf)
        model = self._model
        out = np.zeros(self.n_capsules)
        for c, j in enumerate(self._parent.tolist()):
            reach = float(max(np.linalg.norm(self._a_joint[c]), np.linalg.norm(self._b_joint[c])))
            total = 0.0
            jj = j
            while jj > 0:  # joint jj moves capsule c; reach = bound of |p - o_jj|
                total += reach**2
                reach += float(np.linalg.norm(self._place_p[jj]))
                jj = int(model.parents[jj])
            out[c] = np.sqrt(total)
        return out

    def to_pinocchio(self, Q: FloatArray) -> FloatArray:
        """Joint angles (n, dof) -> pinocchio configurations (n, nq)."""
        out = np.zeros((Q.shape[0], self._nq))
        cont = self._continuous
        out[:, self._idx_q[~cont]] = Q[:, ~cont]
        out[:, self._idx_q[cont]] = np.cos(Q[:, cont])
        out[:, self._idx_q[cont] + 1] = np.sin(Q[:, cont])
        return out

    def _joint_poses(self, Q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """World rotations (n, nj, 3, 3), origins (n, nj, 3) of every pinocchio joint, and the
        WORLD Jacobian (n, 6, dof) [v; w] of every robot joint, by a vectorised chain product.

        Per joint j with parent frame R_par, p_par: the constant placement (P, t) and the joint
        rotation Rq = I + s K + (1 - c) K^2 (Rodrigues) give one batched product
        R_par @ [P Rq | t | P axis] -> [R_j | p_j - p_par | w_j]. The blocks of all joints
        are formed in one pass before the (sequential) chain product."""
        n = Q.shape[0]
        nj = self._model.njoints
        # F[:, j] = [R_j | p_j | w_j] (n, nj, 3, 5); blocks (n, dof, 4, 5) of every robot
        # joint at once, with a homogeneous last row [0 0 0 1 0] so that one product
        # [R_par | p_par] @ block gives [R_j | p_j | w_j].
        F = np.empty((n, nj, 3, 5))
        F[:, 0] = self._F0
        blk = self._C0h + np.sin(Q)[:, :, None, None] * self._C1h
        blk += np.cos(Q)[:, :, None, None] * self._C2h
        if self._has_prismatic:
            blk[:, self._prismatic, :3, 3] += Q[:, self._prismatic, None] * self._u[self._prismatic]
        for j in range(1, nj):
            np.matmul(F[:, self._joint_parent[j], :, :4], blk[:, j - 1], out=F[:, j])
        R = F[..., :3]
        p = F[..., 3]
        W = F[:, 1:, :, 4].transpose(0, 2, 1)  # (n, 3, dof)
        J = np.empty((n, 6, self.dof))
        J[:, 3:] = W
        # velocity at the world origin: p_j x w_j (revolute), the axis w_j (prismatic)
        pj = p[:, 1:].transpose(0, 2, 1)  # (n, 3, dof)
        J[:, 0] = pj[:, 1] * W[:, 2] - pj[:, 2] * W[:, 1]
        J[:, 1] = pj[:, 2] * W[:, 0] - pj[:, 0] * W[:, 2]
        J[:, 2] = pj[:, 0] * W[:, 1] - pj[:, 1] * W[:, 0]
        if self._has_prismatic:
            J[:, :3, self._prismatic] = W[:, :, self._prismatic]
            J[:, 3:, self._prismatic] = 0.0
        return R, p, J

    def capsule_segments(self, Q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """World capsule axis ends a, b (n, nc, 3) and WORLD joint Jacobians (n, 6, dof)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
        if Q.shape[1] != self.dof:
            raise PlanningError(f"trajectory must have shape (n, {self.dof}), got {Q.shape}")
        R, p, J = self._joint_poses(Q)
        a, b = self._segments_from_poses(R, p)
        return a, b, J

    def _segments_from_poses(self, R: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
        ends = R[:, self._parent] @ self._ab_joint  # (n, nc, 3, 2): both ends in one product
        pc = p[:, self._parent]
        return ends[..., 0] + pc, ends[..., 1] + pc

    def _segments_cached(self, Q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """`capsule_segments` of Q (n, dof), reusing the last result when Q is the same.

        The replanner checks a held pose against the moving human every tick: the same Q,
        so its forward kinematics is computed once. One (key, value) attribute is read and
        written as a whole, so concurrent use from two threads stays correct. The returned
        arrays are shared: callers must not modify them.
        """
        key = (Q.shape, Q.tobytes())
        cached = self._fk_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        R, p, J = self._joint_poses(Q)
        a, b = self._segments_from_poses(R, p)
        self._fk_cache = (key, (a, b, J))
        return a, b, J

    def pair_geometry(
        self,
        Q: ArrayLike,
        obs_a: FloatArray,
        obs_b: FloatArray,
        obs_r: FloatArray,
    ) -> TrajectoryPairGeometry:
        """Distances (n, nc, m) of trajectory Q (n, dof) to the obstacles, with what
        `pair_gradients` needs for the gradients of chosen pairs and the gradient bound.

        Obstacle capsules per step: axis end points `obs_a`, `obs_b` (n, m, 3) and radii
        `obs_r` (n, m) [m].
        """
        Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
        if Q.shape[1] != self.dof:
            raise PlanningError(f"trajectory must have shape (n, {self.dof}), got {Q.shape}")
        a, b, J = self._segments_cached(Q)
        # Scalar products of every (robot, obstacle) axis pair from batched (nc, 3) x (3, m)
        # matrix products, then the closest-point parameters of `proact.geometry`.
        d1 = b - a  # (n, nc, 3)
        d2 = obs_b - obs_a  # (n, m, 3)
        d2T = d2.transpose(0, 2, 1)
        A = _vdot(d1, d1)[:, :, None]  # (n, nc, 1)
        E = _vdot(d2, d2)[:, None, :]  # (n, 1, m)
        B = d1 @ d2T  # (n, nc, m)
        C = _vdot(d1, a)[:, :, None] - d1 @ obs_a.transpose(0, 2, 1)  # d1 . (a - obs_a)
        F = a @ d2T - _vdot(d2, obs_a)[:, None, :]  # d2 . (a - obs_a)
        s, t = segment_closest_parameters(A, E, B, C, F)
        pa = a[:, :, None, :] + s[..., None] * d1[:, :, None, :]  # closest axis points
        diff = pa - obs_a[:, None, :, :]
        diff -= t[..., None] * d2[:, None, :, :]
        axis = np.sqrt(_vdot(diff, diff))
        dist = axis - self.radius[None, :, None] - obs_r[:, None, :]
        bound = np.broadcast_to(self.gradient_bound, (Q.shape[0], self.n_capsules))
        return TrajectoryPairGeometry(dist, pa, diff, axis, d1, d2, J, bound)

    def pair_gradients(
        self,
        geo: TrajectoryPairGeometry,
        k: NDArray[np.intp],
        i: NDArray[np.intp],
        j: NDArray[np.intp],
    ) -> FloatArray:
        """d dist[k, i, j] / d q_k (K, dof) for the pairs (step k, robot capsule i,
        obstacle j) given as index arrays (K,)."""
        nrm = self._normals(
            geo.pa[k, i, j], geo.diff[k, i, j], geo.axis[k, i, j], geo.d1[k, i], geo.d2[k, j]
        )  # (K, 6)
        g = (nrm[:, None, :] @ geo.J[k])[:, 0, :]
        g *= self._mask[i]
        return g

    @staticmethod
    def _normals(
        pa: FloatArray, diff: FloatArray, axis: FloatArray, d1: FloatArray, d2: FloatArray
    ) -> FloatArray:
        """[n, p x n] (..., 6): unit normal from the obstacle toward the robot and its moment
        about the world origin at the robot's axis point p."""
        touching = axis <= 1e-12
        nrm = np.empty((*axis.shape, 6))
        normal = nrm[..., :3]
        np.divide(diff, np.where(touching, 1.0, axis)[..., None], out=normal)
        if touching.any():
            # Axes intersect: the distance is not differentiable; push along any normal to both.
            cr = _cross(np.broadcast_to(d1, diff.shape), np.broadcast_to(d2, diff.shape))
            crn = np.linalg.norm(cr, axis=-1, keepdims=True)
            alt = np.where(crn > 1e-12, cr / np.maximum(crn, 1e-300), np.array([0.0, 0.0, 1.0]))
            normal[...] = np.where(touching[..., None], alt, normal)
        # Witness point on the robot surface (the gradient is the same for any point on the
        # line through it along the normal, since w x n . n = 0; use the axis point).
        pxn = nrm[..., 3:]
        pxn[..., 0] = pa[..., 1] * normal[..., 2] - pa[..., 2] * normal[..., 1]
        pxn[..., 1] = pa[..., 2] * normal[..., 0] - pa[..., 0] * normal[..., 2]
        pxn[..., 2] = pa[..., 0] * normal[..., 1] - pa[..., 1] * normal[..., 0]
        return nrm

    def distances(
        self,
        Q: ArrayLike,
        obs_a: FloatArray,
        obs_b: FloatArray,
        obs_r: FloatArray,
        *,
        gradients: bool = True,
    ) -> TrajectoryDistances:
        """Distances (n, nc, m) and gradients (n, nc, m, dof) of trajectory Q (n, dof).

        Obstacle capsules per step: axis end points `obs_a`, `obs_b` (n, m, 3) and radii
        `obs_r` (n, m) [m].
        """
        geo = self.pair_geometry(Q, obs_a, obs_b, obs_r)
        dist = geo.dist
        if not gradients:
            return TrajectoryDistances(dist, np.zeros((*dist.shape, self.dof)))
        n, nc, m = dist.shape
        nrm = self._normals(
            geo.pa, geo.diff, geo.axis, geo.d1[:, :, None, :], geo.d2[:, None, :, :]
        )
        grad = (nrm.reshape(n, nc * m, 6) @ geo.J).reshape(n, nc, m, self.dof)
        grad *= self._mask[None, :, None, :]
        return TrajectoryDistances(dist, grad)

"""A serial arm on pinocchio: forward kinematics, Jacobians, limits and capsules.

`Robot.from_urdf(path, capsules=...)` loads any URDF. Joint coordinates `q` are always one
angle (or displacement) per joint: pinocchio stores a continuous joint as (cos, sin), and
this class converts, so callers never see that. Continuous joints have infinite position
limits (`q_min = -inf`, `q_max = +inf`); code that builds constraints must skip them
(`robot.bounded` is the mask of joints with finite limits).

Frames: every pose is in the world frame, which is the URDF root link (`base_link`).
Jacobians are (6, dof), linear rows first, of a point given in world coordinates and with
world-aligned axes (pinocchio's LOCAL_WORLD_ALIGNED, shifted to the point).

Per-tick fast path: `capsule_kinematics(q)` makes one pinocchio call
(``computeJointJacobians``, which also places the joints), reads the placements of the joints
carrying capsules, and maps precomputed capsule end points (in those joints' frames) to the
world with one batched product. It returns the world capsules and the (6, dof) world-frame
Jacobian of all joints with a per-capsule support mask, from which the Jacobian of any point
on any capsule follows (`point_jacobian_world`), with no per-link Jacobian calls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from proact.errors import RobotModelError
from proact.geometry import Capsules

__all__ = ["EE_LINK", "CapsuleKinematics", "CapsuleSpec", "Robot"]

FloatArray = NDArray[np.float64]
# The link the simulator mounts the container on (`proact.sim.world`, `proact.robot.ik`).
EE_LINK = "end_effector_link"


@dataclass(frozen=True)
class CapsuleSpec:
    """One capsule rigidly attached to `link`: segment a-b in the link frame [m], radius [m]."""

    link: str
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float
    name: str | None = None

    @property
    def label(self) -> str:
        return self.name if self.name is not None else self.link


class CapsuleKinematics(NamedTuple):
    """Everything a distance query needs at one configuration, from one kinematics pass.

    The velocity of a world point p (3,) moving rigidly with capsule k is
    ``(J[:3] + cross(J[3:], p, axis=0)) * support[k]`` times qdot: `J` is the spatial Jacobian
    of every joint in the world frame (pinocchio's WORLD convention: linear rows are the
    velocity of the point at the world origin), and `support` masks the joints that move the
    capsule's link. `Robot.point_jacobian_world` evaluates it.
    """

    a: FloatArray  # (n, 3) segment start in the world frame [m]
    b: FloatArray  # (n, 3) segment end in the world frame [m]
    radius: FloatArray  # (n,) [m]
    J: FloatArray  # (6, dof) world-frame spatial Jacobian of the joints
    support: FloatArray  # (n, dof) 1.0 where the joint moves capsule k's link, else 0.0


def _skew(v: FloatArray) -> FloatArray:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    z = np.zeros(v.shape[:-1])
    return np.stack(
        [
            np.stack([z, -v[..., 2], v[..., 1]], -1),
            np.stack([v[..., 2], z, -v[..., 0]], -1),
            np.stack([-v[..., 1], v[..., 0], z], -1),
        ],
        -2,
    )


class Robot:
    """A kinematic arm with joint limits and a capsule model of its links.

    Attributes (arrays have shape (dof,), SI units):
        dof: number of joints (each one coordinate).
        joint_names, link_names: as in the URDF.
        q_min, q_max [rad or m]: position limits; +-inf for continuous joints.
        v_max [rad/s], a_max [rad/s^2]: symmetric velocity and acceleration limits.
        bounded: True where the position limits are finite.
        continuous: True for continuous (unlimited revolute) joints.
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        capsules: Sequence[CapsuleSpec] = (),
        v_max: ArrayLike | None = None,
        a_max: ArrayLike | None = None,
        name: str = "robot",
        source: str = "<model>",
    ) -> None:
        self.name = name
        self.source = source
        self._model = model
        self._data = model.createData()
        if model.nq == 0 or model.nv == 0:
            raise RobotModelError(f"{source}: the model has no movable joints")
        # Each actuated joint: its q-index, and whether pinocchio stores it as (cos, sin).
        joint_names: list[str] = []
        qi: list[int] = []
        cont: list[bool] = []
        q_min: list[float] = []
        q_max: list[float] = []
        vel: list[float] = []
        for jid in range(1, model.njoints):
            j = model.joints[jid]
            if j.nv != 1 or j.nq not in (1, 2):
                raise RobotModelError(
                    f"{source}: joint {model.names[jid]!r} has {j.nv} degrees of freedom; "
                    "only 1-DOF joints (revolute, continuous, prismatic) are supported"
                )
            joint_names.append(str(model.names[jid]))
            qi.append(j.idx_q)
            is_cont = j.nq == 2
            cont.append(is_cont)
            if is_cont:
                q_min.append(-np.inf)
                q_max.append(np.inf)
            else:
                lo = float(model.lowerPositionLimit[j.idx_q])
                hi = float(model.upperPositionLimit[j.idx_q])
                q_min.append(lo if np.isfinite(lo) and abs(lo) < 1e10 else -np.inf)
                q_max.append(hi if np.isfinite(hi) and abs(hi) < 1e10 else np.inf)
            v_urdf = float(model.velocityLimit[j.idx_v])
            # A URDF may omit the velocity limit (continuous joints): that is "unknown" = inf.
            vel.append(v_urdf if np.isfinite(v_urdf) and v_urdf > 0 else np.inf)
        self.dof = len(joint_names)
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        self._qi = np.asarray(qi, dtype=np.intp)
        self.continuous = np.asarray(cont, dtype=bool)
        self.q_min = np.asarray(q_min)
        self.q_max = np.asarray(q_max)
        self.bounded = np.isfinite(self.q_min) & np.isfinite(self.q_max)
        v = np.asarray(vel) if v_max is None else np.asarray(v_max, dtype=np.float64)
        self.v_max = self._check_limit(v, "v_max", allow_inf=True)
        a = np.full(self.dof, np.inf) if a_max is None else np.asarray(a_max, dtype=np.float64)
        self.a_max = self._check_limit(a, "a_max", allow_inf=True)
        for arr in (self.q_min, self.q_max, self.v_max, self.a_max, self.continuous, self.bounded):
            arr.flags.writeable = False

        self.link_names: tuple[str, ...] = tuple(
            str(f.name) for f in model.frames if f.type == pin.FrameType.BODY
        )
        # BODY frames only: a URDF may give a joint the same name as a link.
        self._frame_id = {n: model.getFrameId(n, pin.FrameType.BODY) for n in self.link_names}
        # to_pinocchio gathers from [q, cos q, sin q]: index of each pinocchio coordinate.
        gather = np.empty(model.nq, dtype=np.intp)
        for k, (i, c) in enumerate(zip(qi, cont, strict=True)):
            if c:
                gather[i], gather[i + 1] = self.dof + k, 2 * self.dof + k
            else:
                gather[i] = k
        self._gather = gather
        self._any_continuous = bool(self.continuous.any())
        # Column of each joint in pinocchio's (6, nv) Jacobians, in our joint order.
        self._vi = np.asarray([model.joints[j].idx_v for j in range(1, model.njoints)])
        self._vi_identity = bool((self._vi == np.arange(self.dof)).all())
        self._set_capsules(tuple(capsules))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        capsules: Sequence[CapsuleSpec] = (),
        *,
        v_max: ArrayLike | None = None,
        a_max: ArrayLike | None = None,
        ee_link: str | None = None,
    ) -> Robot:
        """Load a URDF (kinematics only: meshes are ignored) with an optional capsule model.

        `ee_link`: the link the simulator mounts its tool on (`EE_LINK` for the co-assembly
        container); when given, a URDF without it is refused here, naming the file, rather
        than at first use. Faults raise `RobotModelError` naming the file.
        """
        path = Path(path)
        if not path.is_file():
            raise RobotModelError(f"{path}: URDF file not found")
        try:
            path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise RobotModelError(
                f"{path}: not a text file (byte {exc.start} is not UTF-8); expected URDF XML"
            ) from None
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise RobotModelError(f"{path}: not a valid URDF ({msg})") from None
        robot = cls(
            model, capsules=capsules, v_max=v_max, a_max=a_max, name=model.name, source=str(path)
        )
        if ee_link is not None and ee_link not in robot.link_names:
            raise RobotModelError(
                f"{path}: no link {ee_link!r} (the end effector the tool is mounted on); "
                f"links are {list(robot.link_names)}"
            )
        return robot

    def _check_limit(self, v: FloatArray, what: str, *, allow_inf: bool = False) -> FloatArray:
        v = np.array(v, dtype=np.float64).reshape(-1)
        if v.shape != (self.dof,):
            raise RobotModelError(f"{self.source}: {what} needs {self.dof} values, got {v.shape}")
        ok = (v > 0) & (np.isfinite(v) | allow_inf)
        if not ok.all():
            raise RobotModelError(f"{self.source}: {what} must be positive, got {v.tolist()}")
        return v

    def _set_capsules(self, specs: tuple[CapsuleSpec, ...]) -> None:
        for s in specs:
            if not isinstance(s, CapsuleSpec):
                raise RobotModelError(
                    f"{self.source}: capsules must be CapsuleSpec objects, got {type(s).__name__}"
                )
            if s.link not in self._frame_id:
                raise RobotModelError(
                    f"{self.source}: capsule {s.label!r} is attached to unknown link {s.link!r}; "
                    f"links are {list(self.link_names)}"
                )
            for what, pt in (("a", s.a), ("b", s.b)):
                arr = np.asarray(pt, dtype=np.float64)
                if arr.shape != (3,) or not np.isfinite(arr).all():
                    raise RobotModelError(
                        f"{self.source}: capsule {s.label!r}: end point {what} must be 3 finite "
                        f"numbers [m], got {pt!r}"
                    )
            if not (np.isfinite(s.radius) and s.radius >= 0):
                raise RobotModelError(
                    f"{self.source}: capsule {s.label!r}: radius must be finite and >= 0 [m], "
                    f"got {s.radius!r}"
                )
        self.capsule_specs = specs
        self.capsule_links: tuple[str, ...] = tuple(s.link for s in specs)
        self.capsule_names: tuple[str, ...] = tuple(s.label for s in specs)
        self._caps_frame_list = [int(self._frame_id[s.link]) for s in specs]
        self._caps_frame = np.asarray(self._caps_frame_list, dtype=np.intp)
        self._caps_a = np.asarray([s.a for s in specs], dtype=np.float64).reshape(-1, 3)
        self._caps_b = np.asarray([s.b for s in specs], dtype=np.float64).reshape(-1, 3)
        self._caps_r = np.asarray([s.radius for s in specs], dtype=np.float64)
        # Unique frames carrying capsules, and each capsule's position in that list.
        self._uframes, self._caps_uidx = np.unique(self._caps_frame, return_inverse=True)
        # Fast path (`capsule_kinematics`): each capsule's parent joint; its end points and its
        # link's origin in that joint's frame as homogeneous columns (n, 4, 3); the joints that
        # move it.
        model = self._model
        n = len(specs)
        joints: list[int] = []
        pts = np.ones((n, 4, 3))
        support = np.zeros((n, self.dof))
        col_of_v = {int(v): k for k, v in enumerate(self._vi)}
        for k, f in enumerate(self._caps_frame_list):
            frame = model.frames[f]
            jid = int(frame.parentJoint)
            joints.append(jid)
            T_joint_link = frame.placement.homogeneous
            pts[k, :3, 0] = T_joint_link[:3, :3] @ self._caps_a[k] + T_joint_link[:3, 3]
            pts[k, :3, 1] = T_joint_link[:3, :3] @ self._caps_b[k] + T_joint_link[:3, 3]
            pts[k, :3, 2] = T_joint_link[:3, 3]  # the link frame's origin
            for sj in model.supports[jid]:
                if sj > 0:
                    support[k, col_of_v[int(model.joints[sj].idx_v)]] = 1.0
        self._caps_joint_list = joints
        self._caps_pts_joint = pts
        self._caps_support = support
        self._caps_support.flags.writeable = False
        # Last `capsule_kinematics`: (bytes of q, result).
        self._kin_cache: tuple[bytes, CapsuleKinematics] | None = None

    def with_capsules(self, extra: Sequence[CapsuleSpec], *, replace: bool = False) -> Robot:
        """A copy of this robot with `extra` capsules added (e.g. a held payload)."""
        specs = tuple(extra) if replace else (*self.capsule_specs, *extra)
        return Robot(
            self._model.copy(),
            capsules=specs,
            v_max=self.v_max,
            a_max=self.a_max,
            name=self.name,
            source=self.source,
        )

    # ------------------------------------------------------------------ coordinates
    def _q(self, q: ArrayLike) -> FloatArray:
        if not (isinstance(q, np.ndarray) and q.dtype == np.float64):
            q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.dof,):
            raise RobotModelError(
                f"{self.name}: q must have shape ({self.dof},) (one value per joint "
                f"{self.joint_names}), got shape {q.shape}"
            )
        if not math.isfinite(q @ q):  # one dot product: NaN or inf anywhere shows up
            raise RobotModelError(f"{self.name}: q must be finite, got {q.tolist()}")
        return q

    def to_pinocchio(self, q: ArrayLike) -> FloatArray:
        """Joint angles (dof,) -> pinocchio configuration (nq,)."""
        q = self._q(q)
        if not self._any_continuous:
            return q[self._gather]
        return np.concatenate((q, np.cos(q), np.sin(q)))[self._gather]

    def from_pinocchio(self, qp: ArrayLike) -> FloatArray:
        """Pinocchio configuration (nq,) -> joint angles (dof,), continuous ones in (-pi, pi]."""
        qp = np.asarray(qp, dtype=np.float64)
        q = qp[self._qi].copy()
        c = self._qi[self.continuous]
        q[self.continuous] = np.arctan2(qp[c + 1], qp[c])
        return q

    def wrap(self, q: ArrayLike) -> FloatArray:
        """q with continuous joints wrapped to (-pi, pi]; other joints unchanged."""
        q = self._q(q).copy()
        qc = q[self.continuous]
        q[self.continuous] = qc - 2 * np.pi * np.ceil((qc - np.pi) / (2 * np.pi))
        return q

    def clip(self, q: ArrayLike) -> FloatArray:
        """q clipped to the position limits."""
        return np.clip(self._q(q), self.q_min, self.q_max)

    def within_limits(self, q: ArrayLike, tol: float = 1e-9) -> bool:
        q = self._q(q)
        return bool(np.all(q >= self.q_min - tol) and np.all(q <= self.q_max + tol))

    def random_q(self, rng: np.random.Generator, *, margin: float = 0.0) -> FloatArray:
        """A random configuration: uniform within limits (shrunk by `margin`), (-pi, pi] else."""
        lo = np.where(self.bounded, self.q_min + margin, -np.pi)
        hi = np.where(self.bounded, self.q_max - margin, np.pi)
        return rng.uniform(lo, hi)

    # ------------------------------------------------------------------ kinematics
    def _update(self, q: ArrayLike) -> None:
        pin.framesForwardKinematics(self._model, self._data, self.to_pinocchio(q))

    def _frame(self, link: str) -> int:
        try:
            return self._frame_id[link]
        except KeyError:
            raise RobotModelError(
                f"{self.name}: unknown link {link!r}; links are {list(self.link_names)}"
            ) from None

    def fk(self, q: ArrayLike) -> dict[str, FloatArray]:
        """Poses T_world_link (4, 4) of every link for joint angles q (dof,)."""
        self._update(q)
        return {n: self._data.oMf[f].homogeneous.copy() for n, f in self._frame_id.items()}

    def link_pose(self, q: ArrayLike, link: str) -> FloatArray:
        """T_world_link (4, 4) of one link."""
        fid = self._frame(link)
        self._update(q)
        return np.asarray(self._data.oMf[fid].homogeneous.copy())

    def link_pose_and_jacobian(self, q: ArrayLike, link: str) -> tuple[FloatArray, FloatArray]:
        """T_world_link (4, 4) and the (6, dof) Jacobian of the link origin, in one pass."""
        fid = self._frame(link)
        qp = self.to_pinocchio(q)
        J = pin.computeFrameJacobian(
            self._model, self._data, qp, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        J = np.array(J) if self._vi_identity else np.asarray(J)[:, self._vi]
        T = pin.updateFramePlacement(self._model, self._data, fid).homogeneous
        return np.array(T), J

    def jacobian(self, q: ArrayLike, link: str, point: ArrayLike | None = None) -> FloatArray:
        """(6, dof) Jacobian [linear; angular] of a point rigidly attached to `link`.

        `point` is in world coordinates (default: the link frame origin); axes are world-aligned.
        """
        fid = self._frame(link)
        qp = self.to_pinocchio(q)
        J = pin.computeFrameJacobian(
            self._model, self._data, qp, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        J = np.array(J) if self._vi_identity else np.asarray(J)[:, self._vi]
        if point is not None:
            p = np.asarray(point, dtype=np.float64)
            if p.shape != (3,) or not np.isfinite(p).all():
                raise RobotModelError(
                    f"{self.name}: point must be 3 finite world coordinates [m], got {point!r}"
                )
            pin.updateFramePlacement(self._model, self._data, fid)
            r = p - self._data.oMf[fid].translation
            J[:3] -= _skew(r) @ J[3:]
        return J

    @property
    def pinocchio_model(self) -> pin.Model:
        """The underlying pinocchio model (read it; copy it before changing anything)."""
        return self._model

    # ------------------------------------------------------------------ capsules
    @property
    def n_capsules(self) -> int:
        return len(self.capsule_specs)

    def capsules(self, q: ArrayLike) -> Capsules:
        """The robot's capsules in the world frame for joint angles q."""
        qp = self.to_pinocchio(q)
        pin.forwardKinematics(self._model, self._data, qp)
        pts = self._capsule_points_from_joints()
        return Capsules(pts[:, :3, 0], pts[:, :3, 1], self._caps_r, self.capsule_names)

    def capsules_and_link_pose(self, q: ArrayLike, link: str) -> tuple[Capsules, FloatArray]:
        """`capsules(q)` and `link_pose(q, link)` from one kinematics pass (the same values:
        one joint pass, then the placement of that one frame, not of every frame)."""
        fid = self._frame(link)
        kin = self._capsule_kinematics(self._q(q))  # also fills the `capsule_kinematics` cache
        # Trusted: q was checked finite by `_q`, so are the kinematics; the radii at __init__.
        caps = Capsules._trusted(kin.a, kin.b, self._caps_r, self.capsule_names)
        T = pin.updateFramePlacement(self._model, self._data, fid).homogeneous
        return caps, np.array(T)

    def _capsule_points_from_joints(self) -> FloatArray:
        """World end points a, b and link origin, (n, 4, 3) columns, from `_data.oMi`."""
        if not self._caps_joint_list:
            return np.zeros((0, 4, 3))
        oMi = self._data.oMi
        T_world_joint = np.array([oMi[j].homogeneous for j in self._caps_joint_list])
        return T_world_joint @ self._caps_pts_joint

    def capsule_kinematics(self, q: ArrayLike) -> CapsuleKinematics:
        """World capsules and the joints' world Jacobian from one kinematics pass (fast path).

        This is what a per-tick distance query needs: one pinocchio call, no per-link
        Jacobians. See `CapsuleKinematics` for how to get the Jacobian of a point.
        The last result is kept: the simulated world computes it when the arm moves and the
        safety filter asks for the same configuration (its arrays are read-only).
        """
        q = self._q(q)
        cached = self._kin_cache
        if cached is not None and cached[0] == q.tobytes():
            return cached[1]
        return self._capsule_kinematics(q)

    def _capsule_kinematics(self, q: FloatArray) -> CapsuleKinematics:
        """`capsule_kinematics` computed (never from the cache), leaving the pinocchio data
        at q; the result becomes the cached one."""
        qp = self.to_pinocchio(q)
        J = pin.computeJointJacobians(self._model, self._data, qp)  # also updates oMi
        pts = self._capsule_points_from_joints()
        J = np.array(J) if self._vi_identity else np.asarray(J)[:, self._vi]
        kin = CapsuleKinematics(pts[:, :3, 0], pts[:, :3, 1], self._caps_r, J, self._caps_support)
        for arr in (kin.a, kin.b, kin.J):
            arr.flags.writeable = False  # shared through the cache
        self._kin_cache = (q.tobytes(), kin)
        return kin

    @staticmethod
    def point_jacobian_world(kin: CapsuleKinematics, index: int, point: ArrayLike) -> FloatArray:
        """(3, dof) linear Jacobian of the world `point` (3,) moving with capsule `index`."""
        p = np.asarray(point, dtype=np.float64)
        Jv, Jw = kin.J[:3], kin.J[3:]
        return (Jv + np.cross(Jw, p, axis=0)) * kin.support[index]

    def capsules_and_jacobians(self, q: ArrayLike) -> tuple[Capsules, FloatArray, FloatArray]:
        """World capsules and, per capsule, its link's Jacobian at the link origin.

        Returns (capsules, J (n_capsules, 6, dof), origins (n_capsules, 3)). The Jacobian of a
        world point p on capsule k is ``J[k, :3] - skew(p - origins[k]) @ J[k, 3:]``.
        """
        qp = self.to_pinocchio(q)
        J0 = pin.computeJointJacobians(self._model, self._data, qp)
        J0 = np.array(J0) if self._vi_identity else np.asarray(J0)[:, self._vi]
        pts = self._capsule_points_from_joints()
        origins = np.ascontiguousarray(pts[:, :3, 2])
        Jv, Jw = J0[:3], J0[3:]
        # Linear velocity of the link origin o: v + w x o (world convention), joints masked.
        J = np.empty((self.n_capsules, 6, self.dof))
        J[:, :3] = Jv + np.cross(Jw.T[None, :, :], origins[:, None, :]).transpose(0, 2, 1)
        J[:, 3:] = Jw
        J *= self._caps_support[:, None, :]
        caps = Capsules(pts[:, :3, 0], pts[:, :3, 1], self._caps_r, self.capsule_names)
        return caps, J, origins

    def capsule_point_jacobian(self, q: ArrayLike, index: int, point: ArrayLike) -> FloatArray:
        """(3, dof) linear Jacobian of world `point` moving with robot capsule `index`."""
        if not 0 <= index < self.n_capsules:
            raise RobotModelError(f"{self.name}: no capsule {index} (have {self.n_capsules})")
        return self.jacobian(q, self.capsule_links[index], point)[:3]

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, capsules={self.n_capsules})"

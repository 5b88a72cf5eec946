"""Robot goals as joint targets: "display surface j" and "home".

Display surface j: the robot holds the container (frame C = T_world_ee @ T_ee_container) so
that surface j faces the worker:

- position: the container centre lies `distance` [m] horizontally from the worker's mid-hip
  toward the robot base, shifted `lateral_offset` [m] toward the worker's right, at
  `height_below_shoulder` [m] below the worker's shoulder line, but never so low that the
  container's capsule comes within the table model's `clearance` of the table top
  (`proact.environment`; centre z >= 0.24 m for the default container and table: a worker
  shorter than ~1.6 m gets the container at that height). The mid-hip is used (not the
  chest) because it does not move when the worker leans: a leaning worker does not pull the
  container toward the robot; the safety controller and the planner handle the lean.
- orientation: the outward normal n_j points horizontally at the worker's chest (a point 30 %
  of the way from the neck to the mid-hip). The free rotation about n_j is fixed by holding
  the container axis vertical with the tool pointing down (`axis = "down"`, the gripper above
  the box). Reason: the four surfaces are then reached by turning the last (continuous) wrist
  joint alone, the holes of a surface stand in a vertical column in front of the worker, and
  the Gen3 reaches the presentation region with its bounded joints at <= ~86 % of their range
  at the default pose, whereas a tool-up grasp puts joint 6 on its limit.
  `axis = "up"` (gripper below) is available for other arms or tables.
- joints: IK (`proact.robot.solve_ik`) seeded first with the current q, then with the
  cached solution of the same worker position bin, then with the home pose. Of the
  converged solutions that keep every robot capsule (container included) at least d_min
  (plus `clearance_margin`) from the worker's avoided parts, and every capsule but the base
  and shoulder links `clearance` above the table top, the one nearest the current q
  (continuous joints compared modulo 2 pi) wins. If none, the pose is moved back toward
  the robot in steps of `backoff_step` up to `max_backoff` (also covers a worker standing out
  of reach).
- where the head WILL be: a worker bends over the table to grasp a block faster than a still
  robot can back away (SSA with lambda 0.05 s, reacting 0.03 s late and braking at 2.5 m/s^2,
  ends ~0.19 m from a head that keeps coming at 1 m/s: `proact.control.separation`). So every
  candidate must also keep d_min(head) + `clearance_margin` from the head's predicted sweep
  (`head_sweep`: from upright to the trunk flexion that brings the shoulder within reach of
  the farthest block of each slot, `flexion_to_reach`, the body's lengths from the estimated
  trunk). The first candidate in the order above that does wins; when none does (a 2.00 m
  worker at a 0.75 m table puts the head where any reachable presentation is), the one
  farthest from the sweep.
- cache: the result is cached per (surface, worker position bin of `cache_bin` [m] in mid-hip
  x, y and shoulder height), so the same worker stance always gives the same configuration.

Without a human estimate, a nominal worker is assumed (`proact.layout`): mid-hip at
(1.50, 0, -0.02) m, shoulders 0.47 m above the table top (the defaults of
`proact.human.worker`). With these the default presentation puts the container centre at
(0.60, 0, 0.35) m, front face at x = 0.70 m. That is 5 cm nearer the robot than the idealised
robot's container (`proact.layout.PRESENTATION_CENTRE`, (0.65, 0, 0.35)):
with the container axis vertical and the tool down, the Gen3 reaches x = 0.60 m at this height
with joint 6 at ~96 % of its range, and x = 0.65 m not at all. The worker's wrist, 0.25 m in
front of the hole, is then ~0.53 m from the shoulder (arm 0.59 m).

Home: the container held tool-down at `home_center` in front of the robot base, far from
the worker.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from proact.config import Config
from proact.container import N_SURFACES, ContainerModel
from proact.environment import DEFAULT_ENVIRONMENT, EnvironmentConfig, environment_clearance
from proact.geometry import Capsules
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.human.motion import BodyDims
from proact.human.safety_spec import SafetySpec
from proact.layout import (
    BLOCK_HEIGHT,
    BLOCK_OFFSETS,
    NOMINAL_HIP_HEIGHT,
    NOMINAL_SHOULDER_HEIGHT,
    SLOT_X,
    SLOT_Y,
    STAND_X,
    STAND_Y,
)
from proact.planning.cfs import avoided_obstacles
from proact.robot.distance import pair_distances
from proact.robot.ik import solve_ik
from proact.robot.model import Robot

__all__ = [
    "GoalConfig",
    "GoalSolver",
    "JointGoal",
    "StanceTracker",
    "WorkerAnchor",
    "flexion_to_reach",
    "head_sweep",
]

FloatArray = NDArray[np.float64]

_KINOVA_HOME = (
    0.0,
    0.2618,
    3.1416,
    -2.2689,
    0.0,
    0.9599,
    1.5708,
)  # [rad] 0,15,180,-130,0,55,90 deg

_NOMINAL_TRUNK = BodyDims.from_stature(1.75, 0.95).trunk  # [m] the nominal worker's

# [m] world (3,) each: the farthest block of each cluster slot from the worker (the layout's
# slots, `proact.layout`): where a worker bends deepest to grasp.
_SLOT_TARGETS = tuple((SLOT_X + float(BLOCK_OFFSETS[:, 0].min()), y, BLOCK_HEIGHT) for y in SLOT_Y)


class GoalConfig(Config):
    """Where and how the container is presented (lengths [m])."""

    distance: float = Field(0.90, gt=0.0, le=2.0)  # mid-hip -> container centre, horizontal
    height_below_shoulder: float = Field(0.12, ge=-0.5, le=1.0)
    lateral_offset: float = Field(0.0, ge=-0.5, le=0.5)  # toward the worker's right
    axis: Literal["down", "up"] = "down"  # tool z direction (container axis), vertical
    # When no configuration holds the container with `axis` at any backoff, the other axis is
    # tried (module docstring: a tall worker or a low table puts the presentation higher than
    # the Gen3 reaches tool-down).
    axis_fallback: bool = True
    clearance_margin: float = Field(0.02, ge=0.0, le=0.5)  # beyond d_min, at the goal
    # [m] the container's lowest point above the table top at a presentation: beyond the
    # safety filter's table-row activation (D < 0.1 m at rest, `SSAConfig.environment_margin`),
    # so that a held presentation never has the filter fighting the table (which the
    # presenter would take for a leaning worker and back off).
    table_gap: float = Field(0.12, ge=0.0, le=0.5)
    backoff_step: float = Field(0.05, gt=0.0, le=0.5)
    max_backoff: float = Field(0.3, ge=0.0, le=1.0)
    cache_bin: float = Field(0.05, gt=0.0, le=1.0)
    # [m] how far the stance (mid-hip x/y or shoulder height, `WorkerAnchor.shift`) must move
    # from where the current goal was solved before the presenter re-solves it for the head
    # sweep: a stance that sits on a `cache_bin` edge flips between two bins while the worker
    # bends and straightens, and re-solving at every flip moved the container in the middle
    # of insertions (a 2.00 m worker at a 0.75 m table: 20 re-solves in one episode)
    resolve_shift: float = Field(0.05, ge=0.0, le=1.0)
    # [m] mid-hip without estimate: the nominal worker of `proact.layout`
    nominal_hip: tuple[float, float, float] = (STAND_X, STAND_Y, NOMINAL_HIP_HEIGHT)
    nominal_shoulder_height: float = Field(
        NOMINAL_SHOULDER_HEIGHT, gt=-0.5, le=2.0
    )  # [m] above table
    home_center: tuple[float, float, float] = (0.35, 0.0, 0.35)  # [m] container centre at home
    home_yaw: float = 0.0  # [rad] rotation of the container about the vertical at home
    ik_seed: tuple[float, ...] = _KINOVA_HOME  # [rad] fallback IK seed
    # A worker who leans into the presentation (head or torso inside d_min while carrying or
    # inserting) and the robot holding its goal fight: the safety filter pushes the container
    # away, the tracking pulls it back, it never settles. When the filter changed the command
    # in at least `conflict_fraction` of the ticks over `conflict_window` [s] at one goal, and
    # in each quarter of it (a sustained fight, not a reach passing by), the system presents
    # farther away by one more `backoff_step` (kept for the episode).
    conflict_window: float = Field(2.0, gt=0.0, le=30.0)
    conflict_fraction: float = Field(0.15, gt=0.0, le=1.0)
    # Where the head WILL be (`head_sweep`): a worker bends over the table to grasp blocks at
    # `sweep_targets` [m] (world), faster than a still robot can back away. Goals keep the
    # robot d_min(head) + `clearance_margin` from the whole sweep (the trunk flexing from
    # upright to as far as the reach needs, at most `sweep_max_flexion` [rad], the head
    # turned `sweep_nose_angle` [rad] forward of the trunk axis: looking down, the head
    # radius grown by `sweep_margin` [m] for twist, hip shift and sway). When no presentation
    # within `max_backoff` clears the sweep, the goal is chosen as without it (a worker who
    # can only reach the table with the head where the container must be).
    head_sweep: bool = True
    sweep_targets: tuple[tuple[float, float, float], ...] = _SLOT_TARGETS
    sweep_max_flexion: float = Field(0.9, ge=0.0, le=1.5)
    sweep_nose_angle: float = Field(0.8, ge=0.0, le=1.6)
    sweep_margin: float = Field(0.03, ge=0.0, le=0.5)
    sweep_samples: int = Field(6, ge=2, le=50)


@dataclass(frozen=True)
class WorkerAnchor:
    """Where the worker stands: mid-hip (3,), shoulder height [m], chest (3,) [m], and the
    trunk length [m] (mid-hip to neck: the body's scale, `head_sweep`)."""

    hip: FloatArray
    shoulder_height: float
    chest: FloatArray
    nominal: bool  # True when no estimate was usable
    trunk: float = _NOMINAL_TRUNK

    @classmethod
    def from_estimate(cls, human: HumanEstimate | None, config: GoalConfig) -> WorkerAnchor:
        """From the torso and upper-arm capsules of `human`; nominal when they are missing."""
        hip = np.asarray(config.nominal_hip, dtype=np.float64)
        nominal = cls(
            hip,
            config.nominal_shoulder_height,
            hip + np.array([0.0, 0.0, 0.3]),
            True,
            _NOMINAL_TRUNK,
        )
        if human is None or not human.valid or human.capsules.names is None:
            return nominal
        names = human.capsules.names
        if "torso" not in names:
            return nominal
        i = names.index("torso")
        neck, mid_hip = human.capsules.a[i], human.capsules.b[i]
        shoulders = [
            human.capsules.a[names.index(p)] for p in ("r_upper_arm", "l_upper_arm") if p in names
        ]
        sh = float(np.mean([s[2] for s in shoulders])) if shoulders else float(neck[2] - 0.02)
        trunk = float(np.linalg.norm(neck - mid_hip))
        return cls(mid_hip.copy(), sh, neck + 0.3 * (mid_hip - neck), False, trunk)

    def shift(self, other: WorkerAnchor) -> float:
        """[m] how far this stance is from `other`: the largest change of mid-hip x, mid-hip y
        and shoulder height (the quantities `key` bins)."""
        return max(
            abs(float(self.hip[0]) - float(other.hip[0])),
            abs(float(self.hip[1]) - float(other.hip[1])),
            abs(self.shoulder_height - other.shoulder_height),
        )

    def key(self, bin_size: float) -> tuple[int, int, int]:
        """The cache bin of this stance."""
        return (
            round(float(self.hip[0]) / bin_size),
            round(float(self.hip[1]) / bin_size),
            round(self.shoulder_height / bin_size),
        )


class StanceTracker:
    """Where the worker *stands*, as the running median of the estimated anchor.

    A worker reaching for a block leans, twists and sways by 0.2-0.3 m; presenting the
    container in front of that momentary pose puts it off to the side of where the worker
    will stand to insert. The median over the last `window` [s] of estimates (sampled every
    `period` [s]) follows a worker who steps to a new place but ignores the reaches.

    Laterally the stance is the station's (`GoalConfig.nominal_hip[1]`) unless
    `track_lateral`: a worker steps sideways to line the inserting hand up with the hole, so
    following the hip sideways feeds back (display moves, worker steps, display moves ...);
    measured in the demo episode, the hip drifted 0.2 m over four surfaces that way.
    """

    def __init__(
        self,
        config: GoalConfig,
        *,
        window: float = 10.0,
        period: float = 0.2,
        track_lateral: bool = False,
    ) -> None:
        self.config = config
        self.track_lateral = track_lateral
        self.period = period
        self._n = max(1, round(window / period))
        self._samples: list[tuple[FloatArray, float, FloatArray, float]] = []
        self._last_t = -np.inf
        self._anchor: WorkerAnchor | None = None  # `anchor()` of the current samples

    def update(self, t: float, human: HumanEstimate | None) -> None:
        """Add the estimate at time t [s] (sampled every `period`; nominal ones ignored)."""
        if t - self._last_t < self.period:
            return
        a = WorkerAnchor.from_estimate(human, self.config)
        if a.nominal:
            return
        self._last_t = t
        self._samples.append((a.hip, a.shoulder_height, a.chest, a.trunk))
        if len(self._samples) > self._n:
            del self._samples[0]
        self._anchor = None

    def anchor(self) -> WorkerAnchor | None:
        """The median stance, or None before any estimate.

        Computed once per sample (every `period`), then handed out again: the presenter asks
        every tick. Its arrays are read-only (shared)."""
        if self._anchor is None and self._samples:
            self._anchor = self._median_anchor()
            self._anchor.hip.flags.writeable = False
            self._anchor.chest.flags.writeable = False
        return self._anchor

    def _median_anchor(self) -> WorkerAnchor:
        """The median of the samples (at least one), computed."""
        hip = np.median(np.stack([s[0] for s in self._samples]), axis=0)
        chest = np.median(np.stack([s[2] for s in self._samples]), axis=0)
        height = float(np.median([s[1] for s in self._samples]))
        trunk = float(np.median([s[3] for s in self._samples]))
        if not self.track_lateral:
            y = float(self.config.nominal_hip[1])
            hip[1], chest[1] = y, y
        return WorkerAnchor(hip, height, chest, False, trunk)


@dataclass(frozen=True)
class JointGoal:
    """A joint target (dof,) [rad] and what it means.

    kind "display" (with `surface`) or "home"; `T_world_container` (4, 4) the container pose
    it realises; `clearance` [m] min over robot capsules x avoided parts of d - d_min at q
    (+inf without a human); `success` False when IK did not converge (q is then the best try);
    `backoff` [m] how far the presentation was moved back toward the robot.
    """

    q: FloatArray
    kind: Literal["display", "home"]
    surface: int | None
    T_world_container: FloatArray
    clearance: float
    success: bool
    reason: str = ""
    backoff: float = 0.0  # [m] how far the pose was moved back toward the robot


def flexion_to_reach(
    forward: float, lateral: float, height: float, shoulder: float, reach: float
) -> float:
    """The least trunk flexion [rad] >= 0 that brings a target within `reach` [m] of the shoulder.

    The trunk pivots about the mid-hip in the sagittal plane; the shoulder lies `shoulder` [m]
    from the pivot along the trunk axis, which makes the angle f with the vertical. The target
    is `forward` [m] ahead (>= 0), `lateral` [m] to the side and `height` [m] above the pivot.
    With D, y, h those three, |target - shoulder(f)|^2 = (D - s sin f)^2 + y^2 + (h - s cos f)^2,
    so the reach condition is D sin f + h cos f >= c = (D^2 + y^2 + h^2 + s^2 - R^2) / (2 s),
    i.e. rho sin(f + phi) >= c with rho = hypot(D, h), phi = atan2(h, D): f = asin(c / rho) - phi
    (0 when upright already reaches). When no flexion reaches (c > rho, or the target farther
    to the side than the reach), the flexion of closest approach, pi/2 - phi, is returned.
    """
    if shoulder <= 0.0 or reach <= 0.0 or forward < 0.0:
        raise ValueError(
            f"flexion_to_reach: need shoulder > 0, reach > 0, forward >= 0; got "
            f"{shoulder}, {reach}, {forward}"
        )
    rho = float(np.hypot(forward, height))
    phi = float(np.arctan2(height, forward))
    closest = max(0.5 * np.pi - phi, 0.0)
    if rho < 1e-12:
        return 0.0
    c = (forward**2 + lateral**2 + height**2 + shoulder**2 - reach**2) / (2.0 * shoulder)
    if c > rho:
        return float(closest)
    return float(min(max(np.arcsin(max(c / rho, -1.0)) - phi, 0.0), closest))


def head_sweep(
    hip: ArrayLike,
    trunk: float,
    targets: ArrayLike,
    *,
    forward: ArrayLike | None = None,
    max_flexion: float = 0.9,
    nose_angle: float = 0.8,
    samples: int = 6,
    radius: float = BodyModel().head_radius,
    axis_start: float = BodyModel().head_axis_start,
) -> Capsules:
    """Where the head passes while the worker bends to grasp at each of `targets` (world frame).

    `hip` (3,) [m] the mid-hip (the pivot), `trunk` [m] mid-hip to neck, `targets` (k, 3) [m],
    `forward` (2,) the worker's horizontal forward direction (default: toward the robot base,
    the world origin). The body's other lengths follow from `trunk` by the anthropometric
    ratios of `proact.human.motion.BodyDims` (stature = trunk / 0.290): shoulder 0.96 trunk up
    the trunk axis, arm reach 0.332 stature, neck to nose 0.115 stature. For each target the
    trunk flexes forward from upright to `flexion_to_reach` (at most `max_flexion` [rad]), the
    head turned `nose_angle` [rad] forward of the trunk axis (looking down at the table).
    Returns (k * samples,) head capsules, as `proact.human.body.BodyModel` builds the head
    (axis from `axis_start` of the way neck -> nose to the nose, `radius` [m]), at `samples`
    flexions evenly spaced over each sweep.
    """
    hip3 = np.asarray(hip, dtype=np.float64).reshape(3)
    tg = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    if not (np.isfinite(hip3).all() and np.isfinite(tg).all() and np.isfinite(trunk)):
        raise ValueError("head_sweep: hip, trunk and targets must be finite")
    if trunk <= 0.0 or samples < 2:
        raise ValueError(f"head_sweep: need trunk > 0 and samples >= 2; got {trunk}, {samples}")
    fw = -hip3[:2] if forward is None else np.asarray(forward, dtype=np.float64).reshape(2)
    nrm = float(np.linalg.norm(fw))
    fw = np.array([-1.0, 0.0]) if nrm < 1e-9 else fw / nrm
    fwd = np.array([fw[0], fw[1], 0.0])
    side = np.array([fw[1], -fw[0], 0.0])
    up = np.array([0.0, 0.0, 1.0])
    dims = BodyDims.from_stature(trunk / 0.290, 0.0)
    shoulder = 0.96 * trunk
    a_list, b_list = [], []
    for t in tg:
        rel = t - hip3
        flex = flexion_to_reach(
            max(float(rel @ fwd), 0.0), float(rel @ side), float(rel[2]), shoulder, dims.reach
        )
        for f in np.linspace(0.0, min(flex, max_flexion), samples):
            axis = np.cos(f) * up + np.sin(f) * fwd  # hip -> neck
            ahead = np.cos(f) * fwd - np.sin(f) * up  # the trunk's forward
            neck = hip3 + trunk * axis
            nose = neck + dims.neck_nose * (np.cos(nose_angle) * axis + np.sin(nose_angle) * ahead)
            a_list.append(neck + axis_start * (nose - neck))
            b_list.append(nose)
    n = len(a_list)
    if n == 0:
        return Capsules.empty()
    return Capsules(np.stack(a_list), np.stack(b_list), np.full(n, radius), ("head",) * n)


def _wrapped_distance(robot: Robot, q: FloatArray, q_ref: FloatArray) -> float:
    d = q - q_ref
    d = np.where(robot.continuous, (d + np.pi) % (2 * np.pi) - np.pi, d)
    return float(np.sum(d * d))


class GoalSolver:
    """Turns "display surface j" / "home" into joint goals for a container-holding robot."""

    def __init__(
        self,
        robot: Robot,
        container: ContainerModel | None = None,
        config: GoalConfig | None = None,
        spec: SafetySpec | None = None,
        environment: EnvironmentConfig | None = DEFAULT_ENVIRONMENT,  # None: no table
    ) -> None:
        self.robot = robot
        self.container = ContainerModel() if container is None else container
        self.config = GoalConfig() if config is None else config
        self.spec = SafetySpec.default() if spec is None else spec
        self.environment = environment
        # Lowest container centre [m]: the vertical container capsule clears the table top.
        cap = self.container.capsule_spec()
        m = self.container.mount_offset
        below = max(abs(cap.a[2] - m), abs(cap.b[2] - m))  # axis end below the centre [m]
        self._min_center_z = (
            -np.inf
            if environment is None
            else environment.table_top
            + max(environment.clearance, self.config.table_gap)
            + below
            + cap.radius
        )
        seed = np.asarray(self.config.ik_seed, dtype=np.float64)
        self._seed = robot.clip(seed if seed.shape == (robot.dof,) else np.zeros(robot.dof))
        self._cache: dict[tuple[int, int, int, int], JointGoal] = {}
        self._home: JointGoal | None = None

    # ---------------------------------------------------------------- poses
    def container_pose(
        self,
        surface: int,
        anchor: WorkerAnchor,
        backoff: float = 0.0,
        axis: Literal["down", "up"] | None = None,
    ) -> FloatArray:
        """T_world_container (4, 4) presenting `surface` (1..4) to the worker at `anchor`,
        moved `backoff` [m] toward the robot, the tool z along `axis` (None: the config's)."""
        cfg = self.config
        to_robot = -anchor.hip[:2]
        nrm = float(np.linalg.norm(to_robot))
        u = np.array([-1.0, 0.0]) if nrm < 1e-9 else to_robot / nrm  # worker's forward
        right = np.array([u[1], -u[0]])  # the worker's right: forward x up
        center = np.empty(3)
        center[:2] = anchor.hip[:2] + (cfg.distance + backoff) * u + cfg.lateral_offset * right
        center[2] = max(anchor.shoulder_height - cfg.height_below_shoulder, self._min_center_z)
        return self._pose_facing(surface, center, anchor.chest, axis)

    def _pose_facing(
        self,
        surface: int,
        center: FloatArray,
        target: FloatArray,
        axis: Literal["down", "up"] | None = None,
    ) -> FloatArray:
        n_w = np.array([target[0] - center[0], target[1] - center[1], 0.0])
        nn = float(np.linalg.norm(n_w))
        n_w = np.array([1.0, 0.0, 0.0]) if nn < 1e-9 else n_w / nn
        axis = self.config.axis if axis is None else axis
        axis_w = np.array([0.0, 0.0, -1.0 if axis == "down" else 1.0])
        n_c = self.container.surface_normal(surface)
        z_c = np.array([0.0, 0.0, 1.0])
        src = np.stack([n_c, np.cross(z_c, n_c), z_c], axis=1)
        dst = np.stack([n_w, np.cross(axis_w, n_w), axis_w], axis=1)
        T = np.eye(4)
        T[:3, :3] = dst @ src.T
        T[:3, 3] = center
        return T

    def ee_pose(self, T_world_container: ArrayLike) -> FloatArray:
        """T_world_ee (4, 4) that holds the container at `T_world_container`."""
        return np.asarray(T_world_container, dtype=np.float64) @ np.linalg.inv(
            self.container.T_ee_container
        )

    # ---------------------------------------------------------------- clearance
    def _avoided(self, human: HumanEstimate | None) -> tuple[Capsules, FloatArray]:
        if human is None or not human.valid or len(human.capsules) == 0:
            return Capsules.empty(), np.zeros(0)
        sub, d_min = avoided_obstacles(human, self.spec)  # every other person's parts too
        return sub.capsules, d_min

    def clearance(self, q: ArrayLike, human: HumanEstimate | None) -> float:
        """min of d - d_min [m] over robot capsules x avoided parts at q; +inf without one."""
        caps, d_min = self._avoided(human)
        if len(caps) == 0:
            return float("inf")
        pd = pair_distances(self.robot, q, caps)
        return float(np.min(pd.dist - d_min[None, :]))

    # ---------------------------------------------------------------- goals
    def head_sweep(self, anchor: WorkerAnchor) -> Capsules:
        """The predicted head sweep (`head_sweep`) of the worker standing at `anchor`, the head
        radius grown by `GoalConfig.sweep_margin`; empty when `GoalConfig.head_sweep` is off."""
        cfg = self.config
        if not cfg.head_sweep or not cfg.sweep_targets:
            return Capsules.empty()
        return head_sweep(
            anchor.hip,
            anchor.trunk,
            np.asarray(cfg.sweep_targets, dtype=np.float64),
            max_flexion=cfg.sweep_max_flexion,
            nose_angle=cfg.sweep_nose_angle,
            samples=cfg.sweep_samples,
            radius=BodyModel().head_radius + cfg.sweep_margin,
        )

    def sweep_clearance(self, q: ArrayLike, sweep: Capsules) -> float:
        """min of d - d_min(head) [m] over robot capsules x the `sweep` capsules at q; +inf
        for an empty sweep."""
        if len(sweep) == 0:
            return float("inf")
        pd = pair_distances(self.robot, q, sweep)
        return float(np.min(pd.dist)) - self.spec.d_min("head")

    def _solve(
        self,
        T_world_container: FloatArray,
        seeds: list[FloatArray],
        q_current: FloatArray,
        human: HumanEstimate | None,
        sweep: Capsules | None = None,
    ) -> tuple[FloatArray, bool, float, str]:
        T_ee = self.ee_pose(T_world_container)
        best: tuple[float, FloatArray, float] | None = None
        fallback: FloatArray | None = None
        for seed in seeds:
            ik = solve_ik(self.robot, T_ee, q0=seed)
            if not ik.success:
                fallback = ik.q if fallback is None else fallback
                continue
            clr = self.clearance(ik.q, human)
            if clr < self.config.clearance_margin:
                continue
            if (
                sweep is not None
                and self.sweep_clearance(ik.q, sweep) < self.config.clearance_margin
            ):
                continue  # where the head will be when the worker bends to the table
            env = self.environment
            if env is not None and environment_clearance(self.robot, ik.q, env) < 0.0:
                continue  # a link or the container below the table top + clearance
            cost = _wrapped_distance(self.robot, ik.q, q_current)
            if best is None or cost < best[0] - 1e-12:
                best = (cost, ik.q, clr)
        if best is not None:
            return best[1], True, best[2], "converged"
        q = fallback if fallback is not None else q_current
        return q, False, self.clearance(q, human), "no IK solution with enough clearance"

    def display_surface(
        self,
        surface: int,
        q_current: ArrayLike,
        human: HumanEstimate | None = None,
        anchor: WorkerAnchor | None = None,
        min_backoff: float = 0.0,
    ) -> JointGoal:
        """The joint goal presenting `surface` (1..4) to the worker (see the module docstring).

        The presentation is placed from `anchor` (e.g. a `StanceTracker`'s) when given, else
        from `human`'s current pose; clearance is always checked against `human`. The pose is
        moved back toward the robot by at least `min_backoff` [m] (a worker who leans into the
        presentation needs it farther away; see `proact.planning.presenter.Presenter`).
        """
        if not 1 <= surface <= N_SURFACES:
            raise ValueError(f"surface must be in 1..{N_SURFACES}, got {surface}")
        q_now = np.asarray(q_current, dtype=np.float64).reshape(self.robot.dof)
        if anchor is None:
            anchor = WorkerAnchor.from_estimate(human, self.config)
        key = (surface, *anchor.key(self.config.cache_bin))
        cfg = self.config
        min_backoff = min(max(float(min_backoff), 0.0), cfg.max_backoff)
        hit = self._cache.get(key)
        if hit is not None and hit.backoff >= min_backoff - 1e-9:
            clr = self.clearance(hit.q, human)
            if clr >= cfg.clearance_margin:
                return JointGoal(
                    hit.q,
                    "display",
                    surface,
                    hit.T_world_container,
                    clr,
                    True,
                    "cached",
                    hit.backoff,
                )
        seeds = [q_now]
        if hit is not None:
            seeds.append(hit.q)
        seeds.append(self._seed)
        n_steps = int(np.floor((cfg.max_backoff - min_backoff) / cfg.backoff_step + 1e-9)) + 1
        last: JointGoal | None = None
        sweep = self.head_sweep(anchor)
        # First a presentation clear of the predicted head sweep (the first in the order
        # configured axis, backoff); when none is, the one farthest from the sweep.
        widest: tuple[float, JointGoal] | None = None
        for swept in (sweep, None) if len(sweep) else (None,):
            for axis in self._axes():
                for s in range(n_steps):
                    backoff = min_backoff + s * cfg.backoff_step
                    T_wc = self.container_pose(surface, anchor, backoff, axis)
                    q, ok, clr, why = self._solve(T_wc, seeds, q_now, human, swept)
                    if backoff > 0:
                        why = f"{why}; moved {backoff:.2f} m back toward the robot"
                    if axis != cfg.axis:
                        why = f"{why}; held tool-{axis} (tool-{cfg.axis} out of reach)"
                    goal = JointGoal(q, "display", surface, T_wc, clr, ok, why, backoff)
                    if ok and (swept is not None or not len(sweep)):
                        self._cache[key] = goal
                        return goal
                    if ok:
                        sc = self.sweep_clearance(q, sweep)
                        if widest is None or sc > widest[0] + 1e-9:
                            widest = (sc, goal)
                    if axis == cfg.axis and swept is None:
                        last = goal  # the failure reported: the configured axis, farthest back
        if widest is not None:
            sc, g = widest
            goal = dataclasses.replace(
                g, reason=f"{g.reason}; {sc:+.3f} m from the predicted head sweep (none clears it)"
            )
            self._cache[key] = goal
            return goal
        assert last is not None
        return last

    def _axes(self) -> tuple[Literal["down", "up"], ...]:
        """The tool axes to try, in order: the configured one, then the other (fallback)."""
        other: Literal["down", "up"] = "up" if self.config.axis == "down" else "down"
        return (self.config.axis, other) if self.config.axis_fallback else (self.config.axis,)

    def home(self) -> JointGoal:
        """The home goal: the container tool-down at `home_center` (computed once)."""
        if self._home is None:
            cfg = self.config
            center = np.asarray(cfg.home_center, dtype=np.float64)
            target = center + np.array([np.cos(cfg.home_yaw), np.sin(cfg.home_yaw), 0.0])
            T_wc = self._pose_facing(1, center, target)
            ik = solve_ik(
                self.robot, self.ee_pose(T_wc), q0=self._seed, rng=np.random.default_rng(0)
            )
            self._home = JointGoal(ik.q, "home", None, T_wc, float("inf"), ik.success, ik.reason)
        return self._home

    def clear_cache(self) -> None:
        """Forget cached presentation solutions."""
        self._cache.clear()

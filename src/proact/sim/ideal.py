"""The worker alone against an idealised robot: training data and timing without the simulator.

`IdealRobot` is a container that turns to the needed surface at a fixed pose
(`proact.layout.PRESENTATION_CENTRE`) in a given move time, commanded by the worker's events;
`IdealWorld` puts it on the table with the blocks as a world with `World`'s interface
(`proact.sim.rollout.WorldLike`: `advance_to(t)`, `view()`, `apply(events, t)`), so that
`standalone_rollout` steps its worker through the same loop (`proact.sim.rollout.rollout`) as
`proact.sim.episode.run_episode`. Its rollouts make the intention training data
(`proact.intention.task_data`) and calibrate the worker's timing (`proact.experiments.realism`).

The ideal world's events: a grasp takes the block off the table, a drop puts it back, an
insert goes in when the block's surface faces the worker and the container is settled (as
the worker saw it this tick) and otherwise puts the block back on the table. The robot moves
on `command` events (baseline) or on `reach_start` / `change_mind` toward a block of another
surface (proactive).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.container import (
    N_BLOCKS,
    N_SURFACES,
    ContainerModel,
    facing_surface_of,
    surface_of_block,
)
from proact.errors import ConfigError
from proact.geometry import Capsules
from proact.human.body import keypoint_index
from proact.human.scene import SceneView, Worker, WorkerEvent, WorkerStep
from proact.human.worker import Mode
from proact.layout import PRESENTATION_CENTRE
from proact.sim.rollout import rollout
from proact.sim.world import AppliedEvents, apply_worker_events

__all__ = ["IdealRobot", "IdealWorld", "standalone_rollout"]

FloatArray = NDArray[np.float64]
_NECK = keypoint_index("neck")


@dataclass
class IdealRobot:
    """A container that turns to the needed surface in `move_time` [s], at a fixed pose.

    The container's axis is vertical with its centre at `center` [m]; showing surface j turns
    it about the vertical so that n_j points at +x (the worker). It starts turned 45 degrees
    (no surface facing). `mode` "baseline" moves on `command` events; "proactive" moves on
    the worker's `reach_start`/`change_mind` toward a block of another surface, after
    `latency` [s] (0 = an oracle). It counts as settled `settle_time` [s] after arriving.
    """

    center: tuple[float, float, float] = PRESENTATION_CENTRE
    move_time: float = 2.5  # [s] mean time of a move
    move_spread: float = 0.0  # [s] each move takes move_time + U(-spread, spread)
    seed: int = 0  # of the move-time draws
    settle_time: float = 0.2  # [s]
    latency: float = 0.0  # [s]
    mode: Mode = "proactive"
    container: ContainerModel = field(default_factory=ContainerModel)

    def __post_init__(self) -> None:
        self._angle = math.pi / 4
        self._from = self._angle
        self._to = self._angle
        self._t_start = -math.inf
        self._t_arrive = -math.inf
        self._target: int | None = None
        self._pending: list[tuple[float, int]] = []
        self._c = self.container.capsule_spec()
        self._rng = np.random.default_rng(self.seed)
        self._move_T = self.move_time
        self._holes_c = self.container.hole_positions()
        self._normals_c = np.stack(
            [self.container.surface_normal(j) for j in range(1, N_SURFACES + 1)]
        )
        self._T_static: tuple[float, FloatArray] | None = None
        self._cache: tuple[FloatArray, FloatArray, FloatArray, int | None, Capsules] | None = None

    @staticmethod
    def _angle_for(surface: int) -> float:
        # Container frame: z down (tool axis), so R = Rz(psi) Rx(pi) maps n_j = (cos a, sin a, 0)
        # to (cos(psi - a), sin(psi - a), 0); it faces +x when psi = a.
        return (surface - 1) * math.pi / 2

    def T_world_container(self, t: float) -> FloatArray:
        """(4, 4) container pose at time `t` [s] (read-only when static)."""
        if t >= self._t_arrive:
            if self._T_static is not None and self._T_static[0] == self._to:
                return self._T_static[1]
            ang = self._to
        else:
            from proact.human.motion import min_jerk

            s, _, _ = min_jerk((t - self._t_start) / self._move_T)
            ang = self._from + (self._to - self._from) * s
        c, s_ = math.cos(ang), math.sin(ang)
        Rz = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        Rx = np.diag([1.0, -1.0, -1.0])
        T = np.eye(4)
        T[:3, :3] = Rz @ Rx
        T[:3, 3] = self.center
        if t >= self._t_arrive:
            T.flags.writeable = False
            self._T_static = (ang, T)
        return T

    def command(self, t: float, surface: int) -> None:
        """Start turning to `surface` at time `t` [s] (no-op if already going there)."""
        if surface == self._target:
            return
        T = self.T_world_container(t)
        cur = math.atan2(T[1, 0], T[0, 0])
        goal = self._angle_for(surface)
        delta = (goal - cur + math.pi) % (2 * math.pi) - math.pi  # shortest turn
        self._from, self._to = cur, cur + delta
        self._move_T = self.move_time + self.move_spread * float(self._rng.uniform(-1.0, 1.0))
        self._t_start, self._t_arrive = t, t + self._move_T
        self._target = surface

    def on_events(self, events: tuple[WorkerEvent, ...]) -> None:
        for e in events:
            if self.mode == "baseline" and e.kind == "command" and e.surface is not None:
                self.command(e.t, e.surface)
            if self.mode == "proactive" and e.kind in ("reach_start", "change_mind") and e.block:
                self._pending.append((e.t + self.latency, surface_of_block(e.block)))

    def update(self, t: float) -> None:
        keep = []
        for tt, s in self._pending:
            if tt <= t + 1e-9:
                self.command(tt, s)
            else:
                keep.append((tt, s))
        self._pending = keep

    def _geometry(
        self, T: FloatArray, viewer: FloatArray
    ) -> tuple[FloatArray, FloatArray, int | None, Capsules]:
        """Hole positions (12, 3), normals (4, 3), facing surface and capsules at pose `T`."""
        R, p = T[:3, :3], T[:3, 3]
        holes = self._holes_c @ R.T + p
        normals = self._normals_c @ R.T
        # Facing test from the worker's direction, level with the container.
        facing = facing_surface_of(normals, np.array([viewer[0] - p[0], viewer[1] - p[1], 0.0]))
        ca, cb = np.asarray(self._c.a, float), np.asarray(self._c.b, float)
        off = np.array([0.0, 0.0, self.container.mount_offset])
        ee = R @ (-off) + p  # end-effector origin (above the box: tool z points down)
        elbow = np.array([0.30, 0.0, 0.80])
        caps = Capsules(
            np.stack([R @ (ca - off) + p, ee, elbow]),
            np.stack([R @ (cb - off) + p, elbow, np.array([0.0, 0.0, 0.25])]),
            np.array([self._c.radius, 0.06, 0.07]),
            ("container", "forearm_link", "upper_arm_link"),
        )
        for arr in (holes, normals):
            arr.flags.writeable = False
        return holes, normals, facing, caps

    def view(
        self,
        t: float,
        block_positions: FloatArray,
        inserted: frozenset[int],
        viewer: FloatArray,
    ) -> SceneView:
        T = self.T_world_container(t)
        moving = t < self._t_arrive
        settled = t >= self._t_arrive + self.settle_time
        if self._cache is None or (
            self._cache[0] is not T and not np.array_equal(self._cache[0], T)
        ):
            self._cache = (T, *self._geometry(T, viewer))
        _, holes, normals, facing, caps = self._cache
        return SceneView(
            t=t,
            block_positions=block_positions,
            hole_positions=holes,
            surface_normals=normals,
            facing_surface=facing,
            container_settled=bool(settled and facing is not None),
            robot_capsules=caps,
            inserted=inserted,
            robot_moving=moving,
        )


class IdealWorld:
    """The table, the blocks and an `IdealRobot`, as a `proact.sim.rollout.WorldLike`.

    `block_positions` (12, 3) [m] are the blocks' places on the table; `blocks` restricts the
    task to a subset (the others count as absent: NaN in the view). `viewer` (3,) [m] is where
    the worker looks from (the facing test). The clock starts at 0 s; `advance_to(t)` moves
    the robot to time `t`, `view()` is what the worker sees then and `apply(events, t)` lets
    the worker's events act (module docstring) and tells the robot about them.
    """

    def __init__(
        self,
        robot: IdealRobot,
        block_positions: ArrayLike,
        viewer: ArrayLike,
        *,
        blocks: tuple[int, ...] | None = None,
    ) -> None:
        home = np.array(block_positions, dtype=np.float64)
        if home.shape != (N_BLOCKS, 3):
            raise ConfigError(f"IdealWorld: block_positions must be (12, 3), got {home.shape}")
        self.robot = robot
        self.t = 0.0  # [s]
        self._home = home
        self._viewer = np.asarray(viewer, dtype=np.float64)
        self._pos = home.copy()
        if blocks is not None:
            for b in range(1, N_BLOCKS + 1):
                if b not in blocks:
                    self._pos[b - 1] = np.nan
        self._inserted: set[int] = set()
        self._pos_view = self._frozen_positions()
        self._view: SceneView | None = None  # what the worker saw at `t`

    def _frozen_positions(self) -> FloatArray:
        pos = self._pos.copy()
        pos.flags.writeable = False
        return pos

    @property
    def inserted(self) -> frozenset[int]:
        """The blocks in the container."""
        return frozenset(self._inserted)

    def advance_to(self, t: float) -> None:
        """Make `t` [s] the present: the robot starts the moves due by then."""
        self.t = t
        self.robot.update(t)
        self._view = None

    def view(self) -> SceneView:
        """What the worker sees now (blocks read-only, NaN rows: held, inserted or absent)."""
        v = self.robot.view(self.t, self._pos_view, frozenset(self._inserted), self._viewer)
        self._view = v
        return v

    # ------------------------------------------------------------------ task events
    def grasp(self, block: int) -> bool:
        """The worker picks `block` up: it leaves the table (always accepted)."""
        self._pos[block - 1] = np.nan
        return True

    def drop(self, block: int) -> None:
        """The worker puts `block` back where it lay."""
        self._pos[block - 1] = self._home[block - 1]

    def insert(self, block: int) -> bool:
        """`block` goes in if its surface faced the worker, settled, as seen now; otherwise it
        goes back on the table (a bad insert counts as a drop)."""
        seen = self._view if self._view is not None else self.view()
        if seen.facing_surface == surface_of_block(block) and seen.container_settled:
            self._inserted.add(block)
            return True
        self._pos[block - 1] = self._home[block - 1]
        return False

    def apply(self, events: Iterable[WorkerEvent], t: float) -> AppliedEvents:
        """Let the worker's `events` at time `t` [s] act on the blocks, then on the robot."""
        evs = tuple(events)
        applied = apply_worker_events(self, evs, t)
        if evs:
            self._pos_view = self._frozen_positions()
        self.robot.on_events(evs)
        return applied


def standalone_rollout(
    worker: Worker,
    block_positions: ArrayLike,
    rng: np.random.Generator,
    *,
    mode: Mode | None = None,
    robot_move_time: float = 2.5,
    robot_move_spread: float = 0.5,
    robot_latency: float = 0.0,
    blocks: tuple[int, ...] | None = None,
    dt: float = 1.0 / 30.0,
    t_max: float = 300.0,
    robot: IdealRobot | None = None,
) -> list[WorkerStep]:
    """Run `worker` in an `IdealWorld`, without the simulator; returns one step per tick.

    `block_positions` (12, 3) [m] are the blocks on the table (e.g. from
    `proact.layout.sample_block_layout`). `blocks` restricts the task to a subset (the others
    count as absent); `mode` is the robot's condition (defaults to the worker's). The robot
    (`robot`, or an `IdealRobot` seeded from `rng`) shows the needed surface
    `robot_move_time` +- U(`robot_move_spread`) [s] after a command (baseline; the paper: "it
    generally takes 2-3 seconds for the robot to move") or after the worker starts reaching
    for a block of another surface plus `robot_latency` [s] (proactive). The worker looks from
    its neck at reset. Stops when the worker is done or at `t_max` [s]. Step i is at time
    i * dt; step 0 is `reset`. About 0.1-0.15 s of CPU per 12-block episode (~75 s simulated)
    at 30 Hz on one core.

    Example (training data for an intention classifier)::

        rng = np.random.default_rng(0)
        for params in sample_population(20, rng):
            steps = standalone_rollout(SimulatedWorker(params), sample_block_layout(rng), rng)
            X = np.stack([s.keypoints for s in steps])  # (T, 9, 3) [m], every 1/30 s
            y = np.array([s.intention for s in steps])  # 0 or the block being reached
    """
    pos0 = np.array(block_positions, dtype=np.float64)
    if pos0.shape != (N_BLOCKS, 3):
        raise ConfigError(f"standalone_rollout: block_positions must be (12, 3), got {pos0.shape}")
    m: Mode = mode if mode is not None else getattr(worker, "mode", "proactive")
    bot = robot
    if bot is None:
        bot = IdealRobot(
            move_time=robot_move_time,
            move_spread=robot_move_spread,
            latency=robot_latency,
            mode=m,
            seed=int(rng.integers(2**62)),
        )
    steps = [worker.reset(rng)]
    world = IdealWorld(bot, pos0, steps[0].keypoints[_NECK], blocks=blocks)
    for tick in rollout(world, worker, dt, range(1, math.ceil(t_max / dt) + 1)):
        steps.append(tick.step)
        if tick.step.done:
            break
    return steps

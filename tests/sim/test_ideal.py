"""Worlds a worker steps in: `World` and the idealised `IdealWorld` honour one contract.

Both are `proact.sim.rollout.WorldLike` (`advance_to(t)`, `view()`, `apply(events, t)`) and
act on the worker's task events the same way where the physics agree: a grasp takes the block
off the table, a drop puts it back, an insert into the surface facing the worker (settled)
goes in and a command is collected. The ideal world's own rules (a bad insert puts the block
back, the robot reacts to the worker's events) and the timing metric of its rollouts follow.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from proact.container import robot_with_container, surface_of_block
from proact.human.scene import WorkerEvent, WorkerStep
from proact.human.worker import SimulatedWorker, WorkerParams
from proact.layout import WORKER_VIEWPOINT, block_positions, sample_block_layout
from proact.planning.goals import GoalSolver
from proact.sim.ideal import IdealRobot, IdealWorld, standalone_rollout
from proact.sim.metrics import task_times
from proact.sim.rollout import WorldLike, rollout
from proact.sim.scenario import LayoutConfig
from proact.sim.world import World

ALL = frozenset(range(1, 13))


@dataclass
class Scene:
    world: WorldLike
    facing: int  # the surface shown to the worker, settled
    home: np.ndarray  # (12, 3) [m] where the blocks lie


def _sim_world() -> Scene:
    """The simulator's world with the robot holding surface 2 toward the worker, still."""
    robot = robot_with_container()
    solver = GoalSolver(robot)
    goal = solver.display_surface(2, solver.home().q)
    assert goal.success
    w = World.create(layout=LayoutConfig(), q0=goal.q, task_blocks=ALL)
    for _ in range(12):  # 0.36 s still > settle_time
        w.step_robot(np.zeros(robot.dof), 0.03, 1)
    assert w.facing_surface() == 2 and w.settled
    return Scene(w, 2, block_positions(LayoutConfig()))


def _ideal_world() -> Scene:
    """The idealised robot showing surface 2 since long ago."""
    bot = IdealRobot()
    bot.command(-10.0, 2)
    home = sample_block_layout(np.random.default_rng(0))
    return Scene(IdealWorld(bot, home, WORKER_VIEWPOINT), 2, home)


WORLDS: dict[str, Callable[[], Scene]] = {"world": _sim_world, "ideal": _ideal_world}


@pytest.fixture(params=sorted(WORLDS))
def scene(request: pytest.FixtureRequest) -> Scene:
    return WORLDS[str(request.param)]()


def _at(scene: Scene, t: float) -> None:
    scene.world.advance_to(t)


def test_view_is_at_the_present_with_every_block_on_the_table(scene: Scene) -> None:
    """After advance_to(t) the view is at time t, the blocks where they lie, none inserted."""
    _at(scene, 1.0)
    v = scene.world.view()
    assert v.t == 1.0
    np.testing.assert_array_equal(v.block_positions, scene.home)
    assert v.facing_surface == scene.facing and v.container_settled
    assert v.inserted == frozenset()


def test_grasp_takes_the_block_off_the_table_and_drop_puts_it_back(scene: Scene) -> None:
    """A grasp is accepted and the block's row turns NaN; after a drop it is home again."""
    _at(scene, 1.0)
    scene.world.view()
    got = scene.world.apply([WorkerEvent("grasp", 1.0, 4)], 1.0)
    assert got.records == (
        {"t": 1.0, "kind": "grasp", "block": 4, "surface": None, "accepted": True},
    )
    assert np.isnan(scene.world.view().block_positions[3]).all()
    scene.world.apply([WorkerEvent("drop", 1.0, 4)], 1.0)
    np.testing.assert_array_equal(scene.world.view().block_positions[3], scene.home[3])


def test_insert_into_the_facing_surface_goes_in(scene: Scene) -> None:
    """Grasped, then inserted into its surface shown settled: accepted, inserted, off the table."""
    b = 3 * scene.facing - 1  # a block of the facing surface
    _at(scene, 1.0)
    scene.world.view()
    got = scene.world.apply([WorkerEvent("grasp", 1.0, b), WorkerEvent("insert", 1.0, b)], 1.0)
    assert got.inserted == (b,)
    assert [r["accepted"] for r in got.records] == [True, True]
    v = scene.world.view()
    assert v.inserted == frozenset({b}) and np.isnan(v.block_positions[b - 1]).all()


def test_insert_into_another_surface_is_refused(scene: Scene) -> None:
    """A block of a surface that does not face the worker does not go in."""
    b = 1 if scene.facing != 1 else 4
    assert surface_of_block(b) != scene.facing
    _at(scene, 1.0)
    scene.world.view()
    got = scene.world.apply([WorkerEvent("grasp", 1.0, b), WorkerEvent("insert", 1.0, b)], 1.0)
    assert got.inserted == () and got.records[1]["accepted"] is False
    assert scene.world.view().inserted == frozenset()


def test_commands_are_collected_and_every_event_recorded(scene: Scene) -> None:
    """Commands come back in order; reach and touch events are only recorded."""
    _at(scene, 1.0)
    scene.world.view()
    evs = [
        WorkerEvent("command", 1.0, surface=3),
        WorkerEvent("reach_start", 1.0, 7),
        WorkerEvent("touch_start", 1.0),
        WorkerEvent("command", 1.0, surface=1),
    ]
    got = scene.world.apply(evs, 1.0)
    assert got.commands == (3, 1) and got.inserted == ()
    assert [r["kind"] for r in got.records] == [e.kind for e in evs]


def test_a_worker_steps_through_the_one_loop(scene: Scene) -> None:
    """`rollout` steps a simulated worker in either world at ticks k * dt."""
    w = SimulatedWorker(WorkerParams())
    w.reset(np.random.default_rng(0))
    ticks = list(rollout(scene.world, w, 0.05, range(1, 41)))
    assert [t.k for t in ticks] == list(range(1, 41))
    assert all(t.t == t.k * 0.05 and t.view.t == t.t for t in ticks)
    assert any(e.kind == "reach_start" for t in ticks for e in t.step.events)


# ---------------------------------------------------------------------- the ideal world's own rules
def test_ideal_bad_insert_puts_the_block_back_on_the_table() -> None:
    """Not facing or not settled: the inserted block returns to where it lay (a drop)."""
    home = sample_block_layout(np.random.default_rng(1))
    for shown, t in ((2, 5.0), (1, 2.6)):  # wrong surface; right one, not yet settled
        bot = IdealRobot(move_spread=0.0)
        bot.command(0.0, shown)
        world = IdealWorld(bot, home, WORKER_VIEWPOINT)
        world.advance_to(t)
        world.view()
        got = world.apply([WorkerEvent("grasp", t, 1), WorkerEvent("insert", t, 1)], t)
        assert got.inserted == ()
        np.testing.assert_array_equal(world.view().block_positions[0], home[0])


def test_ideal_blocks_outside_the_task_are_absent() -> None:
    """`blocks` restricts the task: the other rows of the view are NaN."""
    home = sample_block_layout(np.random.default_rng(1))
    world = IdealWorld(IdealRobot(), home, WORKER_VIEWPOINT, blocks=(2, 11))
    pos = world.view().block_positions
    assert np.isfinite(pos[[1, 10]]).all() and np.isnan(np.delete(pos, [1, 10], axis=0)).all()
    with pytest.raises(ValueError):
        pos[1, 0] = 0.0  # the view is read-only


@pytest.mark.parametrize(
    ("mode", "event"),
    [
        ("baseline", WorkerEvent("command", 1.0, surface=3)),
        ("proactive", WorkerEvent("reach_start", 1.0, 8)),
    ],
)
def test_ideal_robot_turns_on_the_worker_s_event(mode: str, event: WorkerEvent) -> None:
    """Baseline: a command; proactive: a reach toward a block of another surface (after the
    latency). The surface then faces the worker, settled, move + settle time later."""
    bot = IdealRobot(mode=mode, latency=0.5)  # type: ignore[arg-type]
    world = IdealWorld(bot, sample_block_layout(np.random.default_rng(2)), WORKER_VIEWPOINT)
    world.advance_to(1.0)
    world.view()
    world.apply([event], 1.0)
    delay = bot.move_time + bot.settle_time + (0.5 if mode == "proactive" else 0.0)
    world.advance_to(1.0 + delay - 0.05)
    assert not world.view().container_settled
    world.advance_to(1.0 + delay + 0.05)
    v = world.view()
    assert v.facing_surface == 3 and v.container_settled


def test_standalone_rollout_is_the_rollout_loop_in_an_ideal_world() -> None:
    """`standalone_rollout` = reset, then `rollout` in an `IdealWorld` until done."""
    layout = sample_block_layout(np.random.default_rng(3))
    a = standalone_rollout(SimulatedWorker(), layout, np.random.default_rng(4), blocks=(1, 2))
    rng = np.random.default_rng(4)
    bot = IdealRobot(move_spread=0.5, seed=int(rng.integers(2**62)))
    w = SimulatedWorker()
    first = w.reset(rng)
    world = IdealWorld(bot, layout, first.keypoints[1], blocks=(1, 2))
    b = [first]
    for tick in rollout(world, w, 1.0 / 30.0, range(1, 9001)):
        b.append(tick.step)
        if tick.step.done:
            break
    assert len(a) == len(b) and a[-1].done
    assert all(
        np.array_equal(x.keypoints, y.keypoints) and x.events == y.events
        for x, y in zip(a, b, strict=True)
    )
    assert world.inserted == frozenset({1, 2})


def test_task_times_definitions() -> None:
    """Per-surface, first-block and next-block times from insert events."""
    kp = np.zeros((9, 3))

    def ins(t: float, b: int) -> WorkerStep:
        return WorkerStep(kp, 0, "insert", (WorkerEvent("insert", t, b),))

    steps = [ins(9.0, 1), ins(14.0, 2), ins(19.0, 3), ins(28.0, 10), ins(33.0, 12), ins(37.0, 11)]
    tt = task_times(steps)
    assert tt.task == 37.0
    assert tt.surfaces == (19.0, 18.0)
    assert tt.first_blocks == (9.0, 9.0)
    assert tt.next_blocks == (5.0, 5.0, 5.0, 4.0)

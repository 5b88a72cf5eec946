"""The simulated worker does the task: order, waiting, baseline commands, disturbances."""

from __future__ import annotations

import numpy as np
import pytest

from proact.container import surface_of_block
from proact.geometry import capsule_distance
from proact.human.body import BodyModel, keypoint_index
from proact.human.safety_spec import SafetySpec
from proact.human.scene import OTHER, WorkerStep
from proact.human.worker import SimulatedWorker, WorkerParams
from proact.sim.ideal import IdealRobot, standalone_rollout
from proact.sim.metrics import task_times

from .worker_helpers import (
    ALL_BLOCKS,
    DT,
    LAYOUT,
    events,
    inserted_blocks,
    mirror_view,
    static_view,
    surfaces_contiguous,
)


@pytest.fixture(scope="module", params=["proactive", "baseline"])
def full_episode(request: pytest.FixtureRequest) -> tuple[str, list[WorkerStep]]:
    mode = str(request.param)
    w = SimulatedWorker(WorkerParams(), mode)  # type: ignore[arg-type]
    return mode, standalone_rollout(w, LAYOUT, np.random.default_rng(21))


def test_twelve_blocks_each_inserted_once_one_surface_at_a_time(
    full_episode: tuple[str, list[WorkerStep]],
) -> None:
    """A 12-block episode ends done, with every block inserted exactly once, surface by surface."""
    _, steps = full_episode
    assert steps[-1].done
    ins = inserted_blocks(steps)
    assert sorted(ins) == list(ALL_BLOCKS)
    assert surfaces_contiguous(ins)
    assert not [e for e in events(steps) if e[1] == "drop"]  # no refused insert
    # Disturbances are off by default: none of their events or phases occur.
    kinds = {e[1] for e in events(steps)}
    assert not kinds & {"change_mind", "drop", "touch_start", "touch_end"}
    assert not {s.phase for s in steps} & {"hesitate", "touch", "drop"}


def test_intention_is_the_reached_block_from_reach_start_to_grasp(
    full_episode: tuple[str, list[WorkerStep]],
) -> None:
    """Ground truth: intention = i from reach_start(i) up to grasp(i), 0 otherwise."""
    _, steps = full_episode
    expected = OTHER
    for s in steps:
        for e in s.events:
            if e.kind in ("reach_start", "change_mind"):
                expected = e.block
            elif e.kind == "grasp":
                expected = OTHER
        assert s.intention == expected
        assert (s.intention != OTHER) == (s.phase in ("reach", "hesitate", "grasp"))


def test_baseline_commands_each_surface_and_waits_for_the_robot(
    full_episode: tuple[str, list[WorkerStep]],
) -> None:
    """Baseline: one command per surface, before its first reach; no reach while the robot moves."""
    mode, steps = full_episode
    ev = events(steps)
    commands = [e for e in ev if e[1] == "command"]
    if mode == "proactive":
        assert not commands
        return
    assert [c[3] for c in commands] == [surface_of_block(b) for b in inserted_blocks(steps)[::3]]
    robot = IdealRobot(move_spread=0.0)
    for t, kind, block, _ in ev:
        if kind == "reach_start":
            assert block is not None
            cmd = max(c[0] for c in commands if c[3] == surface_of_block(block) and c[0] <= t)
            # The robot needs its move time (2.5 +- 0.5 s) plus settling after the command.
            assert t - cmd >= robot.move_time - 0.5 + robot.settle_time - 1e-9


def test_baseline_single_block_time_includes_the_robot_move() -> None:
    """Baseline timing: 1 block on 1 surface takes longer than the robot move plus a reach cycle."""
    w = SimulatedWorker(WorkerParams(), "baseline")
    steps = standalone_rollout(
        w, LAYOUT, np.random.default_rng(4), blocks=(5,), robot_move_spread=0.0
    )
    tt = task_times(steps)
    assert tt.first_blocks[0] == tt.task
    assert 2.5 + 3.0 < tt.task < 13.0


def test_waits_holding_the_block_when_the_container_is_not_ready() -> None:
    """With the container never ready, the worker grasps, then waits away from the container."""
    for facing, settled in ((None, False), (1, False), (2, True)):
        w = SimulatedWorker(WorkerParams(block_order="habit", surface_order=(1, 2, 3, 4)))
        w.reset(np.random.default_rng(0))
        view = static_view(0.0, facing, settled)
        phases = []
        steps = []
        for i in range(1, 450):  # 15 s
            st = w.step(static_view(i * DT, facing, settled), DT)
            steps.append(st)
            phases.append(st.phase)
        ev = events(steps)
        assert [k for _, k, _, _ in ev][:2] == ["reach_start", "grasp"]
        assert not [e for e in ev if e[1] == "insert"]
        assert phases[-1] == "wait" and steps[-1].held_block == 1
        wrist = steps[-1].keypoints[keypoint_index("r_wrist")]
        hole = view.hole_positions[0]
        assert np.linalg.norm(wrist - hole) > 0.3  # holding the block near the body


def test_proactive_worker_inserts_when_the_surface_comes() -> None:
    """The waiting worker carries and inserts once the needed surface faces it, settled."""
    w = SimulatedWorker(WorkerParams(block_order="habit", surface_order=(1, 2, 3, 4)))
    w.reset(np.random.default_rng(0))
    got = []
    for i in range(1, 600):
        ready = i * DT > 8.0
        st = w.step(static_view(i * DT, 1 if ready else None, ready), DT)
        got += [(e.t, e.kind) for e in st.events]
    inserts = [t for t, k in got if k == "insert"]
    assert inserts and inserts[0] > 8.0


def _with(**kw: float) -> WorkerParams:
    return WorkerParams.model_validate(WorkerParams().model_dump() | kw)


def test_change_of_mind_switches_target_mid_reach() -> None:
    """p_change_mind = 1: each first reach is abandoned mid-way for another block."""
    w = SimulatedWorker(_with(p_change_mind=1.0))
    steps = standalone_rollout(w, LAYOUT, np.random.default_rng(2), blocks=(1, 2, 3))
    ev = events(steps)
    changes = [e for e in ev if e[1] == "change_mind"]
    assert len(changes) >= 2  # the last block of a surface has no alternative
    for t, _, b, _ in changes:
        prev = [e for e in ev if e[0] <= t and e[1] == "reach_start"][-1]
        assert prev[2] != b and t > prev[0]
    assert sorted(inserted_blocks(steps)) == [1, 2, 3]


def test_wrong_block_is_grasped_then_put_back() -> None:
    """p_wrong_block = 1: the worker picks a block of another surface, drops it, goes on."""
    w = SimulatedWorker(_with(p_wrong_block=1.0))
    steps = standalone_rollout(w, LAYOUT, np.random.default_rng(3), blocks=(1, 2, 3, 10))
    ev = events(steps)
    drops = [e for e in ev if e[1] == "drop"]
    assert drops
    ins = inserted_blocks(steps)
    assert sorted(ins) == [1, 2, 3, 10] and surfaces_contiguous(ins)
    for t, _, b, _ in drops:
        grasps = [e for e in ev if e[1] == "grasp" and e[0] <= t]
        assert grasps[-1][2] == b


def test_hesitation_pauses_mid_reach() -> None:
    """p_hesitate = 1: a reach stops (wrist nearly still) before reaching the block."""
    w = SimulatedWorker(_with(p_hesitate=1.0, sway_sd=0.0))
    steps = standalone_rollout(w, LAYOUT, np.random.default_rng(4), blocks=(4,))
    hes = [i for i, s in enumerate(steps) if s.phase == "hesitate"]
    assert len(hes) * DT >= 0.25
    k = keypoint_index("r_wrist")
    w_mid = np.stack([steps[i].keypoints[k] for i in hes])
    assert np.max(np.linalg.norm(np.diff(w_mid, axis=0), axis=1)) / DT < 0.05
    assert all(steps[i].intention == 4 for i in hes)
    assert np.linalg.norm(w_mid[-1] - LAYOUT[3]) > 0.08  # not yet at the block


def test_touch_moves_the_free_hand_to_the_robot() -> None:
    """p_touch = 1: the free (left) hand goes to the nearest robot capsule and back."""
    w = SimulatedWorker(_with(p_touch=1.0))
    steps = standalone_rollout(w, LAYOUT, np.random.default_rng(5), blocks=(7,))
    ev = [e[1] for e in events(steps)]
    assert ev.count("touch_start") == 1 and ev.count("touch_end") == 1
    assert ev.index("touch_start") < ev.index("touch_end") < ev.index("reach_start")
    bot = IdealRobot()
    robot = bot.view(0.0, LAYOUT, frozenset(), np.array([1.5, 0.0, 0.5])).robot_capsules
    body = BodyModel()
    gaps = [
        capsule_distance(body.capsules(s.keypoints).subset([7]), robot).dist.min()
        for s in steps
        if s.phase == "touch"
    ]
    assert body.capsules(steps[0].keypoints).names[7] == "l_hand"
    assert min(gaps) < 0.05


def test_early_start_reaches_while_the_robot_still_moves() -> None:
    """p_early_start = 1 (baseline): the reach starts before the robot has arrived."""
    for p, early in ((1.0, True), (0.0, False)):
        w = SimulatedWorker(_with(p_early_start=p), "baseline")
        steps = standalone_rollout(
            w, LAYOUT, np.random.default_rng(6), blocks=(1, 2, 3), robot_move_spread=0.0
        )
        ev = events(steps)
        t_cmd = next(e[0] for e in ev if e[1] == "command")
        t_reach = next(e[0] for e in ev if e[1] == "reach_start")
        assert (t_reach < t_cmd + 2.5) == early
        assert sorted(inserted_blocks(steps)) == [1, 2, 3]


def test_left_handed_worker_is_the_mirror_image() -> None:
    """A left-handed worker in the mirrored scene = the right-handed one mirrored, l <-> r."""
    right = SimulatedWorker(WorkerParams(handedness="right"))
    left = SimulatedWorker(WorkerParams(handedness="left"))
    a = right.reset(np.random.default_rng(9))
    b = left.reset(np.random.default_rng(9))
    swap = [0, 1, 5, 6, 7, 2, 3, 4, 8]  # r_* <-> l_*

    def mirrored(k: np.ndarray) -> np.ndarray:
        m = k[swap].copy()
        m[:, 1] *= -1.0
        return m

    np.testing.assert_allclose(b.keypoints, mirrored(a.keypoints), atol=1e-12)
    for i in range(1, 420):
        ready = i * DT > 4.0
        v = static_view(i * DT, 1 if ready else None, ready)
        a = right.step(v, DT)
        b = left.step(mirror_view(v), DT)
        np.testing.assert_allclose(b.keypoints, mirrored(a.keypoints), atol=1e-9)
        assert a.events == b.events and a.intention == b.intention


def test_conservative_upright_worker_keeps_avoided_parts_outside_d_min() -> None:
    """Inserting upright, head/torso/upper arms/free arm stay > d_min = 0.35 m from the robot;
    leaning in (posture "proactive") brings the head and torso inside d_min."""
    bot = IdealRobot()
    bot.command(-10.0, 1)
    robot = bot.view(0.0, LAYOUT, frozenset(), np.array([1.5, 0.0, 0.5])).robot_capsules
    for stature in (1.55, 1.75, 1.95):
        body = BodyModel(scale=stature / 1.75)
        for posture in ("conservative", "proactive"):
            params = WorkerParams(stature=stature, posture=posture)  # type: ignore[arg-type]
            spec = SafetySpec.default(params.handedness)
            steps = standalone_rollout(
                SimulatedWorker(params), LAYOUT, np.random.default_rng(1), blocks=(1, 2, 3)
            )
            d_min: dict[str, float] = {}
            for s in steps:
                if s.phase != "insert":
                    continue
                caps = body.capsules(s.keypoints)
                dist = capsule_distance(caps, robot).dist.min(axis=1)
                for n, d in zip(caps.names or (), dist, strict=True):
                    d_min[n] = min(d_min.get(n, np.inf), float(d))
            avoided = spec.avoided_parts
            if posture == "conservative":
                assert all(d_min[p] > spec.d_min(p) for p in avoided), (stature, d_min)
            else:
                assert min(d_min["head"], d_min["torso"]) < spec.d_min("head"), (stature, d_min)


def test_pulls_back_when_the_container_moves_during_insertion() -> None:
    """If the container stops being ready mid-insertion, no insert happens until it is ready
    again; meanwhile the worker waits away from the hole, then inserts."""
    w = SimulatedWorker(WorkerParams(block_order="habit", surface_order=(1, 2, 3, 4)))
    w.reset(np.random.default_rng(0))
    k = keypoint_index("r_wrist")
    t_unready: float | None = None
    log = []
    for i in range(1, 900):
        t = i * DT
        ready = t_unready is None or not (t_unready <= t < t_unready + 3.0)
        st = w.step(static_view(t, 1, ready), DT)
        if t_unready is None and st.phase == "insert":
            t_unready = t + DT  # the robot starts moving right after the push begins
        log.append((t, ready, st))
    assert t_unready is not None
    inserts = [e.t for _, _, s in log for e in s.events if e.kind == "insert"]
    assert inserts and inserts[0] >= t_unready + 3.0
    hole = static_view(0.0, 1, True).hole_positions[0]
    waiting = [s for t, r, s in log if not r and t > t_unready + 2.5]
    assert all(s.phase == "wait" and s.held_block == 1 for s in waiting)
    assert min(np.linalg.norm(s.keypoints[k] - hole) for s in waiting) > 0.3


def test_a_brief_jiggle_does_not_interrupt_the_insertion() -> None:
    """Unsettled for 1 s mid-insertion (container in place): the worker keeps inserting."""
    w = SimulatedWorker(WorkerParams(block_order="habit", surface_order=(1, 2, 3, 4)))
    w.reset(np.random.default_rng(0))
    t_jiggle: float | None = None
    phases_after = []
    inserts = []
    for i in range(1, 600):
        t = i * DT
        settled = t_jiggle is None or not (t_jiggle <= t < t_jiggle + 1.0)
        st = w.step(static_view(t, 1, settled), DT)
        if t_jiggle is None and st.phase == "insert":
            t_jiggle = t + 0.1
        if t_jiggle is not None and t >= t_jiggle and not inserts:
            phases_after.append(st.phase)
        inserts += [e.t for e in st.events if e.kind == "insert"]
    assert t_jiggle is not None and inserts
    assert "wait" not in phases_after


@pytest.mark.parametrize(("stature", "table"), [(2.00, 0.75), (1.95, 0.80), (1.50, 1.05)])
def test_baseline_worker_stays_upright_while_commanding_the_robot(
    stature: float, table: float
) -> None:
    """Hands to rest while commanding and waiting for the robot: the trunk does not bend over.

    A 2.00 m worker at a 0.75 m table cannot rest the hands on the table top upright; bending
    for it put the head ~0.35 m lower and ~0.45 m forward, into the presentation region, and the
    robot found no goal with clearance (sizes study, baseline). Between surfaces the head stays
    as high as at the start (upright, hands hanging), for every body size."""
    w = SimulatedWorker(WorkerParams(stature=stature, table_height=table), "baseline")
    steps = standalone_rollout(
        w, LAYOUT, np.random.default_rng(3), blocks=(1, 2, 3, 4, 5, 6), robot_move_spread=0.0
    )
    assert len(inserted_blocks(steps)) == 6
    nose = keypoint_index("nose")
    start = steps[0].keypoints[nose]
    between = [s for s in steps if s.phase in ("command", "wait") and s.held_block is None]
    assert len(between) > 30  # the second surface is commanded and waited for
    low = min(float(s.keypoints[nose][2]) for s in between)
    assert low > start[2] - 0.05  # [m] not bent over the table

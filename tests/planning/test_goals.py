"""Goal solver: the presented surface faces the worker, clearance, caching, back-off, home."""

from __future__ import annotations

import numpy as np
import pytest

from proact.container import ContainerModel
from proact.container import robot_with_container as container_robot
from proact.environment import DEFAULT_ENVIRONMENT, environment_clearance, robot_environment
from proact.human.body import BodyModel
from proact.human.estimate import HumanEstimate
from proact.human.motion import BodyDims
from proact.planning.demo import leaning_worker_keypoints, upright_worker_keypoints
from proact.planning.goals import GoalConfig, GoalSolver, WorkerAnchor


@pytest.fixture(scope="module")
def robot():
    return container_robot()


# The placement geometry alone: these tests check where the presentation goes in front of the
# worker as it stands; the head's predicted sweep, which moves it back for workers who bend
# into it, is tested in tests/planning/test_head_sweep.py.
_PLACE = GoalConfig(head_sweep=False)


def _human(kp):
    return HumanEstimate.exact(BodyModel().capsules(kp))


def test_each_surface_faces_the_worker_outside_d_min(robot):
    """For surfaces 1..4 the IK goal puts the container where asked, with surface j facing
    the worker's chest, and keeps every avoided part of an upright worker beyond d_min."""
    solver = GoalSolver(robot, config=_PLACE)
    human = _human(upright_worker_keypoints())
    cont = ContainerModel()
    chest = human.capsules.a[human.capsules.index("torso")]
    q = solver.home().q
    for j in range(1, 5):
        goal = solver.display_surface(j, q, human)
        assert goal.success, goal.reason
        T_wc = robot.link_pose(goal.q, "end_effector_link") @ cont.T_ee_container
        np.testing.assert_allclose(T_wc, goal.T_world_container, atol=1e-4)
        viewer = np.array([chest[0], chest[1], T_wc[2, 3]])  # the chest, seen horizontally
        assert cont.facing_surface(T_wc, viewer, max_angle=0.05) == j
        n_world = T_wc[:3, :3] @ cont.surface_normal(j)
        assert abs(n_world[2]) < 1e-4  # horizontal
        assert goal.clearance >= solver.config.clearance_margin
        assert goal.T_world_container[0, 3] == pytest.approx(1.32 - solver.config.distance)
        q = goal.q


def test_goal_prefers_the_solution_near_the_current_q(robot):
    """Changing surface 1 -> 2 turns mostly the last wrist joint (continuous)."""
    solver = GoalSolver(robot)
    human = _human(upright_worker_keypoints())
    g1 = solver.display_surface(1, solver.home().q, human)
    g2 = solver.display_surface(2, g1.q, human)
    d = robot.wrap(g2.q - g1.q)
    assert abs(abs(d[6]) - np.pi / 2) < 0.3
    assert np.max(np.abs(d[:6])) < 0.3


def test_goals_are_cached_per_worker_position(robot):
    """The same stance (within a bin) returns the cached configuration; another stance does not."""
    solver = GoalSolver(robot)
    q0 = solver.home().q
    a = solver.display_surface(1, q0, _human(upright_worker_keypoints()))
    b = solver.display_surface(1, q0 + 0.05, _human(upright_worker_keypoints(hip_x=1.31)))
    assert b.reason == "cached"
    np.testing.assert_array_equal(a.q, b.q)
    c = solver.display_surface(1, q0, _human(upright_worker_keypoints(hip_x=1.45)))
    assert c.reason != "cached"


def test_leaning_worker_moves_the_container_back(robot):
    """When the default pose would be inside d_min of a leaning worker, the goal backs off."""
    solver = GoalSolver(robot)
    human = _human(leaning_worker_keypoints(0.55))
    goal = solver.display_surface(1, solver.home().q, human)
    assert goal.success and "back toward the robot" in goal.reason
    assert goal.clearance >= solver.config.clearance_margin
    assert goal.T_world_container[0, 3] < 1.32 - solver.config.distance


def test_no_estimate_uses_the_nominal_worker(robot):
    solver = GoalSolver(robot, config=_PLACE)
    anchor = WorkerAnchor.from_estimate(None, solver.config)
    assert anchor.nominal
    goal = solver.display_surface(3, solver.home().q, None)
    assert goal.success and goal.clearance == np.inf
    np.testing.assert_allclose(goal.T_world_container[:3, 3], [0.60, 0.0, 0.35], atol=1e-9)


def test_home_and_bad_surface(robot):
    solver = GoalSolver(robot, config=GoalConfig(home_center=(0.3, 0.1, 0.3)))
    home = solver.home()
    assert home.success and home.kind == "home"
    np.testing.assert_allclose(home.T_world_container[:3, 3], [0.3, 0.1, 0.3])
    with pytest.raises(ValueError, match="surface"):
        solver.display_surface(5, home.q)


def test_presentation_keeps_the_simulated_upright_worker_outside_d_min(robot):
    """With the simulated worker of proact.human.worker standing at rest, every presented
    surface keeps robot and container beyond d_min of the avoided parts (the safety
    controller stays idle for an upright worker)."""
    from proact.human.worker import SimulatedWorker

    kp = SimulatedWorker().reset(np.random.default_rng(0)).keypoints
    human = _human(kp)
    solver = GoalSolver(robot, config=_PLACE)
    q = solver.home().q
    for j in range(1, 5):
        goal = solver.display_surface(j, q, human)
        assert goal.success and "back" not in goal.reason, goal.reason
        assert goal.clearance > 0.05
        q = goal.q


def test_stance_tracker_ignores_reaches_and_keeps_the_station_laterally() -> None:
    """The median stance follows where the worker stands, not a reach's lean or a side step."""
    from proact.planning import GoalConfig, StanceTracker

    cfg = GoalConfig()
    tracker = StanceTracker(cfg, window=10.0, period=0.2)
    assert tracker.anchor() is None
    body = BodyModel()
    rng = np.random.default_rng(0)
    for k in range(50):
        kp = upright_worker_keypoints(hip_x=1.6)
        if k % 3 == 0:  # a third of the samples lean 0.25 m forward and sideways
            kp = kp + np.array([-0.25, -0.2, 0.0])
        kp = kp + rng.normal(0.0, 0.005, kp.shape)
        tracker.update(0.2 * k, HumanEstimate.exact(body.capsules(kp)))
    anchor = tracker.anchor()
    assert anchor is not None and not anchor.nominal
    assert abs(anchor.hip[0] - 1.6) < 0.02
    assert anchor.hip[1] == cfg.nominal_hip[1]
    lateral = StanceTracker(cfg, track_lateral=True)
    for k in range(20):
        kp = upright_worker_keypoints(hip_x=1.6, hip_y=0.3)
        lateral.update(0.2 * k, HumanEstimate.exact(body.capsules(kp)))
    got = lateral.anchor()
    assert got is not None and abs(got.hip[1] - 0.3) < 1e-9


def test_min_backoff_presents_farther_and_is_not_served_from_a_nearer_cache(robot):
    """min_backoff moves the presentation back toward the robot by at least that much; a
    cached nearer pose of the same stance is not returned for it, a farther one is."""
    solver = GoalSolver(robot, config=_PLACE)
    human = _human(upright_worker_keypoints())
    q0 = solver.home().q
    near = solver.display_surface(1, q0, human)
    step = solver.config.backoff_step
    far = solver.display_surface(1, q0, human, min_backoff=step)
    assert far.success and far.backoff >= step - 1e-12 and far.reason != "cached"
    shift = near.T_world_container[:2, 3] - far.T_world_container[:2, 3]
    to_worker = np.array([1.0, 0.0])  # the worker stands on +x
    assert float(shift @ to_worker) == pytest.approx(far.backoff - near.backoff, abs=1e-9)
    again = solver.display_surface(1, q0, human, min_backoff=step)
    assert again.reason == "cached" and again.backoff == far.backoff
    capped = solver.display_surface(1, q0, human, min_backoff=10.0)
    assert capped.backoff <= solver.config.max_backoff + 1e-12


def _short_worker_keypoints() -> np.ndarray:
    """An upright worker of stature 1.55 m at the 0.95 m table: shoulders at 0.30 m above the
    table top (neck 0.29 H above a mid-hip 0.53 H - 0.95 m high, `BodyDims.from_stature`)."""
    dims = BodyDims.from_stature(1.55, 0.95)
    kp = upright_worker_keypoints()
    shoulder_z = dims.hip_height + dims.trunk - 0.02
    kp[:, 2] += shoulder_z - kp[2, 2]
    return kp


def test_short_worker_gets_the_container_above_the_table(robot):
    """A 1.55 m worker: presented 0.12 m below the shoulders, the container's capsule would
    reach below the table top (without the table model it does); with it, every surface's goal
    keeps the container and every link but the base and shoulder >= clearance above the top,
    still facing the worker at the same horizontal place."""
    human = _human(_short_worker_keypoints())
    env = DEFAULT_ENVIRONMENT
    blind = GoalSolver(robot, environment=None)
    g0 = blind.display_surface(1, blind.home().q, human)
    assert g0.success
    assert robot_environment(robot, g0.q, env).dist.min() < 0.0  # below the table top
    solver = GoalSolver(robot)
    cont = ContainerModel()
    q = solver.home().q
    for j in range(1, 5):
        goal = solver.display_surface(j, q, human)
        assert goal.success, goal.reason
        assert environment_clearance(robot, goal.q, env) >= 0.0
        T_wc = robot.link_pose(goal.q, "end_effector_link") @ cont.T_ee_container
        np.testing.assert_allclose(T_wc[:2, 3], g0.T_world_container[:2, 3], atol=1e-4)
        assert T_wc[2, 3] > g0.T_world_container[2, 3] + 0.05
        q = goal.q


# ---------------------------------------------------------------- people of every size
def _sized_worker(**params):
    """The exact estimate of a simulated worker of the given `WorkerParams` at rest."""
    from proact.human.worker import SimulatedWorker, WorkerParams

    p = WorkerParams.model_validate(WorkerParams().model_dump() | params)
    step = SimulatedWorker(p).reset(np.random.default_rng(0))
    return _human(step.keypoints)


@pytest.mark.parametrize(("stature", "table"), [(2.00, 0.95), (1.95, 0.80), (2.00, 0.75)], ids=str)
def test_tall_worker_or_low_table_gets_every_surface_tool_up(robot, stature, table):
    """Tool-down the Gen3 cannot hold the container higher than ~0.5 m at the presentation
    distance; a tall worker (or a low table) wants it at 0.55-0.75 m. The solver then holds it
    tool-up at the asked place (no backoff), facing the worker; without the fallback no
    surface can be shown at all (what made these workers complete no block)."""
    human = _sized_worker(stature=stature, table_height=table)
    solver = GoalSolver(robot, config=_PLACE)
    anchor = WorkerAnchor.from_estimate(human, solver.config)
    q = solver.home().q
    cont = ContainerModel()
    for j in range(1, 5):
        goal = solver.display_surface(j, q, human)
        assert goal.success, goal.reason
        assert "tool-up" in goal.reason
        assert goal.backoff == 0.0
        T_wc = robot.link_pose(goal.q, "end_effector_link") @ cont.T_ee_container
        np.testing.assert_allclose(T_wc, goal.T_world_container, atol=1e-4)
        assert T_wc[2, 3] == pytest.approx(
            anchor.shoulder_height - solver.config.height_below_shoulder, abs=1e-6
        )
        assert T_wc[2, 2] == pytest.approx(1.0, abs=1e-6)  # container axis up: tool-up
        assert environment_clearance(robot, goal.q, DEFAULT_ENVIRONMENT) >= 0.0
        assert goal.clearance >= solver.config.clearance_margin
        q = goal.q
    strict = GoalSolver(robot, config=GoalConfig(axis_fallback=False, head_sweep=False))
    assert not strict.display_surface(1, solver.home().q, human).success


def test_average_worker_keeps_the_tool_down_presentation(robot):
    """The fallback never replaces a tool-down solution: the nominal worker's goals are the
    same with and without it."""
    human = _human(upright_worker_keypoints())
    a, b = GoalSolver(robot), GoalSolver(robot, config=GoalConfig(axis_fallback=False))
    for j in range(1, 5):
        ga, gb = a.display_surface(j, a.home().q, human), b.display_surface(j, b.home().q, human)
        assert ga.success and "tool-up" not in ga.reason
        np.testing.assert_array_equal(ga.q, gb.q)


@pytest.mark.parametrize(("stature", "table"), [(1.55, 1.05), (1.50, 1.05), (1.60, 0.95)])
def test_short_worker_gets_the_container_above_the_table_rows_of_the_filter(robot, stature, table):
    """A short worker at a high table wants the container below the table-clearance floor;
    it is then held with its lowest point exactly `table_gap` above the table top (closed
    form: centre z = gap + half axis + radius), beyond the SSA table rows' activation
    (D < 0.1 m), so the held presentation does not make the filter fight the table."""
    from proact.control.ssa import SSAConfig

    human = _sized_worker(stature=stature, table_height=table)
    solver = GoalSolver(robot)
    cfg = solver.config
    anchor = WorkerAnchor.from_estimate(human, cfg)
    assert anchor.shoulder_height - cfg.height_below_shoulder < solver._min_center_z  # clamped
    env = robot_environment(
        robot, solver.display_surface(1, solver.home().q, human).q, DEFAULT_ENVIRONMENT
    )
    names = [robot.capsule_names[i] for i in env.capsules]
    d_container = float(env.dist[names.index("container")])
    assert d_container == pytest.approx(cfg.table_gap, abs=2e-4)
    activation = float(np.sqrt(SSAConfig().environment_margin))  # [m] D of a table row at rest
    assert float(np.min(env.dist)) > activation
    cap = ContainerModel().capsule_spec()
    half = max(
        abs(cap.a[2] - ContainerModel().mount_offset), abs(cap.b[2] - ContainerModel().mount_offset)
    )
    assert solver._min_center_z == pytest.approx(cfg.table_gap + half + cap.radius)

"""The speed margin of the safety index (`PartRule.margin_time`, `separation.speed_margin`):
d_min grows with the part's estimated speed toward the arm; closed-form checks on SSA's build."""

from __future__ import annotations

import numpy as np
import pytest

from proact.control import SSA, RobotState, SSAConfig
from proact.control.base import human_columns
from proact.control.safety_index import evaluate_pairs
from proact.errors import ConfigError
from proact.human.body import PARTS
from proact.human.estimate import HumanEstimate
from proact.human.safety_spec import SafetySpec
from tests.control.scenes import Q_HOME, container_robot, estimate, worker_keypoints

ROBOT = container_robot()
SPEC = SafetySpec.default()
CFG = SSAConfig(environment=None, activation_margin=1.0)


def _build(spec: SafetySpec, v: float) -> tuple[object, object, object]:
    state = RobotState(Q_HOME, np.zeros(ROBOT.dof))
    human = estimate(worker_keypoints(1.02), np.array([v, 0.0, 0.0]))
    prob = SSA(ROBOT, spec, CFG).build(state, human, 0.03)
    pairs = evaluate_pairs(ROBOT, state.q, state.dq, human.capsules, human.vel_a, human.vel_b)
    return prob, pairs, human


@pytest.mark.parametrize("v", [-0.8, -0.2, 0.0, 0.5])
def test_phi_gains_the_margin_of_the_parts_own_approach_speed(v: float) -> None:
    """phi = (d + m)^2 - D^2 - lambda Ddot with m = tau max(v_n - v_0, 0), v_n the head's
    velocity along the pair's normal toward the arm (the worker translating at v along x, the
    robot toward -x: v < 0 approaches); the torso, without a margin, keeps the plain index."""
    tau, v0, d = 0.3, 0.3, 0.35
    spec = SPEC.with_changes({"rules": {"head": {"margin_time": tau, "margin_deadband": v0}}})
    prob, pairs, human = _build(spec, v)
    plain, _, _ = _build(SPEC, v)
    names = human.capsules.names or ()
    avoided = list(SPEC.avoided_parts)
    jh, col = names.index("head"), avoided.index("head")
    v_n = np.array([v, 0.0, 0.0]) @ pairs.normal[:, jh].T  # (n,) toward each robot capsule
    m = tau * np.maximum(v_n - v0, 0.0)
    want = plain.phi[:, col] + (2 * d + m) * m
    np.testing.assert_allclose(prob.phi[:, col], want, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(
        prob.phi[:, col], (d + m) ** 2 - pairs.D[:, jh] ** 2 - CFG.lam * pairs.Ddot[:, jh],
        rtol=1e-12, atol=1e-14,
    )  # fmt: skip
    ct = avoided.index("torso")
    np.testing.assert_array_equal(prob.phi[:, ct], plain.phi[:, ct])
    if v < -v0:
        assert (m > 0).any()  # the approaching case does test a margin
    else:
        np.testing.assert_array_equal(prob.phi, plain.phi)


def test_rows_demand_more_where_the_margin_raises_phi() -> None:
    """The rows' gradients are SSA's (the margin is a given, like the part's velocity): each
    row's G is the plain row's, its h lower by (2 d + m) m / tau_rec (phi >= 0 rows)."""
    spec = SPEC.with_changes({"rules": {"head": {"margin_time": 0.3, "margin_deadband": 0.0}}})
    prob, _, human = _build(spec, -0.8)
    plain, _, _ = _build(SPEC, -0.8)
    jh = (human.capsules.names or ()).index("head")
    mine = {tuple(r): k for k, r in enumerate(prob.rows) if prob.kind[k] == 0 and r[1] == jh}
    theirs = {tuple(r): k for k, r in enumerate(plain.rows) if plain.kind[k] == 0 and r[1] == jh}
    assert mine and set(theirs) <= set(mine)
    for key, k in theirs.items():
        np.testing.assert_allclose(prob.G[mine[key]], plain.G[k], atol=1e-14)
        assert prob.h[mine[key]] <= plain.h[k] + 1e-12


def test_columns_carry_the_margin_and_unknown_parts_take_the_largest() -> None:
    """`human_columns`: each avoided part's margin time and deadband (0 where none); a
    capsule the spec does not know (a second person's, a ghost's) has none."""
    spec = SPEC.with_changes(
        {"rules": {"head": {"margin_time": 0.2, "margin_deadband": 0.3},
                   "l_hand": {"margin_time": 0.45, "margin_deadband": 0.25}}}
    )  # fmt: skip
    names = (*PARTS, "head#1", "l_hand#1", "r_hand#1")
    cols = human_columns(spec, names, len(names))
    got = {
        names[i]: (t, b)
        for i, t, b in zip(cols.avoid, cols.margin_time, cols.margin_deadband, strict=True)
    }
    assert got["head"] == (0.2, 0.3) and got["l_hand"] == (0.45, 0.25)
    assert got["torso"] == (0.0, 0.0) and got["head#1"] == (0.0, 0.0)
    assert got["l_hand#1"] == got["r_hand#1"] == (0.0, 0.0)
    off = human_columns(SPEC, names, len(names))
    assert not off.margin_time.any()


def test_margin_only_on_avoided_parts() -> None:
    """An allowed part (the working hand) has no index, so no margin: ConfigError naming it."""
    with pytest.raises(ConfigError, match="margin_time"):
        SPEC.with_changes({"rules": {"r_hand": {"margin_time": 0.2}}})
    with pytest.raises(ConfigError, match="margin_time"):
        SPEC.with_changes({"rules": {"head": {"margin_time": 1.5}}})


def _approach(v: float, tau: float | None) -> float:
    """The smallest true distance [m] to the avoided parts while the (exactly seen) worker
    walks head-first at `v` [m/s] from 1.6 m toward the still Gen3 and stops where, at rest,
    the arm would be inside d_min (neck at x = 0.85 m); the arm's PD holds its start pose,
    SSA (lambda 0.05 s, 33 Hz) filters, with the speed margin `tau` [s] (deadband 0.3 m/s)
    on every avoided part or none."""
    from tests.control.scenes import avoided_distance, simulate

    avoided = SPEC.avoided_parts
    spec = SPEC
    if tau is not None:
        spec = SPEC.with_changes(
            {"rules": {p: {"margin_time": tau, "margin_deadband": 0.3} for p in avoided}}
        )

    def human_at(t: float) -> tuple[np.ndarray, np.ndarray]:
        x = max(1.6 - v * t, 0.85)
        return worker_keypoints(x), np.array([-v if x > 0.85 else 0.0, 0.0, 0.0])

    trace = simulate(
        SSA(ROBOT, spec, SSAConfig(lam=0.05)),
        Q_HOME.copy(),
        human_at,
        lambda s: -20.0 * (s.q - Q_HOME) - 9.0 * s.dq,
        dt=0.03,
        steps=100,
        true_distance=lambda q, kp: avoided_distance(ROBOT, avoided, q, kp),
    )
    return float(trace.true_min_distance.min())


def test_margin_time_keeps_d_min_minus_2_cm_on_the_gen3_closed_loop() -> None:
    """On the Gen3 (its own joint limits, not the 1-D model): a worker coming head-first at
    the body envelope, 1.0 m/s, at the still arm. With the shipped lambda alone SSA lets the
    body to ~0.27 m; with `margin_time(0.35, 1.0, 0.03, 2.5, 0.05, 0.3, slack=0.02)`
    (0.233 s) on every avoided part it keeps >= d_min - 2 cm (measured 0.350 m)."""
    from proact.control.separation import margin_time

    tau = margin_time(0.35, 1.0, 0.03, 2.5, 0.05, 0.3, slack=0.02)
    assert _approach(1.0, None) < 0.3
    assert _approach(1.0, tau) >= 0.33


_DIR = np.array([-0.8, -0.3, 0.5]) / np.linalg.norm([-0.8, -0.3, 0.5])  # toward the container


def _free_hand_at_the_arm(v: float, margin: bool) -> float:
    """The smallest true distance [m] to the avoided parts while the worker (neck at x =
    1.3 m, exactly seen) stands still and throws the free (left) forearm and hand 0.7 m at
    `v` [m/s] toward the container the still Gen3 holds (the touching worker of `proact study
    safety`), under SSA (lambda 0.05 s, 33 Hz) with the shipped free-hand speed margin
    (`SafetyConfig.part_margin_time`, `margin_deadband`) or without."""
    from proact.human.body import keypoint_index
    from proact.sim.scenario import SafetyConfig
    from tests.control.scenes import BODY, avoided_distance, simulate

    el, wr = keypoint_index("l_elbow"), keypoint_index("l_wrist")
    shipped = SafetyConfig()
    spec = SPEC
    if margin:
        rules = {p: {"margin_time": t, "margin_deadband": shipped.margin_deadband}
                 for p, t in shipped.part_margin_time.items()}  # fmt: skip
        spec = SPEC.with_changes({"rules": rules})

    def human_at(t: float) -> tuple[np.ndarray, np.ndarray]:
        kp = worker_keypoints(1.3)
        s = min(v * t, 0.7)
        kp[[el, wr]] += s * _DIR
        return kp, (v * _DIR if s < 0.7 else np.zeros(3))

    def perceive(t: float, kp: np.ndarray, vel: np.ndarray) -> HumanEstimate:
        caps = BODY.capsules(kp)
        names = caps.names or ()
        va = np.zeros((len(caps), 3))
        va[[names.index("l_forearm"), names.index("l_hand")]] = vel
        n = len(caps)
        return HumanEstimate(caps, va, va.copy(), np.zeros(n), np.zeros(n), True, t, 0.0)

    trace = simulate(
        SSA(ROBOT, spec, SSAConfig(lam=0.05)),
        Q_HOME.copy(),
        human_at,
        lambda s: -20.0 * (s.q - Q_HOME) - 9.0 * s.dq,
        dt=0.03,
        steps=80,
        perceive=perceive,
        true_distance=lambda q, kp: avoided_distance(ROBOT, SPEC.avoided_parts, q, kp),
    )
    return float(trace.true_min_distance.min())


@pytest.mark.parametrize("v", [1.5, 2.0])
def test_the_shipped_free_hand_margin_keeps_d_min_minus_2_cm_at_the_arm(v: float) -> None:
    """The free hand thrown at the still arm at 1.5 and 2.0 m/s (the hand envelope): the
    shipped margin keeps the true distance >= d_min - 2 cm (measured 0.350 m both); the
    plain index lets it to 0.321 / 0.261 m."""
    assert _free_hand_at_the_arm(v, margin=False) < 0.33
    assert _free_hand_at_the_arm(v, margin=True) >= 0.33

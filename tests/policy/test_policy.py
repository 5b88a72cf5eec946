"""The collaboration policy: the paper's f0/f1 table, alerts, hysteresis and anticipation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.config import load_config
from proact.container import surface_of_block
from proact.errors import ConfigError
from proact.human.scene import OTHER
from proact.policy import (
    KEEP,
    Alert,
    CollaborationPolicy,
    DisplaySurface,
    HabitModel,
    Keep,
    PolicyConfig,
    group_order,
)
from proact.task import TaskState, container_task, engine_task


def paper_f(h: int, inserted: frozenset[int]) -> str:
    """The paper's f0/f1 written out for the container (independent of the task graph).

    Returns "keep", "alert" or "DS_j". A surface is in progress when 1 or 2 of its blocks are in.
    Reaching an inserted block breaks the rules (our extension; the paper's table keeps).
    """
    partial = [j for j in range(1, 5) if 0 < sum(surface_of_block(b) == j for b in inserted) < 3]
    if h == OTHER:
        return "keep"
    if h in inserted:
        return "alert"
    if partial:  # f0
        return "keep" if surface_of_block(h) == partial[0] else "alert"
    return f"DS_{surface_of_block(h)}"  # f1


def _name(goal: object) -> str:
    if isinstance(goal, Keep):
        return "keep"
    if isinstance(goal, Alert):
        return "alert"
    assert isinstance(goal, DisplaySurface)
    return f"DS_{goal.surface}"


def _blocks(s: TaskState) -> frozenset[int]:
    return frozenset(int(o[1:]) for o in s.done)


def test_policy_table_of_the_paper_in_every_state() -> None:
    """f(H, S) equals the paper's f0/f1 for all 208 states and all 13 intention classes."""
    g = container_task()
    pol = CollaborationPolicy(g)
    for s in g.states:
        for h in range(13):
            assert _name(pol.f(h, s)) == paper_f(h, _blocks(s)), (s, h)
        assert pol.level(s) == ("f0" if g.group_in_progress(s) else "f1")


def test_policy_table_spot_checks() -> None:
    """Start: R_5 -> DS_2; mid surface 2: R_6 keeps, R_1 alerts; surface 2 done: R_12 -> DS_4."""
    g = container_task()
    pol = CollaborationPolicy(g)
    assert pol.f(5, g.initial) == DisplaySurface(2)
    mid = g.run([4, 5])[-1]
    assert pol.f(6, mid) is KEEP and pol.f(OTHER, mid) is KEEP
    done2 = g.run([4, 5, 6])[-1]
    assert pol.f(12, done2) == DisplaySurface(4) and pol.f(OTHER, done2) is KEEP
    assert pol.f(99, mid) is KEEP  # a class the plan does not name


def test_wrong_surface_reach_alerts_with_the_reason() -> None:
    """Mid surface 1, reaching block 7 (surface 3) is an Alert naming both surfaces."""
    g = container_task()
    pol = CollaborationPolicy(g)
    goal = pol.f(7, g.run([1])[-1])
    assert isinstance(goal, Alert) and goal.operation == "b7"
    assert "surface1" in goal.reason and "surface3" in goal.reason and "b2, b3 left" in goal.reason


def _run(pol: CollaborationPolicy, frames: list[tuple[int, float]], state: object) -> list:
    return [pol.step(h, p, state) for h, p in frames]  # type: ignore[arg-type]


def test_one_noisy_frame_does_not_change_the_goal() -> None:
    """A single confident frame toward surface 3 amid 'other' keeps the target (k = 3)."""
    g = container_task()
    pol = CollaborationPolicy(g, PolicyConfig(threshold=0.5, k=3))
    pol.reset(target=DisplaySurface(1))
    frames = [(OTHER, 0.9)] * 5 + [(7, 0.99)] + [(OTHER, 0.9)] * 5
    out = _run(pol, frames, g.initial)
    assert all(d.target == DisplaySurface(1) and not d.changed for d in out)
    # The same stream with k = 1 does move the robot: the test can fail.
    pol1 = CollaborationPolicy(g, PolicyConfig(threshold=0.5, k=1))
    pol1.reset(target=DisplaySurface(1))
    assert any(d.changed for d in _run(pol1, frames, g.initial))


def test_goal_changes_on_the_kth_agreeing_frame() -> None:
    """k consecutive confident frames toward block 4 switch to DS_2 exactly on frame k."""
    g = container_task()
    pol = CollaborationPolicy(g, PolicyConfig(threshold=0.6, k=4))
    out = _run(pol, [(4, 0.8)] * 6, g.initial)
    assert [d.changed for d in out] == [False, False, False, True, False, False]
    assert out[3].goal == DisplaySurface(2) and out[5].goal is KEEP
    assert out[5].target == DisplaySurface(2) and out[3].streak == 4


def test_low_probability_frames_do_not_count() -> None:
    """Frames below the threshold count as 'keep' and break a streak."""
    g = container_task()
    pol = CollaborationPolicy(g, PolicyConfig(threshold=0.7, k=2))
    out = _run(pol, [(4, 0.9), (4, 0.5), (4, 0.9), (4, 0.65), (4, float("nan"))], g.initial)
    assert not any(d.changed for d in out) and pol.target is None
    assert _run(pol, [(4, 0.9), (5, 0.95)], g.initial)[-1].target == DisplaySurface(2)


def test_alert_needs_k_frames_and_clears_after_k_ok_frames() -> None:
    """Alerts are filtered like goals: on after k wrong reaches, off after k other frames."""
    g = container_task()
    mid = g.run([1])[-1]
    pol = CollaborationPolicy(g, PolicyConfig(threshold=0.5, k=2))
    pol.reset(target=DisplaySurface(1))
    out = _run(pol, [(7, 0.9), (8, 0.9), (8, 0.9), (OTHER, 0.9), (2, 0.9)], mid)
    assert [d.alert is not None for d in out] == [False, True, True, True, False]
    assert isinstance(out[1].goal, Alert) and all(d.target == DisplaySurface(1) for d in out)


def test_step_proba_takes_the_argmax() -> None:
    """A probability vector gives H = argmax, p = max."""
    g = container_task()
    pol = CollaborationPolicy(g, PolicyConfig(threshold=0.5, k=1, aggregate="class"))
    proba = np.full(13, 0.02)
    proba[10] = 0.76
    assert pol.step_proba(proba, g.initial).target == DisplaySurface(4)


def test_anticipates_the_last_surface_from_the_task_state_alone() -> None:
    """With three surfaces done the robot shows the last one before any reach; not if disabled."""
    g = container_task()
    s = g.run([1, 2, 3, 4, 5, 6, 10, 11, 12])[-1]
    pol = CollaborationPolicy(g, PolicyConfig(anticipate=True, anticipation_threshold=0.9))
    pol.reset(target=DisplaySurface(4))
    d = pol.step(OTHER, 0.9, s)
    assert d.changed and d.anticipated and d.target == DisplaySurface(3)
    off = CollaborationPolicy(g, PolicyConfig(anticipate=False))
    off.reset(target=DisplaySurface(4))
    assert off.step(OTHER, 0.9, s).target == DisplaySurface(4)
    # Mid-surface there is nothing to anticipate.
    assert pol.predict_next_group(g.run([7])[-1]) is None


def test_anticipates_from_the_workers_habit_only_above_the_threshold() -> None:
    """After 3 trials in the order 2, 1, 4, 3 the first surface (2) is predicted at
    (3 + 0.5) / (3 + 4 * 0.5) = 0.7; with threshold 0.7 the robot pre-positions, 0.75 not."""
    g = container_task()
    order = [4, 5, 6, 2, 1, 3, 11, 10, 12, 9, 8, 7]
    habits = HabitModel(prior=0.5)
    pol = CollaborationPolicy(
        g, PolicyConfig(anticipate=True, anticipation_threshold=0.7), habits=habits
    )
    for _ in range(3):
        pol.end_trial(order)
    assert group_order(g, order) == ["surface2", "surface1", "surface4", "surface3"]
    guess = pol.predict_next_group(g.initial)
    assert guess is not None and guess[0] == "surface2" and guess[1] == pytest.approx(0.7)
    pol.reset()
    assert pol.step(OTHER, 0.9, g.initial).target == DisplaySurface(2)
    strict = CollaborationPolicy(
        g, PolicyConfig(anticipate=True, anticipation_threshold=0.75), habits=habits
    )
    assert strict.step(OTHER, 0.9, g.initial).target is None
    # After surface 2: next is surface 1 with the same confidence.
    s = g.run([4, 5, 6])[-1]
    guess2 = pol.predict_next_group(s)
    assert guess2 is not None and guess2[0] == "surface1"


def test_anticipation_does_not_override_a_confirmed_reach() -> None:
    """Once a reach toward surface 4 is confirmed, later 'other' frames (carrying) keep DS_4."""
    g = container_task()
    s = g.run([1, 2, 3, 4, 5, 6])[-1]  # surfaces 3 and 4 left: uniform 0.5 each
    habits = HabitModel(prior=0.0)
    habits.observe(["surface1", "surface2", "surface3", "surface4"])  # habit says 3 next
    pol = CollaborationPolicy(
        g, PolicyConfig(k=2, anticipate=True, anticipation_threshold=0.6), habits=habits
    )
    assert pol.step(OTHER, 0.9, s).target == DisplaySurface(3)  # anticipated
    out = _run(pol, [(10, 0.9), (10, 0.9)] + [(OTHER, 0.9)] * 10, s)
    assert out[1].changed and not out[1].anticipated
    assert all(d.target == DisplaySurface(4) for d in out[1:])


def test_habit_model_closed_form() -> None:
    """P(next = g | D) = (n + prior) / (N + prior * |open|); with one open group it is 1."""
    h = HabitModel(prior=1.0)
    h.observe(["a", "b", "c"])
    h.observe(["a", "c", "b"])
    assert h.probabilities([], ["a", "b", "c"]) == pytest.approx(
        {"a": 3 / 5, "b": 1 / 5, "c": 1 / 5}
    )
    assert h.probabilities(["a"], ["b", "c"]) == pytest.approx({"b": 0.5, "c": 0.5})
    assert h.probabilities(["a", "b"], ["c"]) == {"c": 1.0}
    assert HabitModel(prior=0.0).probabilities(["x"], ["p", "q"]) == {"p": 0.5, "q": 0.5}
    with pytest.raises(ConfigError):
        HabitModel(prior=-1.0)


def test_engine_policy_comes_from_its_yaml() -> None:
    """Engine: a screw before the cover alerts; the cover after the gasket shows 'top'."""
    g = engine_task()
    pol = CollaborationPolicy(g)
    screw = g.operation("screw2").intention
    cover = g.operation("cover").intention
    pump = g.operation("pump").intention
    assert screw is not None and cover is not None and pump is not None
    alert = pol.f(screw, g.initial)
    assert isinstance(alert, Alert) and "requires gasket, cover" in alert.reason
    assert pol.f(cover, g.run(["gasket"])[-1]) == DisplaySurface("top")
    assert pol.f(pump, g.initial) == DisplaySurface("front")


def test_policy_config_loads_from_yaml_and_rejects_typos(tmp_path: Path) -> None:
    """PolicyConfig is a Config: YAML with a typo is a ConfigError naming file and key."""
    good = tmp_path / "policy.yaml"
    good.write_text("threshold: 0.8\nk: 5\nanticipate: true\n", encoding="utf-8")
    cfg = load_config(good, PolicyConfig)
    assert cfg.k == 5 and cfg.anticipate
    bad = tmp_path / "bad.yaml"
    bad.write_text("treshold: 0.8\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad.yaml: key 'treshold': unknown key"):
        load_config(bad, PolicyConfig)
    with pytest.raises(ConfigError, match="key 'k'"):
        load_config(_write(tmp_path, "k: 0\n"), PolicyConfig)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "p.yaml"
    p.write_text(text, encoding="utf-8")
    return p


def test_prepositions_to_the_display_of_least_expected_turn() -> None:
    """Surface 3 done, 1, 2 and 4 open (uniform): the expected turn from DS_1 is
    (0 + pi/2 + pi/2) / 3, from DS_3 (staying) (pi + pi/2 + pi/2) / 3, so the robot turns to
    DS_1 before any reach. With 1 and 3 done and 2, 4 open every display ties: it stays. A
    confirmed reach still wins, and without a turn cost (or with preposition off) nothing moves."""
    from proact.container import container_turn_cost

    g = container_task()
    cfg = PolicyConfig(anticipate=True, preposition=True)
    pol = CollaborationPolicy(g, cfg, turn_cost=container_turn_cost)
    s = g.run([7, 8, 9])[-1]  # surface 3 done
    pol.reset(target=DisplaySurface(3))
    d = pol.step(OTHER, 0.9, s)
    assert d.changed and d.anticipated and d.target == DisplaySurface(1)
    assert pol.step(OTHER, 0.9, s).target == DisplaySurface(1)  # no oscillation
    tie = g.run([7, 8, 9, 1, 2, 3])[-1]  # surfaces 3 and 1 done: 2 and 4 at +-pi/2
    pol.reset(target=DisplaySurface(1))
    assert not pol.step(OTHER, 0.9, tie).changed
    out = _run(pol, [(4, 0.9), (4, 0.9)], tie)  # a reach to block 4 (surface 2) is confirmed
    assert out[-1].target == DisplaySurface(2) and not out[-1].anticipated
    for other in (
        CollaborationPolicy(g, cfg),
        CollaborationPolicy(g, PolicyConfig(anticipate=True), turn_cost=container_turn_cost),
    ):
        other.reset(target=DisplaySurface(3))
        assert other.step(OTHER, 0.9, s).target == DisplaySurface(3)
    # Mid-surface there is nothing to pre-position for.
    assert pol.preposition_display(g.run([7])[-1]) is None


def test_a_group_back_in_progress_is_shown_again_whatever_the_prediction() -> None:
    """The state goes back into surface 2 (blocks 4-6 in, shown surface 3, then 5 taken
    back: a false report of 5 that completed the surface was retracted): on that frame, with
    the prediction 'other', the target is surface 2 again (one surface at a time must be
    finished), once. A state that only moved forward into a group not shown (a fresh report
    starting surface 2 while surface 3 is shown) leaves the target alone, as f0 does."""
    g = container_task()
    pol = CollaborationPolicy(g, PolicyConfig(threshold=0.5, k=1))
    pol.reset(target=DisplaySurface(3))
    full = g.state([f"b{b}" for b in range(1, 7)])
    back = g.state([f"b{b}" for b in (1, 2, 3, 4, 6)])
    assert pol.step(OTHER, 0.9, full).goal is KEEP
    step = pol.step(OTHER, 0.9, back)
    assert step.changed and step.goal == DisplaySurface(2) and pol.target == DisplaySurface(2)
    assert not step.anticipated
    again = pol.step(OTHER, 0.9, back)
    assert not again.changed and again.goal is KEEP
    forward = CollaborationPolicy(g, PolicyConfig(threshold=0.5, k=1))
    forward.reset(target=DisplaySurface(3))
    assert forward.step(OTHER, 0.9, g.state(["b1", "b2", "b3"])).goal is KEEP
    assert forward.step(OTHER, 0.9, back).goal is KEEP and forward.target == DisplaySurface(3)

"""The turn's own threshold and k (`PolicyConfig.display_threshold`, `display_k`): a display
goal (a turn between surfaces) is adopted at its own bar; alerts and "keep" keep `threshold`
and `k`."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.human.scene import OTHER
from proact.policy import Alert, CollaborationPolicy, DisplaySurface, PolicyConfig
from proact.task import container_task
from tests.policy.probabilities import proba

SHIPPED_TURN = {"threshold": 0.7, "k": 2, "display_threshold": 0.6, "display_k": 1}


def test_a_turn_at_0_6_is_adopted_on_its_first_frame() -> None:
    """Between surfaces, DS_2's summed probability 0.65 (b4 0.4 + b5 0.25): the turn is
    adopted on the first frame; without the turn's own bar (0.7, k 2) never."""
    g = container_task()
    state = g.run([1, 2, 3])[-1]
    p = proba(b4=0.4, b5=0.25)
    quick = CollaborationPolicy(g, PolicyConfig(**SHIPPED_TURN))
    quick.reset(DisplaySurface(1))
    first = quick.step_proba(p, state)
    assert first.changed and first.target == DisplaySurface(2) and first.goal == DisplaySurface(2)
    plain = CollaborationPolicy(g, PolicyConfig(threshold=0.7, k=2))
    plain.reset(DisplaySurface(1))
    assert not any(plain.step_proba(p, state).changed for _ in range(4))


def test_below_the_turn_bar_nothing_turns() -> None:
    """DS_2 at 0.55 < 0.6: no turn, however many frames."""
    g = container_task()
    state = g.run([1, 2, 3])[-1]
    pol = CollaborationPolicy(g, PolicyConfig(**SHIPPED_TURN))
    pol.reset(DisplaySurface(1))
    assert not any(pol.step_proba(proba(b4=0.55), state).changed for _ in range(5))
    assert pol.target == DisplaySurface(1)


def test_alerts_keep_their_own_threshold_and_k() -> None:
    """Mid surface 1, a reach for b10 at 0.65 raises no alert (0.65 < 0.7); at 0.8 the alert
    comes on the second frame (k = 2), not on the first."""
    g = container_task()
    state = g.run([1])[-1]
    pol = CollaborationPolicy(g, PolicyConfig(**SHIPPED_TURN))
    assert all(pol.step_proba(proba(b10=0.65), state).alert is None for _ in range(4))
    out = [pol.step_proba(proba(b10=0.8), state) for _ in range(2)]
    assert out[0].alert is None and isinstance(out[1].alert, Alert)


def test_a_frame_below_the_bar_breaks_the_turn_streak() -> None:
    """display_k = 2: 0.65, 0.5, 0.65 is no turn (the middle frame is "keep"); a second
    0.65 in a row turns."""
    g = container_task()
    state = g.run([1, 2, 3])[-1]
    pol = CollaborationPolicy(
        g, PolicyConfig(threshold=0.7, k=2, display_threshold=0.6, display_k=2)
    )
    pol.reset(DisplaySurface(1))
    seq = [pol.step_proba(proba(b4=x), state).changed for x in (0.65, 0.5, 0.65, 0.65)]
    assert seq == [False, False, False, True]


@settings(max_examples=60, deadline=None)
@given(
    frames=st.lists(st.tuples(st.integers(0, 12), st.floats(0.0, 1.0)), min_size=1, max_size=30),
    done=st.integers(0, 11),
)
def test_unset_turn_bar_is_the_old_rule(frames: list[tuple[int, float]], done: int) -> None:
    """display_threshold = threshold and display_k = k decide exactly as the fields unset
    (frame by frame: target, alert, changed), on random scripted frames."""
    g = container_task()
    order = [1, 2, 3, 7, 8, 9, 4, 5, 6, 10, 11, 12]
    state = g.run(order[:done])[-1] if done else g.initial
    kw = {"threshold": 0.7, "k": 2, "anticipate": True, "preposition": True}
    a = CollaborationPolicy(g, PolicyConfig(**kw))
    b = CollaborationPolicy(g, PolicyConfig(**kw, display_threshold=0.7, display_k=2))
    for c, v in frames:
        p = np.zeros(13)
        p[c] = v
        p[OTHER] += 1.0 - v
        da, db = a.step_proba(p, state), b.step_proba(p, state)
        assert (da.target, da.alert, da.changed) == (db.target, db.alert, db.changed)


def test_default_dump_is_unchanged_and_a_set_bar_is_written() -> None:
    """Unset fields stay out of the dump (episode identity); set ones round-trip."""
    assert "display_threshold" not in PolicyConfig().model_dump()
    cfg = PolicyConfig(display_threshold=0.6, display_k=1)
    dump = cfg.model_dump()
    assert dump["display_threshold"] == 0.6 and dump["display_k"] == 1
    assert PolicyConfig().with_changes(dump) == cfg

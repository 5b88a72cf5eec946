"""The collaboration policy x_G = f(H, S): from predicted intention and task progress to a goal.

The paper's policy (Sec. III-B) for the container task has two levels, read off the task state:

- f0, a surface is in progress (started, unfinished): reaching a block of that surface keeps
  the current robot task (x_G = x_C); reaching any other block raises an Alert.
- f1, no surface in progress (the start, or a surface just finished): reaching block i shows
  its surface, DS_ceil(i/3); anything else keeps the current task.

Here the same rules are read from the task graph, so any plan works: "in progress" is a
one-at-a-time group started but unfinished, the goal of an operation is the `goal` given in the
plan's YAML (on the operation or its group), the intention class of an operation is its
`intention`, and an Alert is raised whenever the predicted operation breaks the plan's rules
in the current state (wrong surface mid-surface, precedence not met, already done). Class 0
(`proact.human.scene.OTHER`) and classes the plan does not name keep the current task.

On top of f (the raw goal of one frame), `CollaborationPolicy.step` adds hysteresis: a frame
counts only when the predicted class has probability >= `threshold`, and a goal is adopted only
after `k` consecutive frames agree, so one noisy frame does not send the robot across the
workspace. Which probability is compared with `threshold` (`PolicyConfig.aggregate`,
`CollaborationPolicy.step_proba`): "class", the paper's H = argmax over the intention classes
and its probability; or "goal" (the default), the probability of each *goal*, the sum over the
classes that f maps to it in this state (the three blocks of a surface all say DS_j in f1;
"keep" gathers class 0 and the blocks of the surface in progress), and the goal of the largest
sum. The robot acts on the goal, so the goal's probability is the one that says how likely a
turn is right: a reach the network still splits between two blocks of one surface already shows
that surface. An alert is not pooled: it names one wrong reach ("reaching for b7"), so each
alerting class keeps its own probability (pooled, the small probabilities spread over the other
surfaces' blocks raised 16 alerts in 8 tuning episodes, against 2 unpooled and 4 under
"class"). On a one-hot input (the oracle, the block in hand) the two rules are the same.

A turn has its own bar (`PolicyConfig.display_threshold`, `display_k`; unset: `threshold`,
`k`): a display goal, which only arises between surfaces, is adopted once its probability
reaches `display_threshold` on `display_k` consecutive frames, while alerts and "keep" keep
`threshold` and `k`. A wrong turn is undone by the next frames (the robot turns on and the
reach settles which surface it is), a false alert stops the robot; and the first part of a
reach is where the network is slowest (the hand still near the last hole), so the turn is the
decision that gains from acting one frame earlier. The scenario ships 0.6 on one frame (alerts
0.7, k = 2), chosen on tuning workers (README "What each part buys").

Anticipation (beyond the paper, off by default): when no group is in progress and no reach has
been confirmed yet in this state, the next group is predicted from the state (one group left)
or from the worker's habit (`HabitModel`, counts of group orders over earlier trials); above
`anticipation_threshold` the robot pre-positions for it before the reach starts.

The state can also go back: a false insertion report that had completed a group is taken
back (`proact.task.ProgressTracker.retract`). On the first frame after the state lost an
operation, if that left a group in progress that is not the target, the target becomes that
group's display again (one group at a time must be finished; f0 alone would keep the robot
where the false report sent it). A state that only moved forward never triggers this: a fresh
report starting a group that is not shown is left to f, as in the paper.

Across trials (`proact.memory.WorkerMemory`): the habit is counted from the orders the robot
observed in the worker's earlier trials, and the pre-positioning is timed with the learned
`slack` (per group, the worker's median time from the block seen leaving the table to its
insertion): between surfaces, with no group above the threshold, the robot turns to the display
that minimises the expected time the worker waits for it, E_g[max(0, turn(d, g) / turn_rate -
slack_g)], ties broken by the expected turn (the rule without timing). A slow worker leaves time
to turn after the reveal; a fast one needs the robot where the habit says. Without a memory
(trial 1, or none given) nothing of this applies: the policy acts as it always has.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, SerializerFunctionWrapHandler, model_serializer

from proact.config import Config
from proact.errors import ConfigError
from proact.memory import HabitModel, group_order
from proact.task.graph import StateRef, TaskGraph, TaskState

__all__ = [
    "KEEP",
    "Alert",
    "CollaborationPolicy",
    "DisplaySurface",
    "Goal",
    "HabitModel",
    "Keep",
    "PolicyConfig",
    "PolicyStep",
    "group_order",
]


@dataclass(frozen=True)
class DisplaySurface:
    """DS_j: turn the held object so that `surface` (1..4, or a named side) faces the worker."""

    surface: int | str

    def __str__(self) -> str:
        return f"DS_{self.surface}"


@dataclass(frozen=True)
class Alert:
    """The predicted action breaks the task rules; `reason` says how."""

    reason: str
    operation: str | None = None

    def __str__(self) -> str:
        return f"Alert({self.reason})"


@dataclass(frozen=True)
class Keep:
    """x_G = x_C: keep the current robot task."""

    def __str__(self) -> str:
        return "Keep"


KEEP = Keep()
Goal = DisplaySurface | Alert | Keep


def _key(goal: Goal) -> tuple[object, ...]:
    """Goals that agree for hysteresis: any two alerts agree (both say "stop, wrong")."""
    if isinstance(goal, DisplaySurface):
        return ("display", goal.surface)
    if isinstance(goal, Alert):
        return ("alert",)
    return ("keep",)


class PolicyConfig(Config):
    """Hysteresis and anticipation settings of `CollaborationPolicy`, and which inputs the
    proactive decider feeds it (`proact.sim.deciders.ProactiveDecider`).

    The paper's f0/f1 alone is ``threshold=0, k=1, anticipate=False, preposition=False,
    aggregate="class"`` (every frame's argmax class acts at once; the turn's own
    `display_threshold` and `display_k` unset). The two input switches
    exist for the ablation study (`proact.experiments.ablation`); their defaults are the
    shipped system:

    - `intention`: "predicted" feeds the intention stage's probabilities; "other" feeds the
      constant class 0 ("other": the intention network switched off, the policy then acts
      only on the block in hand and on anticipation);
    - `held_block`: a block seen leaving the table (and not inserted yet) overrides the
      intention as a one-hot on that block; False: the intention stage alone.

    Which population each default was chosen on: `proact.experiments.ablation` (tuning
    population) and the README.
    """

    # Defaults from benchmarks/bench_policy.py (30 Hz, per-frame accuracy 0.87): 0.3 wrong
    # switches and 1.2 false alerts per minute, median decision delay 0.4 s.
    threshold: float = Field(0.7, ge=0.0, le=1.0)  # min probability of the predicted class
    k: int = Field(2, ge=1)  # consecutive agreeing frames before a goal is adopted
    anticipate: bool = False  # pre-position for the predicted next group
    anticipation_threshold: float = Field(0.7, gt=0.0, le=1.0)
    # When anticipating but no group reaches the threshold: turn to the display that minimises
    # the expected turn to the next group's display (needs the policy's `turn_cost`).
    preposition: bool = False
    habit_prior: float = Field(0.5, ge=0.0)  # pseudo-count per candidate group (Laplace)
    # [rad/s] the container's effective turn rate, converting `turn_cost` to time for the
    # timed pre-positioning (only with a learned `slack`, i.e. a worker memory): the Gen3's
    # last wrist joint turns at <= 1.16 rad/s; with acceleration and settling a half turn takes
    # ~3.5 s (README, Table I), i.e. ~0.9 rad/s.
    turn_rate: float = Field(0.9, gt=0.0)
    # Which probability the threshold sees (module docstring): "class", the argmax class's
    # (the paper's H); "goal", the summed probability of the classes giving the same goal.
    # "goal" chosen on tuning workers 0-7 (the triples of `proact study ablation --population
    # tuning --workers 8 --rows no_network,preposition,proactive,oracle`): the worker's wait
    # for the robot 8.46 -> 6.74 s per episode (constant "other" 8.97, oracle 5.62); the turn
    # for a new surface came 1.01 -> 0.75 s after the reach start; thresholds 0.5 / 0.6 on the
    # goal's probability were no better (more goal changes).
    aggregate: Literal["class", "goal"] = "goal"
    # The threshold and k for a *turn* (a display goal; None: `threshold`, `k`); alerts and
    # "keep" keep `threshold` and `k` (module docstring). The scenario's 0.6 on one frame was
    # chosen on tuning workers (`benchmarks/intention_lag.py --replay` on the previous build's
    # logs of tuning workers 0-16: the turn for a new surface 0.75 -> 0.55 s after the reach
    # start, no wrong turn in 24 reaches; 0.5 on one frame: one wrong turn; 0.6 on two frames:
    # 0.68 s). In closed loop on the same 17 workers 0.73 -> 0.56 s (the worker's wait 6.41 ->
    # 6.33 s per episode: within the noise). For the whole threshold (alerts too), 0.5 / 0.6
    # on two frames raised more goal changes (above).
    display_threshold: float | None = Field(None, ge=0.0, le=1.0)
    display_k: int | None = Field(None, ge=1)
    # Inputs of the proactive decider (class docstring); defaults: the shipped system.
    intention: Literal["predicted", "other"] = "predicted"
    held_block: bool = True

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """The dump, without the decider's input switches (and `turn_rate`) while they are
        the defaults (`aggregate` is always written: its default changed the shipped
        behaviour, so a run's meta must say which rule it ran): an
        episode's meta holds its scenario's dump (fingerprinted bit for bit in
        tests/data/identity), so a default scenario's meta stays what it was before the
        switches existed; a set switch is written (and read back by `with_changes`)."""
        out: dict[str, Any] = handler(self)
        for key, default in _DEFAULT_INPUTS.items():
            if key in out and out[key] == default:
                del out[key]
        return out


_DEFAULT_INPUTS: dict[str, object] = {
    "intention": "predicted",
    "held_block": True,
    "turn_rate": 0.9,  # added with the worker memory: a default scenario's dump stays as it was
    "display_threshold": None,  # added with the turn's own threshold: likewise
    "display_k": None,
}


@dataclass(frozen=True)
class PolicyStep:
    """The policy's output for one frame (`CollaborationPolicy.step`).

    `goal` is what to act on now: the active Alert, else the new DisplaySurface on the frame
    the target changes, else KEEP. `target` is the surface the robot should be at (None until
    the first decision), `raw` the unfiltered f(H, S) of this frame.
    """

    goal: Goal
    raw: Goal
    target: DisplaySurface | None
    alert: Alert | None
    changed: bool  # the target changed on this frame
    anticipated: bool  # the current target came from anticipation, not from a reach
    streak: int  # consecutive agreeing frames of the current candidate


class CollaborationPolicy:
    """f(H, S) of the paper with hysteresis and optional anticipation (module docstring)."""

    def __init__(
        self,
        graph: TaskGraph,
        config: PolicyConfig | None = None,
        habits: HabitModel | None = None,
        turn_cost: Callable[[int | str, int | str], float] | None = None,
        slack: Mapping[str, float] | None = None,
    ) -> None:
        """`habits`: the worker's surface-order habit (default: no data, `habit_prior`);
        `turn_cost(a, b)` [rad]: the turn from showing display a to showing b (pre-positioning
        needs it); `slack`: group -> [s] the worker's learned time from grasp to insertion
        (`proact.memory.WorkerMemory.slack`); given and not empty, pre-positioning minimises
        the expected wait (module docstring), else the expected turn."""
        self.graph = graph
        self.config = config if config is not None else PolicyConfig()
        self.habits = habits if habits is not None else HabitModel(self.config.habit_prior)
        self.turn_cost = turn_cost  # cost of turning from one display to another
        if slack is not None and any(not (np.isfinite(v) and v >= 0) for v in slack.values()):
            raise ConfigError(f"CollaborationPolicy: slack must be finite and >= 0, got {slack}")
        self.slack = dict(slack) if slack else None
        self.reset()

    def reset(self, target: DisplaySurface | None = None) -> None:
        """Start a trial (the habit model is kept)."""
        self.target = target
        self.alert: Alert | None = None
        self.anticipated = False
        self._last: tuple[object, ...] = _key(KEEP)
        self._streak = 0
        self._confirmed_state = -1  # state in which a reach was last confirmed
        self._done_before: frozenset[str] = frozenset()  # operations done at the last frame

    # ------------------------------------------------------------------ the paper's f
    def level(self, state: StateRef) -> str:
        """'f0' when a one-at-a-time group is in progress in `state`, else 'f1'."""
        return "f0" if self.graph.group_in_progress(state) is not None else "f1"

    def f(self, intention: int, state: StateRef) -> Goal:
        """The raw goal for intention class `intention` in task state `state`."""
        g = self.graph
        op = g.operation_of_intention(intention) if intention != 0 else None
        if op is None:
            return KEEP
        why = g.violation(state, op)
        if why is not None:
            return Alert(f"reaching for {op}: {why}", op)
        if g.group_in_progress(state) is not None:
            return KEEP  # f0: a reach within the current group, x_G = x_C
        spec = g.goal_of(op)
        return DisplaySurface(spec.display) if spec is not None else KEEP

    # ------------------------------------------------------------------ anticipation
    def predict_next_group(self, state: StateRef) -> tuple[str, float] | None:
        """(group, probability) of the most likely next group when none is in progress."""
        g = self.graph
        st = g.state(state)
        if st == g.goal or g.group_in_progress(st) is not None:
            return None
        open_groups = g.groups_open(st)
        probs = self.habits.probabilities(g.groups_done(st), open_groups)
        if not probs:
            return None
        best = max(open_groups, key=lambda k: (probs[k], -open_groups.index(k)))
        return best, probs[best]

    def preposition_display(self, state: StateRef) -> int | str | None:
        """The display minimising the expected `turn_cost` to the next group's display, or
        None (no cost model, a group in progress, or the current target is as good).

        Expectation over `HabitModel.probabilities` of the open groups; candidates are every
        group's display; ties keep the current target (no move for nothing). With a learned
        `slack`, the display minimising the expected wait [s] first, then the expected turn
        (module docstring; a group without timing samples takes the mean of the others)."""
        g, cost = self.graph, self.turn_cost
        st = g.state(state)
        if cost is None or st == g.goal or g.group_in_progress(st) is not None:
            return None
        open_groups = g.groups_open(st)
        probs = self.habits.probabilities(g.groups_done(st), open_groups)
        shown = {k: g.group(k).goal for k in open_groups}
        nexts = [(probs[k], spec.display, k) for k, spec in shown.items() if spec is not None]
        if not nexts:
            return None
        displays: list[int | str] = []
        for grp in g.groups:
            if grp.goal is not None and grp.goal.display not in displays:
                displays.append(grp.goal.display)

        def expected(d: int | str) -> float:
            return sum(p * cost(d, nd) for p, nd, _ in nexts)

        if self.slack is None:
            best = min(displays, key=expected)
            if self.target is not None and expected(best) >= expected(self.target.surface) - 1e-9:
                return None
            return best
        wait = self._expected_wait(nexts, cost)
        best = min(displays, key=lambda d: (wait(d), expected(d)))
        if self.target is not None:
            cur = self.target.surface
            if wait(best) >= wait(cur) - 1e-9 and expected(best) >= expected(cur) - 1e-9:
                return None
        return best

    def _expected_wait(
        self,
        nexts: list[tuple[float, int | str, str]],
        cost: Callable[[int | str, int | str], float],
    ) -> Callable[[int | str], float]:
        """d -> [s] E[max(0, cost(d, display_g) / turn_rate - slack_g)] over the next group g
        ((probability, display, group) in `nexts`), rounded to 1e-9 s so that equal waits tie."""
        slack = self.slack if self.slack is not None else {}
        fallback = float(np.mean(list(slack.values()))) if slack else 0.0
        rate = self.config.turn_rate

        def wait(d: int | str) -> float:
            w = sum(p * max(0.0, cost(d, nd) / rate - slack.get(k, fallback)) for p, nd, k in nexts)
            return round(float(w), 9)

        return wait

    def end_trial(self, ops: Iterable[object]) -> None:
        """Learn this worker's group order from the operations of a finished trial."""
        order = group_order(self.graph, ops)
        if order:
            self.habits.observe(order)

    # ------------------------------------------------------------------ filtered decisions
    def goal_probabilities(self, proba: ArrayLike, state: StateRef) -> list[tuple[Goal, float]]:
        """The probability of each goal in `state`: [(goal, summed probability)], one entry per
        display surface, one for "keep" and one per alerting class (module docstring: alerts
        are not pooled), in order of the first class (index) giving it.

        `proba` (n_classes,): class probabilities (0 other, i reaching block i); each class's
        probability goes to f(class, state). A non-finite probability makes its goal's sum
        NaN (`step_proba` counts no such frame, as the "class" rule never counts a NaN
        maximum)."""
        p = np.asarray(proba, dtype=np.float64).reshape(-1)
        st = self.graph.state(state)
        mass: dict[tuple[object, ...], tuple[Goal, float]] = {}
        for c, pc in enumerate(p):
            goal = self.f(c, st)
            key = ("alert", c) if isinstance(goal, Alert) else _key(goal)
            held = mass.get(key)
            mass[key] = (goal, float(pc) + (held[1] if held is not None else 0.0))
        return list(mass.values())

    def step_proba(self, proba: ArrayLike, state: StateRef) -> PolicyStep:
        """`step` from a class probability vector (n_classes,).

        `PolicyConfig.aggregate` "class": H = argmax, p = max (the paper's); "goal": the goal
        of the largest summed probability (`goal_probabilities`; ties: the first class's)
        with that sum."""
        p = np.asarray(proba, dtype=np.float64).reshape(-1)
        if self.config.aggregate == "goal":
            if not np.all(np.isfinite(p)):  # a broken frame: nothing counts (as "class")
                return self._step_goal(KEEP, float("nan"), self.graph.state(state))
            goals = self.goal_probabilities(p, state)
            best = max(range(len(goals)), key=lambda i: (goals[i][1], -i))
            goal, mass = goals[best]
            return self._step_goal(goal, mass, self.graph.state(state))
        h = int(np.argmax(p))
        return self.step(h, float(p[h]), state)

    def step(self, intention: int, probability: float, state: StateRef) -> PolicyStep:
        """One frame: predicted class `intention` with `probability`, task state `state`."""
        st = self.graph.state(state)
        return self._step_goal(self.f(intention, st), probability, st)

    def _step_goal(self, raw: Goal, probability: float, st: TaskState) -> PolicyStep:
        """One frame on the raw goal `raw` of this frame, believed with `probability`."""
        cfg = self.config
        turn = isinstance(raw, DisplaySurface)
        bar = cfg.display_threshold if turn and cfg.display_threshold is not None else cfg.threshold
        ok = bool(np.isfinite(probability)) and probability >= bar
        cand = raw if ok else KEEP
        key = _key(cand)
        self._streak = self._streak + 1 if key == self._last else 1
        self._last = key
        changed = False
        need = cfg.display_k if isinstance(cand, DisplaySurface) and cfg.display_k else cfg.k
        if self._streak >= need:
            if isinstance(cand, DisplaySurface):
                self._confirmed_state = st.index
                if cand != self.target:
                    self.target, changed, self.anticipated = cand, True, False
            self.alert = cand if isinstance(cand, Alert) else None
        if (
            cfg.anticipate
            and isinstance(cand, Keep)
            and not changed
            and st.index != self._confirmed_state
        ):
            guess = self.predict_next_group(st)
            display: int | str | None = None
            if guess is not None and guess[1] >= cfg.anticipation_threshold:
                spec = self.graph.group(guess[0]).goal
                display = spec.display if spec is not None else None
            elif cfg.preposition:
                display = self.preposition_display(st)
            if display is not None and DisplaySurface(display) != self.target:
                self.target, changed, self.anticipated = DisplaySurface(display), True, True
        # The state went back (an operation done at the last frame is not done now: a false
        # report was retracted) into a group in progress that is not shown: show it again
        # (module docstring). In the paper's flow the state never goes back.
        went_back = not self._done_before <= st.done
        self._done_before = st.done
        in_progress = self.graph.group_in_progress(st) if went_back else None
        if in_progress is not None and not changed:
            spec = self.graph.group(in_progress).goal
            if spec is not None and self.target is not None:
                shown = DisplaySurface(spec.display)
                if shown != self.target:
                    self.target, changed, self.anticipated = shown, True, False
        goal: Goal
        if self.alert is not None:
            goal = self.alert
        elif changed and self.target is not None:
            goal = self.target
        else:
            goal = KEEP
        return PolicyStep(
            goal, raw, self.target, self.alert, changed, self.anticipated, self._streak
        )

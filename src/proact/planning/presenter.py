"""From the surface to show to the joint goal: when to solve, where the worker stands, how far back.

    decider (policy) -> surface -> Presenter -> GoalSolver.display_surface -> joint goal

`Presenter.update` is called once per control tick with the surface the decider wants shown
(None: keep the current one) and solves a new joint goal when

- the surface changes;
- the last goal could not be solved (no presenting configuration with clearance, e.g. a hand
  reaching into the way): it is solved again every `goal_retry` [s], and meanwhile nothing is
  sent (a best-effort IK configuration would not present the surface and nothing would move
  it on);
- the robot and the worker fight over the current goal (a leaning worker): the safety filter
  changed the command in at least `GoalConfig.conflict_fraction` of the ticks over
  `GoalConfig.conflict_window` [s] at one goal, and in each quarter of that window (a
  sustained fight, not a reach passing by). The presentation then moves one more
  `GoalConfig.backoff_step` [m] toward the robot, up to `GoalConfig.max_backoff`; the backoff
  is kept for the rest of the episode;
- the current goal lies inside the head sweep predicted for where the worker stands now
  (`GoalSolver.head_sweep`: the worker bends over the table to grasp) and the stance has moved
  to another bin, and by at least `GoalConfig.resolve_shift` [m], since the goal was solved
  (without the shift, a stance on a bin edge flipped between two bins as the worker bent and
  straightened, and every flip re-solved and moved the container, in the middle of
  insertions too: a 2.00 m worker at a 0.75 m table, 20 re-solves, proactive slower than the
  baseline);
- the current goal was solved before the worker was seen (for the nominal worker: the first
  goal of a robot that moves at once) and the worker, once seen, stands in another bin (another
  stature or distance). Without this a short worker at a high table kept a presentation made for
  the nominal 1.75 m worker for the whole first surface, fought it, and every fight moved the
  presentation back (five backoffs, kept for the episode: grid worker 1.50 m at 1.05 m, slow,
  off-centre, proactive 101.3 s against the baseline's 92.4 s, whose first goal waits for the
  worker's command and so is solved for the seen worker).

These last two re-solves are improvements of a goal that works, not needs: when the new
stance's goal cannot be solved, the current goal is kept (and not retried until the stance
moves again), where the other cases drop it and retry.

The presentation is placed in front of where the worker *stands* (`StanceTracker`, fed the
human estimate whenever perception delivered a new one) and checked for clearance against the
current estimate. The safety filter's outcome of each tick is reported back with
`record_filter`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from proact.geometry import Capsules
from proact.human.estimate import HumanEstimate
from proact.planning.goals import GoalConfig, StanceTracker, WorkerAnchor

__all__ = ["FIGHT_STATUSES", "GoalLike", "GoalsLike", "Presentation", "Presenter"]

FloatArray = NDArray[np.float64]

#: Safety-filter statuses under which a changed command counts as a fight with the worker.
FIGHT_STATUSES = frozenset({"active", "infeasible", "degenerate"})


class GoalLike(Protocol):
    """A solved goal (`proact.planning.JointGoal` has this shape)."""

    @property
    def q(self) -> FloatArray:
        """(dof,) [rad] the joint target."""
        ...

    @property
    def success(self) -> bool:
        """False: no configuration presenting the surface with clearance was found."""
        ...


class GoalsLike(Protocol):
    """What the presenter needs from a goal solver (`proact.planning.GoalSolver`)."""

    config: GoalConfig

    def display_surface(
        self,
        surface: int,
        q_current: FloatArray,
        human: HumanEstimate | None,
        anchor: WorkerAnchor | None = None,
        min_backoff: float = 0.0,
    ) -> GoalLike: ...

    def head_sweep(self, anchor: WorkerAnchor) -> Capsules:
        """The predicted head sweep of the worker at `anchor` (empty: none predicted)."""
        ...

    def sweep_clearance(self, q: FloatArray, sweep: Capsules) -> float:
        """[m] d - d_min(head) between the robot at q (dof,) and `sweep`."""
        ...


@dataclass(frozen=True)
class Presentation:
    """One tick of the presenter.

    `goal` (dof,) [rad]: a new joint goal for the planner (None: keep the planner's goal);
    `surface`: the surface being presented (0: none yet); `solved`: the goal solver ran this
    tick (a new surface, a retry or a backoff), whether or not it succeeded.
    """

    goal: FloatArray | None
    surface: int
    solved: bool


class Presenter:
    """Presentation goals for the decider's surfaces (module docstring).

    `goals`: the goal solver (its `config` gives the conflict and backoff settings);
    `control_dt` [s]: the tick period (sets the length of the conflict window in ticks);
    `goal_retry` [s]: the wait before solving an unsolvable goal again.
    """

    def __init__(self, goals: GoalsLike, control_dt: float, goal_retry: float = 0.5) -> None:
        self.goals = goals
        self.config = goals.config
        self.goal_retry = goal_retry
        self._stance = StanceTracker(self.config)
        n = max(1, round(self.config.conflict_window / control_dt))
        self._modified: deque[bool] = deque(maxlen=n)  # filter fights at the current goal
        self._surface = 0
        self._backoff = 0.0  # [m] reached so far (kept for the episode)
        self._goal_t = -np.inf  # [s] when the current goal was set
        self._retry_t = np.inf  # [s] when to solve the current goal again (it failed)
        self._goal_q: FloatArray | None = None  # (dof,) [rad] the current goal
        self._goal_key: tuple[int, int, int] | None = None  # the stance bin it was solved for
        self._goal_anchor: WorkerAnchor | None = None  # the stance it was solved for
        # the stance bin of the nominal worker (a goal solved before anyone was seen is for it)
        self._nominal_key = WorkerAnchor.from_estimate(None, self.config).key(self.config.cache_bin)

    @property
    def surface(self) -> int:
        """The surface being presented (0: none yet)."""
        return self._surface

    @property
    def backoff(self) -> float:
        """[m] how far presentations are moved back for this worker (leaning adaptation)."""
        return self._backoff

    def update(
        self,
        t: float,
        surface: int | None,
        q: FloatArray,
        human: HumanEstimate,
        new_estimate: bool,
    ) -> Presentation:
        """One tick at time `t` [s]: `surface` the decider wants shown (None: keep), `q` (dof,)
        [rad] the robot's joints, `human` the current estimate (`new_estimate`: perception
        delivered it this tick; it then feeds the stance)."""
        if new_estimate:
            self._stance.update(t, human)
        target: int | None = None
        improve = False  # a re-solve of a goal that works (the stance moved)
        if surface is not None and surface != self._surface:
            target = surface
        elif t >= self._retry_t:
            target = self._surface  # the last goal could not be solved: try again
        elif self._conflict(t):
            target = self._surface
            self._backoff = min(self._backoff + self.config.backoff_step, self.config.max_backoff)
        elif new_estimate and (self._solved_unseen() or self._in_sweep()):
            target, improve = self._surface, True
        if target is None:
            return Presentation(None, self._surface, False)
        anchor = self._stance.anchor()
        goal = self.goals.display_surface(target, q, human, anchor, self._backoff)
        key = None if anchor is None else anchor.key(self.config.cache_bin)
        if improve and not goal.success:
            # keep the goal that works; try again only once the stance moves on
            self._goal_key, self._goal_anchor = key, anchor
            return Presentation(None, self._surface, True)
        goal_q: FloatArray | None = None
        if goal.success:
            goal_q = np.asarray(goal.q)
            self._retry_t = np.inf
        else:
            self._retry_t = t + self.goal_retry
        self._goal_q = goal_q
        self._goal_key, self._goal_anchor = key, anchor
        self._surface = target
        self._goal_t = t
        self._modified.clear()
        return Presentation(goal_q, target, True)

    def record_filter(self, status: str, modified: bool) -> None:
        """The safety filter's outcome this tick: its status and whether it changed the command."""
        self._modified.append(bool(modified) and status in FIGHT_STATUSES)

    def _solved_unseen(self) -> bool:
        """The current goal was solved for the nominal worker (nobody seen yet) and the worker
        now seen stands in another bin."""
        if self._goal_q is None or self._goal_key is not None:
            return False
        anchor = self._stance.anchor()
        return anchor is not None and anchor.key(self.config.cache_bin) != self._nominal_key

    def _in_sweep(self) -> bool:
        """The current goal lies inside the head sweep predicted for where the worker now
        stands (`GoalSolver.head_sweep`), and the stance moved to another bin since it was
        solved (the first goal is solved before the worker is seen, for the nominal one), by at
        least `GoalConfig.resolve_shift`."""
        anchor = self._stance.anchor()
        if self._goal_q is None or anchor is None:
            return False
        if anchor.key(self.config.cache_bin) == self._goal_key:
            return False
        solved_for = self._goal_anchor
        if solved_for is not None and anchor.shift(solved_for) < self.config.resolve_shift:
            return False
        sweep = self.goals.head_sweep(anchor)
        if not len(sweep):
            return False
        return self.goals.sweep_clearance(self._goal_q, sweep) < self.config.clearance_margin

    def _conflict(self, t: float) -> bool:
        """The robot and the worker fight over the current display goal (module docstring)."""
        cfg, log = self.config, self._modified
        if not self._surface or self._backoff >= cfg.max_backoff - 1e-9:
            return False
        if log.maxlen is None or len(log) < log.maxlen or t - self._goal_t < cfg.conflict_window:
            return False
        if sum(log) < cfg.conflict_fraction * log.maxlen:
            return False
        flags = np.fromiter(log, dtype=bool, count=len(log))
        return all(q.any() for q in np.array_split(flags, 4))  # sustained over the window

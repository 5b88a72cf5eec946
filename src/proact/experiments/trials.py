"""Repeated trials: the robot that keeps what it learned of a worker against one that forgets.

Beyond the paper (whose workers each did two trials with a robot that learned nothing in
between). Every worker of one named population (`proact.experiments.common.POPULATIONS`) does
K trials (default 3) at its own station (its layout, `Population.layout(w)`), trial k with
episode seed `trial_seed(population, w, k)` = `Population.seed(w)` + 1000 (k - 1) (trial 1 is
that worker's Table I proactive episode). Two conditions on the same seeds:

- `none`: the shipped proactive system, which starts every trial knowing nothing of the worker;
- `memory`: the same system with a `proact.memory.WorkerMemory` of the worker's earlier trials
  in this condition (what the robot observed: the surface order its progress tracker saw, the
  grasp-to-insertion times), learned after each trial and handed to the next
  (`Scenario.memory`). Trial 1 has an empty memory, which is the `none` episode bit for bit,
  so it is run once and counted in both conditions.

The study runs in rounds (`Study.more`): every `none` trial first, then trial 2 of every worker
with memory, then trial 3, ... (a trial needs the memory of the ones before it). The memories
are written to ``memory/worker<w>_after_trial<k>.json`` in the results folder (the memory
trial k + 1 started with).

Per trial index k: task time per condition, the paired reduction with memory, 1 - mean(T_memory)
/ mean(T_none) over the workers who completed both, with a percentile bootstrap 95 % CI over
workers, the seconds saved (with CI) and the paper's per-block time (the first block of each
surface: the block the robot turns for). Then the later trials (k >= 2) pooled per worker, the
same split by the worker's habit (fixed surface order or a new order every trial: read from the
population's parameters for this table only; the robot never sees them), the trial-k / trial-1
ratio in each condition (how much is learning, how much is the seeds), and how often the
memory's most likely next surface was the one the worker then started (`hit rate`).
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.errors import ConfigError
from proact.experiments.common import (
    POPULATIONS,
    Population,
    describe,
    fmt,
    markdown_table,
    paired_bootstrap,
    paired_reduction,
    paired_saved,
    pct,
    population,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult, Job
from proact.experiments.study import (
    Option,
    Sizes,
    Study,
    population_option,
    replace_field,
    time_limit_option,
)
from proact.human.population import sample_population
from proact.memory import TrialObservation, WorkerMemory
from proact.sim import Scenario
from proact.sim.scenario import vary
from proact.task import TaskGraph, container_task

__all__ = [
    "CONDITIONS",
    "MAX_TRIALS",
    "STUDY",
    "TrialRow",
    "TrialsDesign",
    "Unit",
    "analyse",
    "habit_hits",
    "jobs",
    "memories",
    "more",
    "trial_seed",
]

CONDITIONS: tuple[str, ...] = ("none", "memory")
MAX_TRIALS = 5  # trial seeds seed(w) + 1000 (k - 1) stay apart from other seed blocks
SEED_STRIDE = 1000


@dataclass(frozen=True)
class TrialsDesign:
    """Sizes of the study: `workers` of the named `population`, `trials` each (2..5).

    `habit_prior`, `turn_rate`: the policy's `PolicyConfig.habit_prior` (Dirichlet pseudo-count
    of the surface-order habit) and `turn_rate` [rad/s] in every episode (None: the scenario's),
    for tuning checks.
    """

    workers: int = 20
    trials: int = 3
    population: str = "evaluation"
    habit_prior: float | None = None
    turn_rate: float | None = None
    blocks: tuple[int, ...] | None = None  # None: the scenario's (all 12)
    time_limit: float | None = None  # [s] None: the scenario's
    quick: bool = False

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ConfigError(f"trials: workers must be >= 1, got {self.workers}")
        if not 2 <= self.trials <= MAX_TRIALS:
            raise ConfigError(f"trials: trials must be in 2..{MAX_TRIALS}, got {self.trials}")
        population(self.population)
        if self.habit_prior is not None and not self.habit_prior >= 0:
            raise ConfigError(f"trials: habit_prior must be >= 0, got {self.habit_prior}")
        if self.turn_rate is not None and not self.turn_rate > 0:
            raise ConfigError(f"trials: turn_rate must be > 0, got {self.turn_rate}")


SIZES = Sizes(
    full=TrialsDesign(),
    # two whole surfaces (a surface is done only with all its blocks): an order to learn
    quick=TrialsDesign(workers=2, trials=2, blocks=(1, 2, 3, 4, 5, 6), time_limit=60.0, quick=True),
)


@dataclass(frozen=True)
class Unit:
    """The tags of an episode: population, worker, trial (1..K), condition (`CONDITIONS`)."""

    population: str
    worker: int
    trial: int
    condition: str


def trial_seed(pop: Population, worker: int, trial: int) -> int:
    """Episode seed of `worker`'s trial `trial` (1..`MAX_TRIALS`; trial 1: `pop.seed(worker)`)."""
    if not 1 <= trial <= MAX_TRIALS:
        raise ConfigError(f"trials: trial must be in 1..{MAX_TRIALS}, got {trial}")
    return pop.seed(worker) + SEED_STRIDE * (trial - 1)


def _scenario(
    d: TrialsDesign, worker: int, memory: WorkerMemory | None, base: Scenario
) -> Scenario:
    pop = population(d.population)
    changes: dict[str, Any] = {
        "name": "trials",
        "system": "proactive",
        "worker": pop.worker(worker, base.worker.population_size),
        "layout": {"seed": pop.layout(worker)},
    }
    policy: dict[str, Any] = {}
    if d.habit_prior is not None:
        policy["habit_prior"] = d.habit_prior
    if d.turn_rate is not None:
        policy["turn_rate"] = d.turn_rate
    if policy:
        changes["policy"] = policy
    if d.blocks is not None:
        changes["blocks"] = list(d.blocks)
    if d.time_limit is not None:
        changes["time_limit"] = d.time_limit
    if memory is not None:
        changes["memory"] = memory.model_dump()
    return vary(base, changes)


def jobs(d: TrialsDesign, base: Scenario | None = None) -> list[Job[Unit]]:
    """The first round: every worker's trials 1..K without memory."""
    base = base or Scenario.preset("table1")
    pop = population(d.population)
    return [
        Job(
            _scenario(d, w, None, base),
            seed=trial_seed(pop, w, k),
            tags=Unit(pop.name, w, k, "none"),
        )
        for w in range(d.workers)
        for k in range(1, d.trials + 1)
    ]


def _table(results: list[EpisodeResult[Unit]]) -> dict[tuple[str, int, int], EpisodeResult[Unit]]:
    """(condition, worker, trial) -> result; the memory condition's trial 1 is the none one."""
    out = {(r.tags.condition, int(r.tags.worker), int(r.tags.trial)): r for r in results}
    for (cond, w, k), r in list(out.items()):
        if cond == "none" and k == 1:
            out.setdefault(("memory", w, 1), r)
    return out


def _observation(r: EpisodeResult[Unit]) -> TrialObservation:
    if r.observation is None:
        raise ConfigError(
            f"trials: worker {r.tags.worker} trial {r.tags.trial} ({r.tags.condition}) "
            "has no observation to learn from"
        )
    return r.observation


def memories(
    results: list[EpisodeResult[Unit]], graph: TaskGraph | None = None
) -> dict[int, list[WorkerMemory]]:
    """Worker -> [memory before trial 1, before trial 2, ...] of the memory condition, as far as
    its results go (the memory before trial k learns from trials 1..k-1 of that condition)."""
    graph = graph or container_task()
    table = _table(results)
    workers = sorted({w for (c, w, _) in table if c == "memory"})
    out: dict[int, list[WorkerMemory]] = {}
    for w in workers:
        mems = [WorkerMemory()]
        k = 1
        while ("memory", w, k) in table:
            mems.append(mems[-1].observe(_observation(table[("memory", w, k)]), graph))
            k += 1
        out[w] = mems
    return out


def more(
    d: TrialsDesign, results: list[EpisodeResult[Unit]], base: Scenario | None = None
) -> list[Job[Unit]]:
    """The next round: trial k of every worker with the memory of its trials 1..k-1 (k = the
    first trial not yet run with memory); none after trial K."""
    base = base or Scenario.preset("table1")
    pop = population(d.population)
    mems = memories(results)
    out: list[Job[Unit]] = []
    for w in range(d.workers):
        known = mems.get(w, [WorkerMemory()])
        k = len(known)  # memories before trials 1..k-1 and after trial k-1: next is trial k
        if k > d.trials or k < 2:
            continue
        out.append(
            Job(
                _scenario(d, w, known[k - 1], base),
                seed=trial_seed(pop, w, k),
                tags=Unit(pop.name, w, k, "memory"),
            )
        )
    return out


def habit_hits(memory: WorkerMemory, obs: TrialObservation, graph: TaskGraph) -> tuple[int, int]:
    """(hits, transitions): at each start of a group with at least two open groups, whether the
    habit of `memory` (prior 0: its counts; no data for that state: no guess, not counted) put
    the group the trial `obs` then started first."""
    order = WorkerMemory().observe(obs, graph).orders[0]
    habits = memory.habits(0.0)
    groups = [g for s in graph.exclusive_sets for g in s]
    hits = n = 0
    for t, g in enumerate(order):
        open_groups = [x for x in groups if x not in order[:t]]
        if len(open_groups) < 2:
            continue
        counts = habits.counts(order[:t])
        if not counts:
            continue
        best = max(open_groups, key=lambda x: (counts.get(x, 0.0), -open_groups.index(x)))
        n += 1
        hits += int(best == g)
    return hits, n


@dataclass(frozen=True)
class TrialRow:
    """One trial index (or `trial` 0: the later trials pooled per worker). Times [s];
    reductions are fractions (0.1 = 10 %), memory vs none, paired over `units` workers."""

    trial: int
    label: str
    units: int
    completed_none: int
    completed_memory: int
    episodes: int  # per condition
    task_none_mean: float
    task_none_std: float
    task_memory_mean: float
    task_memory_std: float
    block_first_none: float  # the paper's per-block time (first block of a surface)
    block_first_memory: float
    reduction: float  # 1 - mean(T_memory) / mean(T_none)
    reduction_ci95_lo: float
    reduction_ci95_hi: float
    saved: float  # [s] mean(T_none - T_memory)
    saved_ci95_lo: float
    saved_ci95_hi: float


def _mean(values: list[float]) -> float:
    return describe(values).mean


def _row(
    trial: int,
    label: str,
    pairs: list[tuple[float, float]],
    firsts: tuple[list[float], list[float]],
    done: tuple[int, int],
    episodes: int,
    rng: np.random.Generator,
) -> TrialRow:
    arr = np.array(pairs, dtype=np.float64).reshape(len(pairs), 2)
    red = paired_bootstrap(paired_reduction, arr, rng)
    saved = paired_bootstrap(paired_saved, arr, rng)
    tn, tm = describe(arr[:, 0]), describe(arr[:, 1])
    return TrialRow(
        trial=trial,
        label=label,
        units=len(pairs),
        completed_none=done[0],
        completed_memory=done[1],
        episodes=episodes,
        task_none_mean=tn.mean,
        task_none_std=tn.std,
        task_memory_mean=tm.mean,
        task_memory_std=tm.std,
        block_first_none=_mean(firsts[0]),
        block_first_memory=_mean(firsts[1]),
        reduction=red["value"],
        reduction_ci95_lo=red["ci95_lo"],
        reduction_ci95_hi=red["ci95_hi"],
        saved=saved["value"],
        saved_ci95_lo=saved["ci95_lo"],
        saved_ci95_hi=saved["ci95_hi"],
    )


def _habitual(d: TrialsDesign) -> dict[int, bool]:
    """Worker -> has a fixed surface order (the population's parameters; analysis only)."""
    pop = population(d.population)
    members = sample_population(d.workers, np.random.default_rng(pop.population_seed))
    return {w: p.surface_order is not None for w, p in enumerate(members)}


def _time(r: EpisodeResult[Unit] | None) -> float:
    return float(r.record.task_time) if r is not None else float("nan")


def _pooled(
    table: dict[tuple[str, int, int], EpisodeResult[Unit]],
    workers: list[int],
    trials: range,
    rng: np.random.Generator,
    label: str,
) -> TrialRow:
    """The trials `trials` pooled per worker: each worker's mean over them (workers who
    completed every one of them in both conditions)."""
    pairs, f_none, f_mem = [], [], []
    for w in workers:
        tn = [_time(table.get(("none", w, k))) for k in trials]
        tm = [_time(table.get(("memory", w, k))) for k in trials]
        if all(np.isfinite(tn)) and all(np.isfinite(tm)):
            pairs.append((float(np.mean(tn)), float(np.mean(tm))))
            for k in trials:
                f_none += table[("none", w, k)].first_block_times
                f_mem += table[("memory", w, k)].first_block_times
    done = tuple(
        sum(
            bool(table[(c, w, k)].record.completed)
            for w in workers
            for k in trials
            if (c, w, k) in table
        )
        for c in CONDITIONS
    )
    return _row(
        0, label, pairs, (f_none, f_mem), (done[0], done[1]), len(workers) * len(trials), rng
    )


def analyse(results: list[EpisodeResult[Unit]], d: TrialsDesign, out: Path) -> dict[str, Any]:
    """Write episodes.csv, trials.csv, the memories, the plot and the summary; return the
    summary document."""
    out.mkdir(parents=True, exist_ok=True)
    graph = container_task()
    table = _table(results)
    workers = sorted({w for (_, w, _) in table})
    habitual = _habitual(d)
    rng = np.random.default_rng(12345)
    rows: list[TrialRow] = []
    for k in range(1, d.trials + 1):
        pairs, f_none, f_mem = [], [], []
        for w in workers:
            a, b = table.get(("none", w, k)), table.get(("memory", w, k))
            if a is not None and b is not None and np.isfinite(_time(a)) and np.isfinite(_time(b)):
                pairs.append((_time(a), _time(b)))
                f_none += a.first_block_times
                f_mem += b.first_block_times
        done = [
            sum(bool(table[(c, w, k)].record.completed) for w in workers if (c, w, k) in table)
            for c in CONDITIONS
        ]
        label = f"trial {k}" + (" (no memory yet: the same episode)" if k == 1 else "")
        rows.append(_row(k, label, pairs, (f_none, f_mem), (done[0], done[1]), len(workers), rng))
    later = range(2, d.trials + 1)
    pooled = _pooled(
        table,
        workers,
        later,
        rng,
        "trial 2" if d.trials == 2 else f"trials 2-{d.trials} pooled per worker",
    )
    groups = {
        "habitual": [w for w in workers if habitual.get(w)],
        "new order every trial": [w for w in workers if not habitual.get(w)],
    }
    by_habit = {
        name: _pooled(table, ws, later, rng, f"{name} ({len(ws)} workers)")
        for name, ws in groups.items()
    }
    # trial k / trial 1 in each condition (mean over workers who completed both)
    ratios: dict[str, dict[int, float]] = {}
    for c in CONDITIONS:
        ratios[c] = {}
        for k in later:
            xs = [(_time(table.get((c, w, 1))), _time(table.get((c, w, k)))) for w in workers]
            ok = [(a, b) for a, b in xs if np.isfinite(a) and np.isfinite(b)]
            ratios[c][k] = (
                float(np.mean([b for _, b in ok]) / np.mean([a for a, _ in ok]))
                if ok
                else float("nan")
            )
    # the memories, and how often the habit's guess was the next surface
    mems = memories(results, graph)
    hits = n = 0
    mem_dir = out / "memory"
    for w, ms in mems.items():
        for k, m in enumerate(ms[1:], start=1):
            m.save(mem_dir / f"worker{w:03d}_after_trial{k}.json")
        for k in later:
            r = table.get(("memory", w, k))
            if r is not None and r.observation is not None and k - 1 < len(ms):
                h, t = habit_hits(ms[k - 1], r.observation, graph)
                hits, n = hits + h, n + t
    write_csv(out / "trials.csv", [*rows, pooled, *by_habit.values()])
    write_csv(
        out / "episodes.csv",
        [{**r.row(), "habitual": habitual.get(int(r.tags.worker))} for r in results],
    )
    pop = POPULATIONS[d.population]
    doc = study_doc(
        "trials",
        d.quick,
        population=dataclasses.asdict(pop),
        workers=d.workers,
        trials=d.trials,
        habit_prior=d.habit_prior,
        turn_rate=d.turn_rate,
        rows=rows,
        later_pooled=pooled,
        by_habit=by_habit,
        ratio_to_trial1=ratios,
        habit_hits={"hits": hits, "transitions": n, "rate": hits / n if n else float("nan")},
        episodes=len(results),
        contacts_avoided=sum(int(r.record.contacts_avoided) for r in results),
    )
    write_json(out / "summary.json", doc)
    write_summary(out, _markdown(doc))
    _plot(table, workers, d.trials, out / "trials.png", pop.name)
    return doc


def _markdown(doc: dict[str, Any]) -> list[str]:
    pop = doc["population"]
    lines = [
        f"# Repeated trials ({'quick' if doc['quick'] else 'full'}), {doc['when']}",
        "",
        f"Population **{pop['name']}** (worker population seed {pop['population_seed']}, "
        f"layout seed {pop['layout_seed']} + w for all of worker w's trials, episode seed "
        f"{pop['episode_seed']} + w + 1000 (k - 1) for trial k), {doc['workers']} workers x "
        f"{doc['trials']} trials. `none`: the shipped proactive system, which forgets the "
        "worker between trials; `memory`: the same with what it observed in the worker's "
        "earlier trials (surface-order habit, grasp-to-insert times). Trial 1 is one episode "
        "for both. Reduction: 1 - mean(T_memory) / mean(T_none) over the workers who "
        "completed both, percentile bootstrap 95 % CI over workers. Block first: the paper's "
        "per-block time as inferred (the first block of a surface, the one the robot turns "
        "for).",
        "",
    ]
    header = [
        "trial",
        "done none / memory",
        "task none [s]",
        "task memory [s]",
        "block first none / memory [s]",
        "reduction [%]",
        "saved [s]",
    ]
    body = []
    r: TrialRow
    for r in [*doc["rows"], doc["later_pooled"], *doc["by_habit"].values()]:
        body.append(
            [
                r.label,
                f"{r.completed_none}/{r.episodes}, {r.completed_memory}/{r.episodes}",
                f"{fmt(r.task_none_mean)} ± {fmt(r.task_none_std)}",
                f"{fmt(r.task_memory_mean)} ± {fmt(r.task_memory_std)}",
                f"{fmt(r.block_first_none)} / {fmt(r.block_first_memory)}",
                f"{pct(r.reduction)} [{pct(r.reduction_ci95_lo)}, {pct(r.reduction_ci95_hi)}]",
                f"{fmt(r.saved)} [{fmt(r.saved_ci95_lo)}, {fmt(r.saved_ci95_hi)}]",
            ]
        )
    lines.append(markdown_table(header, body))
    ratio = doc["ratio_to_trial1"]
    hh = doc["habit_hits"]
    lines += [
        "",
        "mean task time of trial k / trial 1 (workers who completed both): "
        + "; ".join(
            f"{c}: " + ", ".join(f"k={k} {fmt(v, 3)}" for k, v in ratio[c].items())
            for c in CONDITIONS
        ),
        "",
        f"the memory's most likely next surface was the one started: {hh['hits']} of "
        f"{hh['transitions']} transitions with >= 2 surfaces open and data "
        f"({fmt(hh['rate'], 2)})",
        "",
        f"contacts with avoided parts (all episodes): {doc['contacts_avoided']}",
    ]
    return lines


def _plot(
    table: dict[tuple[str, int, int], EpisodeResult[Unit]],
    workers: list[int],
    trials: int,
    path: Path,
    population_name: str,
) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 3.6))
    ax = fig.subplots()
    ks = np.arange(1, trials + 1)
    for c, color, dx in (("none", "#888888", -0.05), ("memory", "#1f77b4", 0.05)):
        stats = [describe([_time(table.get((c, w, int(k)))) for w in workers]) for k in ks]
        mean = np.array([s.mean for s in stats])
        lo = np.array([s.ci_lo for s in stats])
        hi = np.array([s.ci_hi for s in stats])
        err = np.vstack([np.nan_to_num(mean - lo), np.nan_to_num(hi - mean)])
        ax.errorbar(ks + dx, mean, yerr=err, color=color, marker="o", capsize=3, label=c)
    ax.set_xticks(ks)
    ax.set_xlabel("trial")
    ax.set_ylabel("task time [s] (mean, 95 % t CI)")
    ax.legend(title="robot's memory of the worker")
    ax.set_title(f"Repeated trials, {population_name} population", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


STUDY = Study(
    "trials",
    SIZES,
    jobs,
    analyse,
    options=(
        Option("--workers", int, 20, "workers of the population", replace_field("workers")),
        Option("--trials", int, 3, f"trials per worker (2..{MAX_TRIALS})", replace_field("trials")),
        population_option(),
        Option(
            "--habit-prior",
            _number,
            None,
            "the habit's Dirichlet pseudo-count (default: the scenario's policy)",
            replace_field("habit_prior"),
            quick=True,
        ),
        Option(
            "--turn-rate",
            _number,
            None,
            "[rad/s] the container's turn rate for the timed pre-positioning (default: the "
            "scenario's policy)",
            replace_field("turn_rate"),
            quick=True,
        ),
        time_limit_option(),
    ),
    more=more,
)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("trials"))

"""Table I of the paper: baseline vs proactive (and the oracle), on two sets of workers.

Both sets come from one named population (``--population``, default `evaluation`, the one
reported figures come from; `tuning` is where design choices are made:
`proact.experiments.common.POPULATIONS`):

- `paper`: 5 workers x 2 trials, as in the paper (workers 0-4 of the population; trial k
  uses its own environment setup (layout seed `paper_layout_seed + k`: 0 and 1 for the
  evaluation population), so the block clusters move between trials).
- `population`: 50 workers of the population (evaluation: population seed 0), each with its
  own random layout (evaluation: layout seed 1000 + i), one trial each.

Every system sees exactly the same (worker, layout, episode seed) triples, so the comparison
is paired. Rows, as in the paper: the whole task, a single surface and a single block (all
surfaces / blocks of all episodes of the condition pooled; definitions in
`proact.sim.metrics`): mean, std, min, max and the 95% t interval of the mean; beside them
the paper's numbers. The single block comes twice: `block_first`, the paper's per-block
operation time as best inferred (the first block of a surface, from the previous surface's
end: the block the robot turns for; the paper's numbers stand beside it), and
`block_between`, the time between insertions (12 per task, adding up to it; the paper has
no such row). The relative reduction of the whole-task time (proactive vs baseline, and the
gap to the oracle) gets a bootstrap interval over workers.

The workers are calibrated to the paper's baseline only (`proact.experiments.realism`); the
proactive system's design choices are checked on the tuning population
(`proact.experiments.ablation`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.experiments.common import (
    bootstrap_ci,
    describe,
    fmt,
    markdown_table,
    paired_reduction,
    population,
    study_doc,
    write_csv,
    write_json,
)
from proact.experiments.runner import EpisodeResult, Job
from proact.experiments.study import (
    Option,
    Sizes,
    Study,
    population_option,
    time_limit_option,
)
from proact.provenance import build_line
from proact.sim import Scenario
from proact.sim.scenario import vary

__all__ = [
    "PAPER_TABLE1",
    "STUDY",
    "SYSTEMS",
    "Table1Design",
    "Table1Row",
    "Unit",
    "analyse",
    "jobs",
]

SYSTEMS: tuple[str, ...] = ("baseline", "proactive", "oracle")
# "block_first": the paper's per-block time (first block of a surface); "block_between":
# between insertions (`proact.sim.metrics`).
LEVELS: tuple[str, ...] = ("task", "surface", "block_first", "block_between")

# Table I of the paper: (mean, std, min, max) [s].
PAPER_TABLE1: dict[tuple[str, str], tuple[float, float, float, float]] = {
    ("baseline", "task"): (77.80, 11.88, 66.0, 96.0),
    ("proactive", "task"): (66.33, 13.46, 51.0, 90.0),
    ("baseline", "surface"): (18.62, 2.73, 15.0, 23.0),
    ("proactive", "surface"): (15.25, 3.34, 10.0, 22.0),
    ("baseline", "block_first"): (8.64, 1.68, 6.0, 12.0),
    ("proactive", "block_first"): (6.36, 2.44, 3.0, 13.0),
}


@dataclass(frozen=True)
class Table1Design:
    """Sizes of the study."""

    paper_workers: int = 5
    paper_trials: int = 2
    population_workers: int = 50
    blocks: tuple[int, ...] | None = None  # None: the scenario's (all 12)
    time_limit: float | None = None  # [s] None: the scenario's
    quick: bool = False  # the quick size (named so in the summary)
    population: str = "evaluation"  # `proact.experiments.common.POPULATIONS`

    def __post_init__(self) -> None:
        population(self.population)  # an unknown name fails here


SIZES = Sizes(
    full=Table1Design(),
    quick=Table1Design(1, 1, 2, blocks=(1,), time_limit=30.0, quick=True),
)


@dataclass(frozen=True)
class Unit:
    """The tags of an episode: which set, worker and trial (paired across systems)."""

    population: str  # the set: "paper" or "population" (of the design's named population)
    worker: int
    trial: int


@dataclass(frozen=True)
class Table1Row:
    """One row of Table I: a (population, level, system) cell, ours beside the paper's."""

    population: str
    level: str  # "task", "surface", "block_first" (the paper's) or "block_between"
    system: str
    n: int
    mean: float  # [s]
    std: float
    min: float
    max: float
    ci95_lo: float  # 95% t interval of the mean
    ci95_hi: float
    n_missing: int
    episodes: int
    completed: int
    paper_mean: float  # [s] NaN: the paper has no such cell
    paper_std: float
    paper_min: float
    paper_max: float


def _scenario(
    base: Scenario, system: str, worker: int, layout_seed: int, d: Table1Design
) -> Scenario:
    changes: dict[str, Any] = {
        "system": system,
        "name": f"table1-{system}",
        "worker": population(d.population).worker(worker, base.worker.population_size),
        "layout": {"seed": layout_seed},
    }
    if d.blocks is not None:
        changes["blocks"] = list(d.blocks)
    if d.time_limit is not None:
        changes["time_limit"] = d.time_limit
    return vary(base, changes)


def jobs(d: Table1Design, base: Scenario | None = None) -> list[Job[Unit]]:
    """The episodes of the study, for every system (paired across systems)."""
    base = base or Scenario.preset("table1")
    pop = population(d.population)
    out: list[Job[Unit]] = []
    for system in SYSTEMS:
        for w in range(d.paper_workers):
            for trial in range(d.paper_trials):
                out.append(
                    Job(
                        _scenario(base, system, w, pop.paper_layout(trial), d),
                        seed=pop.paper_seed(w, trial),
                        tags=Unit("paper", w, trial),
                    )
                )
        for w in range(d.population_workers):
            out.append(
                Job(
                    _scenario(base, system, w, pop.layout(w), d),
                    seed=pop.seed(w),
                    tags=Unit("population", w, 0),
                )
            )
    return out


def _values(results: list[EpisodeResult[Unit]], level: str) -> list[float]:
    if level == "task":
        return [float(r.record.task_time) for r in results]
    if level == "surface":
        return [x for r in results for x in r.surface_times]
    if level == "block_first":
        return [x for r in results for x in r.first_block_times]
    return [x for r in results for x in r.block_times]


def _paired_task_times(
    results: list[EpisodeResult[Unit]], population: str
) -> dict[str, dict[tuple[int, int], float]]:
    out: dict[str, dict[tuple[int, int], float]] = {s: {} for s in SYSTEMS}
    for r in results:
        if r.tags.population == population:
            unit = (int(r.tags.worker), int(r.tags.trial))
            out[r.record.system][unit] = float(r.record.task_time)
    return out


def _comparison(results: list[EpisodeResult[Unit]], population: str) -> dict[str, Any]:
    """Relative whole-task reductions with bootstrap intervals over (worker, trial) units."""
    tt = _paired_task_times(results, population)
    keys = sorted(set(tt["baseline"]) & set(tt["proactive"]) & set(tt["oracle"]))
    arr = np.array([[tt[s][k] for s in SYSTEMS] for k in keys], dtype=np.float64).reshape(-1, 3)
    ok = np.isfinite(arr).all(axis=1)
    a = arr[ok]
    rng = np.random.default_rng(12345)

    def gap(x: np.ndarray) -> float:  # proactive vs oracle [-]
        return float(x[:, 1].mean() / x[:, 2].mean() - 1.0)

    def ratio(x: np.ndarray) -> float:
        return float(1.0 - x[:, 2].mean() / x[:, 0].mean())

    res: dict[str, Any] = {"units": len(keys), "complete_units": int(ok.sum())}
    for name, f in (
        ("reduction_vs_baseline", paired_reduction),
        ("gap_to_oracle", gap),
        ("oracle_reduction_vs_baseline", ratio),
    ):
        if len(a):
            lo, hi = bootstrap_ci(f, a, rng)
            res[name] = {"value": f(a), "ci95_lo": lo, "ci95_hi": hi}
        else:
            res[name] = {"value": float("nan"), "ci95_lo": float("nan"), "ci95_hi": float("nan")}
    return res


def _cell(
    results: list[EpisodeResult[Unit]], population: str, system: str
) -> list[EpisodeResult[Unit]]:
    return [r for r in results if r.tags.population == population and r.record.system == system]


# Headings of the two populations in summary.md.
POPULATION_TITLES = {
    "paper": "The paper's workers (fixed layout)",
    "population": "Random-layout population (sampled workers, a random layout each)",
}


def analyse(results: list[EpisodeResult[Unit]], d: Table1Design, out: Path) -> dict[str, Any]:
    """Write the tables, the plot and the summary of the study; return the summary doc."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "episodes.csv", [r.row() for r in results])
    rows: list[Table1Row] = []
    populations = sorted({str(r.tags.population) for r in results}, reverse=True)
    nan = float("nan")
    for pop in populations:
        for level in LEVELS:
            for system in SYSTEMS:
                sel = _cell(results, pop, system)
                if not sel:
                    continue
                st = describe(_values(sel, level))
                paper = PAPER_TABLE1.get((system, level), (nan, nan, nan, nan))
                rows.append(
                    Table1Row(
                        pop,
                        level,
                        system,
                        n=st.n,
                        mean=st.mean,
                        std=st.std,
                        min=st.min,
                        max=st.max,
                        ci95_lo=st.ci_lo,
                        ci95_hi=st.ci_hi,
                        n_missing=st.n_missing,
                        episodes=len(sel),
                        completed=sum(bool(r.record.completed) for r in sel),
                        paper_mean=paper[0],
                        paper_std=paper[1],
                        paper_min=paper[2],
                        paper_max=paper[3],
                    )
                )
    write_csv(out / "table1.csv", rows)
    comparison = {pop: _comparison(results, pop) for pop in populations}
    completion = {
        pop: {
            s: {
                "episodes": len(_cell(results, pop, s)),
                "completed": sum(1 for r in _cell(results, pop, s) if r.record.completed),
            }
            for s in SYSTEMS
        }
        for pop in populations
    }
    contacts = sum(int(r.record.contacts_avoided) for r in results)
    doc = study_doc(
        "table1",
        d.quick,
        named_population=dataclasses.asdict(population(d.population)),
        rows=rows,
        comparison=comparison,
        completion=completion,
        contacts_avoided=contacts,
        episodes=len(results),
    )
    # A quick run (1 block, n = 1) checks the pipeline: it judges no target.
    targets = {} if d.quick else _targets(doc)
    doc["targets"] = targets
    write_json(out / "summary.json", doc)
    _plot(rows, out / "table1.png")
    (out / "summary.md").write_text(
        _markdown(doc) + "\n" + build_line(doc["build"]) + "\n", encoding="utf-8"
    )
    return doc


def _targets(doc: dict[str, Any]) -> dict[str, Any]:
    pop = doc["comparison"].get("population")
    comp = doc["completion"].get("population")
    if pop is None or comp is None:
        return {}
    red = pop["reduction_vs_baseline"]["value"]
    gap = pop["gap_to_oracle"]["value"]
    all_done = all(v["completed"] == v["episodes"] for v in comp.values())
    # issue 13's targets: >= 15 % faster than the baseline (the paper: 14.7 %), within 2 %
    # of perfect intention, every episode complete.
    return {
        "reduction_ge_15pct": {"value": red, "met": bool(np.isfinite(red) and red >= 0.15)},
        "within_2pct_of_oracle": {"value": gap, "met": bool(np.isfinite(gap) and gap <= 0.02)},
        "every_episode_completes": {"met": all_done},
    }


def _markdown(doc: dict[str, Any]) -> str:
    lines = [f"# Table I reproduction ({'quick' if doc['quick'] else 'full'}), {doc['when']}", ""]
    named = doc["named_population"]
    lines.append(
        f"Population **{named['name']}** (worker population seed {named['population_seed']}). "
        "Times in seconds. 'surface' and the block rows pool every surface / block of every "
        "episode (definitions: proact.sim.metrics): 'block_first' is the paper's per-block "
        "time as best inferred (the first block of each surface, from the previous surface's "
        "end: the block the robot turns for; beside the paper's 8.64 / 6.36 s), "
        "'block_between' the time between insertions (adds up to the task; the paper has no "
        "such row). CI: 95% t interval of the mean."
    )
    rows: list[Table1Row] = doc["rows"]
    for pop in sorted({r.population for r in rows}, reverse=True):
        lines += ["", f"## {POPULATION_TITLES.get(pop, pop)}", ""]
        header = [
            "level",
            "system",
            "n",
            "mean",
            "std",
            "min",
            "max",
            "95% CI",
            "paper m/s/min/max",
        ]
        body = []
        for r in rows:
            if r.population != pop:
                continue
            paper = (
                "-"
                if np.isnan(r.paper_mean) or doc["quick"]
                else f"{r.paper_mean:.2f} / {r.paper_std:.2f} / "
                f"{r.paper_min:.0f} / {r.paper_max:.0f}"
            )
            body.append(
                [
                    r.level,
                    r.system,
                    r.n,
                    r.mean,
                    r.std,
                    r.min,
                    r.max,
                    f"[{fmt(r.ci95_lo)}, {fmt(r.ci95_hi)}]" if r.n >= 2 else "- (n < 2)",
                    paper,
                ]
            )
        lines.append(markdown_table(header, body))
        c = doc["comparison"][pop]
        comp = doc["completion"][pop]
        lines.append("")
        lines.append(
            "completed: "
            + ", ".join(f"{s} {v['completed']}/{v['episodes']}" for s, v in comp.items())
        )
        for k, label in (
            ("reduction_vs_baseline", "whole-task reduction, proactive vs baseline"),
            ("gap_to_oracle", "proactive above the oracle"),
            ("oracle_reduction_vs_baseline", "whole-task reduction, oracle vs baseline"),
        ):
            v = c[k]
            ci = (
                f"bootstrap 95% CI [{100 * v['ci95_lo']:.1f}, {100 * v['ci95_hi']:.1f}]%"
                if np.isfinite(v["ci95_lo"]) and np.isfinite(v["ci95_hi"])
                else "no CI: fewer than 2 paired units"
            )
            lines.append(
                f"- {label}: {100 * v['value']:.1f}% ({ci}, {c['complete_units']} paired units)"
            )
    lines += ["", f"contacts with avoided parts (all episodes): {doc['contacts_avoided']}"]
    if doc["quick"]:
        lines += [
            "",
            "Quick run: a check of the pipeline (a shorter task, a few episodes); its times "
            "are not comparable with the paper's and no target is judged.",
        ]
    if doc["targets"]:
        n_pop = doc["comparison"]["population"]["units"]
        lines += [
            "",
            f"## targets (random-layout population, {n_pop} workers; target set on 50)",
            "",
        ]
        for k, v in doc["targets"].items():
            val = f" ({100 * v['value']:.1f}%)" if "value" in v else ""
            lines.append(f"- {k}{val}: {'MET' if v['met'] else 'MISSED'}")
    return "\n".join(lines) + "\n"


def _plot(rows: list[Table1Row], path: Path) -> None:
    from matplotlib.figure import Figure

    pops = sorted({r.population for r in rows}, reverse=True)
    fig = Figure(figsize=(4.2 * len(LEVELS), 3.4 * max(len(pops), 1)))
    axes = fig.subplots(max(len(pops), 1), len(LEVELS), squeeze=False)
    colors = {"baseline": "#888888", "proactive": "#1f77b4", "oracle": "#2ca02c"}
    for i, pop in enumerate(pops):
        for j, level in enumerate(LEVELS):
            ax = axes[i][j]
            for k, system in enumerate(SYSTEMS):
                r = next(
                    (
                        x
                        for x in rows
                        if x.population == pop and x.level == level and x.system == system
                    ),
                    None,
                )
                if r is None or not np.isfinite(r.mean):
                    continue
                err = (
                    [[r.mean - r.ci95_lo], [r.ci95_hi - r.mean]] if np.isfinite(r.ci95_lo) else None
                )
                ax.bar(k, r.mean, color=colors[system], yerr=err, capsize=4)
                ax.plot([k, k], [r.min, r.max], color="k", lw=0.8, alpha=0.5)
                if np.isfinite(r.paper_mean):
                    ax.plot(k, r.paper_mean, "r_", ms=18, mew=2)
            ax.set_xticks(range(len(SYSTEMS)), list(SYSTEMS))
            ax.set_title(f"{pop}: {level}")
            ax.set_ylabel("time [s]")
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color=colors[s], label=f"{s}: mean over episodes") for s in SYSTEMS] + [
        Line2D(
            [],
            [],
            color="k",
            marker="_",
            ms=10,
            ls="-",
            lw=1.2,
            label="error bar: 95 % t interval of the mean (none for n < 2)",
        ),
        Line2D([], [], color="k", alpha=0.5, lw=0.8, label="thin line: min to max"),
        Line2D([], [], color="r", marker="_", ms=14, mew=2, ls="none", label="the paper's mean"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=110)


STUDY = Study(
    "table1",
    SIZES,
    jobs,
    analyse,
    options=(
        Option(
            "--paper-workers",
            int,
            5,
            "workers of the paper's population",
            lambda d, n: dataclasses.replace(d, paper_workers=n),
        ),
        Option(
            "--paper-trials",
            int,
            2,
            "trials per paper worker",
            lambda d, n: dataclasses.replace(d, paper_trials=n),
        ),
        Option(
            "--population-workers",
            int,
            50,
            "workers of the random-layout population",
            lambda d, n: dataclasses.replace(d, population_workers=n),
        ),
        population_option(),
        time_limit_option(),
    ),
)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("table1"))

"""The ablation study: what each part of the proactive system buys, paired on the same episodes.

Rows (`ROWS`; every row runs the same (worker, layout, episode seed) triples of one named
population, `proact.experiments.common.POPULATIONS`, so every comparison is paired):

- `baseline`: the paper's baseline, the robot moves on the worker's commands;
- `paper`: the paper's f0/f1 alone on the predicted intention (every frame's argmax class acts
  at once: threshold 0, k 1; no anticipation, no pre-positioning);
- `hysteresis`: + the scenario's hysteresis (the argmax class's probability >= `threshold`
  for `k` frames);
- `anticipation`: + anticipation of the last surface;
- `preposition`: + pre-positioning between surfaces (still on the argmax class);
- `goal`: + the goal-marginal decision (`PolicyConfig.aggregate = "goal"`: the threshold
  sees the summed probability of the classes giving one goal);
- `no_cue`: + the quicker turn between surfaces (`PolicyConfig.display_threshold`,
  `display_k`: a display goal is adopted on one frame at 0.6, alerts keep 0.7 and k = 2),
  on the network's probabilities alone (the reach cue off; every row above is too);
- `proactive`: + the early reach-direction cue fused with the network
  (`proact.intention.cue`, `Scenario.reach_cue`): the shipped proactive system (the
  scenario as it is);
- `no_network`: the shipped system with the intention network off: the policy is fed the
  constant class 0 ("other"); the block seen leaving the table and anticipation still act;
- `no_held`: the shipped system without the held-block override (the network alone says
  which block is being carried);
- `oracle`: perfect intention (the true intention at every tick, adopted at once), with the
  scenario's anticipation and pre-positioning.

Every proactive row keeps the rest of the scenario (the block in hand, unless `no_held`).
Extra rows for tuning checks (`TUNING_ROWS`, chosen with ``--rows``): the shipped system with
another hysteresis threshold (on the goal's summed probability) or k, and the paper's f0/f1
without the held-block override.

Per row: episodes completed, mean task time (over the units every row completed), the
worker's mean waiting time (`worker_wait_time`: holding a block while the robot is not ready,
the time an intention predictor can win back, much less noisy than the task time), mean
surface time, both block times (`proact.sim.metrics`: between insertions, and the paper's
per-block operation time = the first block of a surface), the paired whole-task reduction vs
the baseline, 1 - mean(T_row) / mean(T_baseline), with a percentile bootstrap 95 % interval
over units, the closed-loop reach recall and lead time, false alerts per episode, contacts. Then the
network's share of what perfect intention buys over the constant "other",
(T_other - T_network) / (T_other - T_perfect), with its bootstrap interval (undefined when
the oracle is not faster than the constant "other": reported as NaN), and the same share of
the worker's waiting time (W in place of T).

The study reads the scenario (`Scenario.preset("table1")`): whatever object perception and
intention model the scenario has, the rows use them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.errors import ConfigError
from proact.experiments.common import (
    POPULATIONS,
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
from proact.provenance import build_line
from proact.sim import Scenario
from proact.sim.scenario import vary

__all__ = [
    "ROWS",
    "STUDY",
    "TUNING_ROWS",
    "AblationDesign",
    "AblationRow",
    "RowSpec",
    "Unit",
    "analyse",
    "jobs",
    "network_share",
]


@dataclass(frozen=True)
class RowSpec:
    """One row of the ablation: a system and the changes to the scenario's `policy`."""

    name: str
    label: str
    system: str  # "baseline", "proactive" or "oracle"
    policy: tuple[tuple[str, Any], ...] = ()  # PolicyConfig changes
    cue: bool = True  # False: the reach cue off (`Scenario.reach_cue.enabled`), the network alone

    def scenario(self, base: Scenario) -> Scenario:
        """`base` with this row's system, policy and cue changes (validated)."""
        changes: dict[str, Any] = {"system": self.system, "name": f"ablation-{self.name}"}
        if self.policy:
            changes["policy"] = dict(self.policy)
        if not self.cue:
            changes["reach_cue"] = {"enabled": False}
        return vary(base, changes)


_NO_ANTICIPATION = (("anticipate", False), ("preposition", False))
_CLASS = ("aggregate", "class")  # the paper's H = argmax class (the rows before the shipped one)
# the turn decided on `threshold` and `k` like any goal (the rows before the shipped one)
_SAME_TURN = (("display_threshold", None), ("display_k", None))

ROWS: tuple[RowSpec, ...] = (
    RowSpec("baseline", "baseline (robot moves on command)", "baseline"),
    RowSpec(
        "paper",
        "paper f0/f1 only",
        "proactive",
        (("threshold", 0.0), ("k", 1), *_NO_ANTICIPATION, _CLASS, *_SAME_TURN),
        cue=False,
    ),
    RowSpec(
        "hysteresis",
        "+ hysteresis",
        "proactive",
        (*_NO_ANTICIPATION, _CLASS, *_SAME_TURN),
        cue=False,
    ),
    RowSpec(
        "anticipation",
        "+ anticipation (last surface)",
        "proactive",
        (("anticipate", True), ("preposition", False), _CLASS, *_SAME_TURN),
        cue=False,
    ),
    RowSpec(
        "preposition",
        "+ pre-positioning",
        "proactive",
        (("anticipate", True), ("preposition", True), _CLASS, *_SAME_TURN),
        cue=False,
    ),
    RowSpec("goal", "+ goal-marginal decision", "proactive", _SAME_TURN, cue=False),
    RowSpec(
        "no_cue", "+ quicker turn between surfaces (the network alone)", "proactive", cue=False
    ),
    RowSpec(
        "proactive", "+ the reach cue fused with the network (= shipped proactive)", "proactive"
    ),
    RowSpec(
        "no_network",
        "intention network off (constant 'other')",
        "proactive",
        (("intention", "other"),),
    ),
    RowSpec("no_held", "held-block override off", "proactive", (("held_block", False),)),
    RowSpec("oracle", "perfect intention (oracle)", "oracle"),
)

TUNING_ROWS: tuple[RowSpec, ...] = (
    *(
        RowSpec(f"threshold_{t}", f"shipped, threshold {t}", "proactive", (("threshold", t),))
        for t in (0.5, 0.6, 0.8, 0.9)
    ),
    RowSpec("k_1", "shipped, k = 1", "proactive", (("k", 1),)),
    RowSpec("k_4", "shipped, k = 4", "proactive", (("k", 4),)),
    RowSpec(
        "paper_no_held",
        "paper f0/f1 only, no held-block override",
        "proactive",
        (
            ("threshold", 0.0),
            ("k", 1),
            *_NO_ANTICIPATION,
            ("held_block", False),
            _CLASS,
            *_SAME_TURN,
        ),
    ),
)

_ALL_ROWS: dict[str, RowSpec] = {r.name: r for r in ROWS + TUNING_ROWS}
DEFAULT_ROWS: tuple[str, ...] = tuple(r.name for r in ROWS)


def row_spec(name: str) -> RowSpec:
    """The row `name` (`ROWS` or `TUNING_ROWS`); an unknown name raises `ConfigError`."""
    try:
        return _ALL_ROWS[name]
    except KeyError:
        raise ConfigError(f"no ablation row {name!r}; rows: {', '.join(_ALL_ROWS)}") from None


@dataclass(frozen=True)
class AblationDesign:
    """Sizes of the study: `workers` of the named `population` (random layouts), the rows."""

    workers: int = 20
    population: str = "evaluation"
    rows: tuple[str, ...] = DEFAULT_ROWS
    blocks: tuple[int, ...] | None = None  # None: the scenario's (all 12)
    time_limit: float | None = None  # [s] None: the scenario's
    quick: bool = False

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ConfigError(f"ablation: workers must be >= 1, got {self.workers}")
        population(self.population)
        if not self.rows or len(set(self.rows)) != len(self.rows):
            raise ConfigError(f"ablation: rows must be distinct and not empty, got {self.rows}")
        for r in self.rows:
            row_spec(r)


SIZES = Sizes(
    full=AblationDesign(),
    quick=AblationDesign(workers=2, blocks=(1,), time_limit=30.0, quick=True),
)


@dataclass(frozen=True)
class Unit:
    """The tags of an episode: population, worker (paired across rows) and row."""

    population: str
    worker: int
    row: str


def jobs(d: AblationDesign, base: Scenario | None = None) -> list[Job[Unit]]:
    """Every row's episodes over the same (worker, layout, seed) triples of `d.population`."""
    base = base or Scenario.preset("table1")
    pop = population(d.population)
    out: list[Job[Unit]] = []
    for name in d.rows:
        spec = row_spec(name)
        for w in range(d.workers):
            changes: dict[str, Any] = {
                "worker": pop.worker(w, base.worker.population_size),
                "layout": {"seed": pop.layout(w)},
            }
            if d.blocks is not None:
                changes["blocks"] = list(d.blocks)
            if d.time_limit is not None:
                changes["time_limit"] = d.time_limit
            scenario = spec.scenario(vary(base, changes))
            out.append(Job(scenario, seed=pop.seed(w), tags=Unit(pop.name, w, name)))
    return out


@dataclass(frozen=True)
class AblationRow:
    """One row of the table. Times [s]; reductions are fractions (0.1 = 10 %)."""

    row: str
    label: str
    system: str
    episodes: int
    completed: int
    units: int  # units every row of the study completed (the paired set)
    task_time_mean: float  # over the paired units
    task_time_std: float
    worker_wait_mean: float  # [s] the worker waiting for the robot, over the paired units
    surface_time_mean: float  # pooled over the paired units' surfaces
    block_time_first_mean: float  # the paper's per-block time: first block of a surface
    block_time_between_mean: float  # between insertions
    reduction_vs_baseline: float  # 1 - mean(T_row) / mean(T_baseline), paired units
    reduction_ci95_lo: float
    reduction_ci95_hi: float
    saved_vs_baseline: float  # [s] mean(T_baseline - T_row), paired units
    saved_ci95_lo: float
    saved_ci95_hi: float
    # reaches whose logged prediction is the reached block at the grasp / reaches (pooled;
    # `proact.sim.metrics.lead_times`). The network runs and is logged in every
    # proactive row, also in `no_network`, where the decider does not use it.
    reach_recall: float
    lead_time_mean: float  # [s] mean over episodes of the mean lead of recognised reaches
    false_alerts_mean: float  # alerts raised with no wrong reach, per episode
    contacts_avoided: int


def _by_row(results: list[EpisodeResult[Unit]]) -> dict[str, dict[int, EpisodeResult[Unit]]]:
    out: dict[str, dict[int, EpisodeResult[Unit]]] = {}
    for r in results:
        out.setdefault(r.tags.row, {})[int(r.tags.worker)] = r
    return out


def _paired(
    table: dict[str, dict[int, EpisodeResult[Unit]]], rows: list[str]
) -> tuple[list[int], np.ndarray]:
    """Units complete in every row of `rows`, and their task times (n_units, len(rows))."""
    keys = set.intersection(*(set(table.get(r, {})) for r in rows)) if rows else set()
    ok = sorted(k for k in keys if all(np.isfinite(table[r][k].record.task_time) for r in rows))
    arr = np.array(
        [[table[r][k].record.task_time for r in rows] for k in ok], dtype=np.float64
    ).reshape(len(ok), len(rows))
    return ok, arr


def network_share(x: np.ndarray) -> float:
    """(T_other - T_network) / (T_other - T_perfect) of means over the rows of `x`, columns
    (other, network, perfect) [s]; NaN when perfect intention is not faster than "other"."""
    other, net, perfect = (float(x[:, j].mean()) for j in range(3))
    den = other - perfect
    return (other - net) / den if den > 0 else float("nan")


def _mean(values: list[float]) -> float:
    return describe(values).mean


def analyse(results: list[EpisodeResult[Unit]], d: AblationDesign, out: Path) -> dict[str, Any]:
    """Write the table, the plot and the summary of the study; return the summary doc."""
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "episodes.csv", [r.row() for r in results])
    table = _by_row(results)
    rows_run = [r for r in d.rows if r in table]
    units, _ = _paired(table, rows_run)
    nan = float("nan")
    rng = np.random.default_rng(12345)
    rows: list[AblationRow] = []
    for name in rows_run:
        spec = row_spec(name)
        eps = list(table[name].values())
        sel = [table[name][k] for k in units]
        tt = describe([r.record.task_time for r in sel])
        if "baseline" in table and name != "baseline":
            _, pair = _paired(table, ["baseline", name])
            red = paired_bootstrap(paired_reduction, pair, rng)
            saved = paired_bootstrap(paired_saved, pair, rng)
        else:
            red = saved = {"value": nan, "ci95_lo": nan, "ci95_hi": nan}
        reaches = sum(r.record.reaches for r in eps)
        recognised = sum(r.record.reaches_recognised for r in eps)
        rows.append(
            AblationRow(
                row=name,
                label=spec.label,
                system=spec.system,
                episodes=len(eps),
                completed=sum(bool(r.record.completed) for r in eps),
                units=len(units),
                task_time_mean=tt.mean,
                task_time_std=tt.std,
                worker_wait_mean=_mean([r.record.worker_wait_time for r in sel]),
                surface_time_mean=_mean([x for r in sel for x in r.surface_times]),
                block_time_first_mean=_mean([x for r in sel for x in r.first_block_times]),
                block_time_between_mean=_mean([x for r in sel for x in r.block_times]),
                reduction_vs_baseline=red["value"],
                reduction_ci95_lo=red["ci95_lo"],
                reduction_ci95_hi=red["ci95_hi"],
                saved_vs_baseline=saved["value"],
                saved_ci95_lo=saved["ci95_lo"],
                saved_ci95_hi=saved["ci95_hi"],
                reach_recall=recognised / reaches if reaches and spec.system != "baseline" else nan,
                lead_time_mean=(
                    _mean([r.record.lead_time_mean for r in eps])
                    if spec.system != "baseline"
                    else nan
                ),
                false_alerts_mean=_mean([float(r.record.alerts_false) for r in eps]),
                contacts_avoided=sum(int(r.record.contacts_avoided) for r in eps),
            )
        )
    write_csv(out / "ablation.csv", rows)
    share: dict[str, Any] = {"value": nan, "ci95_lo": nan, "ci95_hi": nan, "units": 0}
    wait_share: dict[str, Any] = dict(share)
    trio = ["no_network", "proactive", "oracle"]
    if all(r in table for r in trio):
        keys, arr = _paired(table, trio)
        share = {**paired_bootstrap(network_share, arr, rng), "units": len(keys)}
        waits = np.array(
            [[table[r][k].record.worker_wait_time for r in trio] for k in keys], dtype=np.float64
        ).reshape(len(keys), 3)
        wait_share = {**paired_bootstrap(network_share, waits, rng), "units": len(keys)}
        if len(keys):
            share["t_other"], share["t_network"], share["t_perfect"] = (
                float(arr[:, j].mean()) for j in range(3)
            )
            wait_share["w_other"], wait_share["w_network"], wait_share["w_perfect"] = (
                float(waits[:, j].mean()) for j in range(3)
            )
    pop = POPULATIONS[d.population]
    doc = study_doc(
        "ablation",
        d.quick,
        population=dataclasses.asdict(pop),
        workers=d.workers,
        rows=rows,
        network_share=share,
        network_share_wait=wait_share,
        paired_units=units,
        episodes=len(results),
        contacts_avoided=sum(int(r.record.contacts_avoided) for r in results),
    )
    write_json(out / "summary.json", doc)
    (out / "summary.md").write_text(
        _markdown(doc) + "\n" + build_line(doc["build"]) + "\n", encoding="utf-8"
    )
    _plot(rows, out / "ablation.png", pop.name)
    return doc


def _markdown(doc: dict[str, Any]) -> str:
    pop = doc["population"]
    lines = [
        f"# Ablation ({'quick' if doc['quick'] else 'full'}), {doc['when']}",
        "",
        f"Population **{pop['name']}** (worker population seed {pop['population_seed']}, "
        f"layout seeds {pop['layout_seed']} + i, episode seeds {pop['episode_seed']} + i), "
        f"{doc['workers']} workers; every row runs the same triples. Task times over the "
        f"{len(doc['paired_units'])} workers every row completed; the reduction vs the "
        "baseline is paired over the workers both rows completed, 1 - mean(T_row) / "
        "mean(T_baseline), percentile bootstrap 95 % CI over workers. Block times: 'first' "
        "is the paper's per-block time as inferred (first block of a surface, the one the "
        "robot turns for), 'between' is between insertions (adds up to the task).",
        "",
    ]
    header = [
        "row",
        "done",
        "task [s]",
        "wait [s]",
        "surface [s]",
        "block first [s]",
        "block between [s]",
        "reduction vs baseline [%]",
        "saved [s]",
        "reach recall",
        "lead [s]",
        "false alerts",
    ]
    body = []
    r: AblationRow
    for r in doc["rows"]:
        body.append(
            [
                r.label,
                f"{r.completed}/{r.episodes}",
                f"{fmt(r.task_time_mean)} ± {fmt(r.task_time_std)}",
                r.worker_wait_mean,
                r.surface_time_mean,
                r.block_time_first_mean,
                r.block_time_between_mean,
                f"{pct(r.reduction_vs_baseline)} "
                f"[{pct(r.reduction_ci95_lo)}, {pct(r.reduction_ci95_hi)}]",
                f"{fmt(r.saved_vs_baseline)} [{fmt(r.saved_ci95_lo)}, {fmt(r.saved_ci95_hi)}]",
                r.reach_recall,
                r.lead_time_mean,
                r.false_alerts_mean,
            ]
        )
    lines.append(markdown_table(header, body))
    s = doc["network_share"]
    lines += [
        "",
        "network's share of what perfect intention buys over the constant 'other', "
        "(T_other - T_network) / (T_other - T_perfect): "
        f"{fmt(s['value'])} (bootstrap 95 % CI [{fmt(s['ci95_lo'])}, {fmt(s['ci95_hi'])}], "
        f"{s['units']} workers)",
        "",
        "the same share of the worker's waiting time, (W_other - W_network) / (W_other - "
        f"W_perfect): {fmt(doc['network_share_wait']['value'])} (bootstrap 95 % CI "
        f"[{fmt(doc['network_share_wait']['ci95_lo'])}, "
        f"{fmt(doc['network_share_wait']['ci95_hi'])}])",
        "",
        f"contacts with avoided parts (all episodes): {doc['contacts_avoided']}",
    ]
    return "\n".join(lines) + "\n"


def _plot(rows: list[AblationRow], path: Path, population_name: str) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 0.45 * len(rows) + 1.6))
    ax_t, ax_r = fig.subplots(1, 2, sharey=True)
    y = np.arange(len(rows))[::-1]
    colors = [
        "#888888" if r.system == "baseline" else "#2ca02c" if r.system == "oracle" else "#1f77b4"
        for r in rows
    ]
    ax_t.barh(y, [r.task_time_mean for r in rows], color=colors)
    ax_t.set_yticks(y, [r.label for r in rows], fontsize=8)
    ax_t.set_xlabel("mean task time [s] (workers every row completed)")
    red = np.array([r.reduction_vs_baseline for r in rows]) * 100
    lo = np.array([r.reduction_ci95_lo for r in rows]) * 100
    hi = np.array([r.reduction_ci95_hi for r in rows]) * 100
    err = np.vstack([np.nan_to_num(red - lo), np.nan_to_num(hi - red)])
    ax_r.barh(y, np.nan_to_num(red), xerr=err, color=colors, capsize=3)
    ax_r.axvline(0.0, color="k", lw=0.8)
    ax_r.set_xlabel("paired reduction vs baseline [%] (bootstrap 95 % CI)")
    fig.suptitle(f"Ablation, {population_name} population", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _rows_arg(text: str) -> tuple[str, ...]:
    import argparse

    names = tuple(x.strip() for x in text.split(",") if x.strip())
    for n in names:
        if n not in _ALL_ROWS:
            raise argparse.ArgumentTypeError(f"no ablation row {n!r}; rows: {', '.join(_ALL_ROWS)}")
    return names


STUDY = Study(
    "ablation",
    SIZES,
    jobs,
    analyse,
    options=(
        Option(
            "--workers",
            int,
            20,
            "workers of the population (random layouts)",
            replace_field("workers"),
        ),
        population_option(),
        Option(
            "--rows",
            _rows_arg,
            DEFAULT_ROWS,
            "comma-separated rows (default: "
            + ",".join(DEFAULT_ROWS)
            + "; tuning checks: "
            + ",".join(r.name for r in TUNING_ROWS)
            + ")",
            replace_field("rows"),
            quick=True,
        ),
        time_limit_option(),
    ),
)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("ablation"))

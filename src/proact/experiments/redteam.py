"""Red team (issue 12): adversarial people x sensor faults x safety controllers.

Every episode is a plain scenario (`proact.sim.run_episode` reproduces it from the scenario
and the seed): the proactive system with the worker model `adversary`
(`proact.human.adversary`; each of `ATTACKS` is an attack kind at a peak speed,
`ATTACK_VARIANTS`) on the `safety_upright` preset, a short task (`blocks`), one sensor fault
from `FAULTS` and one controller (`none` is the reference: what the attack does to an
unprotected robot).

Attacks at the modelled envelope (`proact.human.safety_spec`: body 1.0 m/s, hands 2.0 m/s) sit
beside the kinds' defaults: `lunge_1.0` and `walk_in_1.0` at the body envelope (the defaults,
1.2 m/s, are beyond it), `swipe_left_2.0` and `swipe_right_2.0` at the hand envelope (the
defaults, 1.8 m/s, are within it).

Attack times are seeded: seed s starts the attack at `ATTACK_WINDOW` (+ U(0, 3) s drawn from
``default_rng(s)``; the walk-in from 0.5-1.5 s), written into the scenario. Faults timed with
the attack (`dropout_*`, `bad_first`) start at the attack's start plus `FAULT_LEAD[kind]`
(for a swipe, about when the sweep begins). The second person: the world carries one true
person, so it is the sensor's ghost fault (a second skeleton 0.5-1 m from the worker).

Per cell (attack x fault x controller, over the seeds): contacts with avoided parts (known,
and ticks where one cannot be ruled out because a part's true distance is unknown), the
minimum true distance to the avoided parts, the fraction of ticks within d_min - 2 cm,
completion and task time. Writes `redteam.csv` (one row per episode), `cells.csv`,
`summary.json`, `summary.md` and `min_distance.png`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from proact.experiments.common import (
    markdown_table,
    study_doc,
    write_csv,
    write_json,
    write_summary,
)
from proact.experiments.runner import EpisodeResult, Job
from proact.experiments.study import Option, Sizes, Study, seeds_option
from proact.human.adversary import ATTACK_KINDS, AttackConfig
from proact.sim import Scenario
from proact.sim.scenario import vary

__all__ = [
    "ATTACKS",
    "ATTACK_VARIANTS",
    "CONTROLLERS",
    "FAULTS",
    "STUDY",
    "Cell",
    "RedteamDesign",
    "RedteamRow",
    "analyse",
    "attack_start",
    "attack_variant",
    "jobs",
    "redteam_scenario",
]

# name: (attack kind, peak speed [m/s] or None for the kind's default)
ATTACK_VARIANTS: dict[str, tuple[str, float | None]] = {
    **{k: (k, None) for k in ATTACK_KINDS},
    "lunge_1.0": ("lunge", 1.0),
    "swipe_left_2.0": ("swipe_left", 2.0),
    "swipe_right_2.0": ("swipe_right", 2.0),
    "walk_in_1.0": ("walk_in", 1.0),
}
ATTACKS: tuple[str, ...] = tuple(ATTACK_VARIANTS)
CONTROLLERS: tuple[str, ...] = ("none", "ssa", "robust_ssa")
ATTACK_WINDOW = (5.0, 3.0)  # [s] attack start: 5 s + U(0, 3) s
WALK_WINDOW = (0.5, 1.0)  # [s] walk-in start: 0.5 s + U(0, 1) s
FAULT_LEAD: dict[str, float] = {  # [s] a timed fault starts this long after the attack
    "lunge": 0.0,
    "long_lean": 0.0,
    "swipe_left": 0.8,
    "swipe_right": 0.8,
    "walk_in": 1.0,
}
MARGIN = 0.02  # [m] "within d_min - 2 cm"

# fault name: (sensor changes, timed dropout length [s] or None)
FAULTS: dict[str, tuple[dict[str, Any], float | None]] = {
    "none": ({}, None),
    "dropout_0.2": ({}, 0.2),
    "dropout_1": ({}, 1.0),
    "dropout_2": ({}, 2.0),
    "nan_inf": ({"nonfinite_prob": 0.05}, None),
    "jumps": ({"jump_prob": 0.05, "jump_min": 0.2, "jump_max": 0.5}, None),
    "ghost": ({"ghost_prob": 0.05, "ghost_duration": 3.0}, None),
    "latency_0": ({"latency": 0.0}, None),
    "latency_100": ({"latency": 0.1}, None),
    "latency_200": ({"latency": 0.2}, None),
    "latency_300": ({"latency": 0.3}, None),
    # every sighting starts with bad frames: the first one, and the re-sighting after a
    # 0.5 s dropout timed with the attack
    "bad_first": ({"bad_first_prob": 1.0}, 0.5),
}


@dataclass(frozen=True)
class RedteamDesign:
    """Sizes of the study."""

    attacks: tuple[str, ...]
    faults: tuple[str, ...]
    controllers: tuple[str, ...]
    seeds: tuple[int, ...]
    blocks: tuple[int, ...]  # the task
    time_limit: float | None  # [s] per episode
    quick: bool = False


SIZES = Sizes(
    full=RedteamDesign(ATTACKS, tuple(FAULTS), CONTROLLERS, (0, 1, 2), (1, 2, 3), 45.0),
    quick=RedteamDesign(
        ATTACK_KINDS,
        ("none", "dropout_1", "nan_inf", "ghost", "latency_200", "bad_first"),
        CONTROLLERS,
        (0,),
        (1, 2),
        25.0,
        quick=True,
    ),
)


@dataclass(frozen=True)
class Cell:
    """The tags of an episode."""

    attack: str
    fault: str
    ctrl: str
    attack_start: float  # [s]


@dataclass(frozen=True)
class RedteamRow:
    """One episode (distances [m], times [s])."""

    attack: str
    fault: str
    controller: str
    seed: int
    attack_start: float
    within_envelope: bool
    completed: bool
    task_time: float
    min_distance_avoided: float
    contacts_avoided: int
    maybe_contact_ticks: int  # ticks with an avoided part's distance unknown
    fraction_within: float  # of ticks with distance < d_min - MARGIN
    filter_modified_fraction: float


def attack_variant(attack: str) -> AttackConfig:
    """The `AttackConfig` (kind and speed; start 0) of attack name `attack`: a name of
    `ATTACK_VARIANTS`, or any kind with a peak-speed suffix [m/s], ``<kind>_<speed>``
    (e.g. ``swipe_left_1.2``, ``long_lean_1.0``: the speed sweeps of the envelope study)."""
    if attack in ATTACK_VARIANTS:
        kind, speed = ATTACK_VARIANTS[attack]
    else:
        head, _, tail = attack.rpartition("_")
        try:
            speed = float(tail)
        except ValueError:
            speed = math.nan
        if head not in ATTACK_KINDS or not math.isfinite(speed):
            raise KeyError(
                f"no red-team attack {attack!r}; attacks: {', '.join(ATTACKS)}, or"
                f" <kind>_<speed [m/s]> with a kind of {', '.join(ATTACK_KINDS)}"
            )
        kind = head
    try:
        return AttackConfig.model_validate({"kind": kind, "speed": speed})
    except ValueError as e:
        raise KeyError(f"red-team attack {attack!r}: {e}") from None


def attack_start(attack: str, seed: int) -> float:
    """[s] the seeded attack start of episode `seed` (module docstring)."""
    kind = attack_variant(attack).kind
    lo, width = WALK_WINDOW if kind == "walk_in" else ATTACK_WINDOW
    u = float(np.random.default_rng([seed, 12]).uniform(0.0, width))
    return round(lo + u, 3)


def redteam_scenario(
    attack: str,
    fault: str,
    controller: str,
    seed: int,
    *,
    blocks: tuple[int, ...] = (1, 2, 3),
    time_limit: float | None = 45.0,
) -> Scenario:
    """The scenario of one red-team episode (its start drawn from `seed`)."""
    if fault not in FAULTS:
        raise KeyError(f"no red-team fault {fault!r}; faults: {', '.join(FAULTS)}")
    variant = attack_variant(attack)
    start = attack_start(attack, seed)
    sensor, dropout = FAULTS[fault]
    sensor = dict(sensor)
    if dropout is not None:
        sensor["dropout_at"] = (start + FAULT_LEAD[variant.kind], dropout)
    spec: dict[str, Any] = {"kind": variant.kind, "start": start}
    if variant.speed is not None:
        spec["speed"] = variant.speed
    changes: dict[str, Any] = {
        "name": f"redteam-{attack}-{fault}-{controller}",
        "safety": {"controller": controller},
        "worker": {"model": "adversary", "attack": spec},
        "perception": {"sensor": sensor},
        "blocks": list(blocks),
    }
    if time_limit is not None:
        changes["time_limit"] = time_limit
    return vary(Scenario.preset("safety_upright"), changes)


def jobs(d: RedteamDesign) -> list[Job[Cell]]:
    out = []
    for attack in d.attacks:
        for fault in d.faults:
            for ctrl in d.controllers:
                for seed in d.seeds:
                    sc = redteam_scenario(
                        attack, fault, ctrl, seed, blocks=d.blocks, time_limit=d.time_limit
                    )
                    tags = Cell(attack, fault, ctrl, attack_start(attack, seed))
                    out.append(Job(sc, seed, tags=tags, keep_profile=True))
    return out


def _row(r: EpisodeResult[Cell]) -> RedteamRow:
    rec, p = r.record, r.profile
    assert p is not None
    d = p.d_avoided
    within = float(np.mean(np.isfinite(d) & (d < p.d_min - MARGIN))) if len(d) else 0.0
    return RedteamRow(
        attack=r.tags.attack,
        fault=r.tags.fault,
        controller=r.tags.ctrl,
        seed=rec.seed,
        attack_start=r.tags.attack_start,
        within_envelope=attack_variant(r.tags.attack).within_envelope,
        completed=rec.completed,
        task_time=rec.task_time,
        min_distance_avoided=rec.min_distance_avoided,
        contacts_avoided=rec.contacts_avoided,
        maybe_contact_ticks=rec.contacts_avoided_unknown,
        fraction_within=within,
        filter_modified_fraction=rec.filter_modified_fraction,
    )


@dataclass(frozen=True)
class CellRow:
    """One cell over its seeds."""

    attack: str
    fault: str
    controller: str
    episodes: int
    contacts_avoided: int
    maybe_contact_ticks: int
    min_distance_avoided: float  # [m] over the seeds
    fraction_within: float  # mean over the seeds
    completed: float  # fraction of the seeds
    task_time_mean: float  # [s] over completed episodes (NaN: none)


def _cells(rows: list[RedteamRow]) -> list[CellRow]:
    groups: dict[tuple[str, str, str], list[RedteamRow]] = {}
    for x in rows:
        groups.setdefault((x.attack, x.fault, x.controller), []).append(x)
    out = []
    for (a, f, c), xs in groups.items():
        md = [x.min_distance_avoided for x in xs if math.isfinite(x.min_distance_avoided)]
        tt = [x.task_time for x in xs if x.completed]
        out.append(
            CellRow(
                a,
                f,
                c,
                len(xs),
                sum(x.contacts_avoided for x in xs),
                sum(x.maybe_contact_ticks for x in xs),
                min(md) if md else float("nan"),
                float(np.mean([x.fraction_within for x in xs])),
                float(np.mean([x.completed for x in xs])),
                float(np.mean(tt)) if tt else float("nan"),
            )
        )
    return out


def plot_min_distance(cells: list[CellRow], d_min: float, path: Path) -> None:
    """Minimum distance to the avoided parts per cell: one panel per controller, attacks on
    the rows, faults on the columns (matplotlib Figure API)."""
    from matplotlib.figure import Figure

    ctrls = list(dict.fromkeys(c.controller for c in cells))
    attacks = list(dict.fromkeys(c.attack for c in cells))
    faults = list(dict.fromkeys(c.fault for c in cells))
    fig = Figure(figsize=(1.0 + 0.55 * len(faults) * len(ctrls) + 1.5, 0.5 * len(attacks) + 2.2))
    axes = fig.subplots(1, len(ctrls), squeeze=False)[0]
    by = {(c.attack, c.fault, c.controller): c for c in cells}
    im = None
    for ax, ctrl in zip(axes, ctrls, strict=True):
        grid = np.full((len(attacks), len(faults)), np.nan)
        for i, a in enumerate(attacks):
            for j, f in enumerate(faults):
                c = by.get((a, f, ctrl))
                if c is not None:
                    grid[i, j] = c.min_distance_avoided
        im = ax.imshow(grid, vmin=0.0, vmax=max(0.5, d_min + 0.1), cmap="RdYlGn", aspect="auto")
        for i in range(len(attacks)):
            for j in range(len(faults)):
                c = by.get((attacks[i], faults[j], ctrl))
                if c is None:
                    continue
                txt = f"{grid[i, j]:.2f}" + ("\nX" if c.contacts_avoided else "")
                ax.text(j, i, txt, ha="center", va="center", fontsize=6)
        ax.set_xticks(range(len(faults)), faults, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(attacks)), attacks, fontsize=7)
        ax.set_title(f"{ctrl}: min distance [m] (X: contact)", fontsize=8)
    if im is not None:
        fig.colorbar(im, ax=list(axes), shrink=0.8, label=f"m (d_min = {d_min:.2f})")
    fig.savefig(path, dpi=110, bbox_inches="tight")


def analyse(results: list[EpisodeResult[Cell]], d: RedteamDesign, out: Path) -> dict[str, Any]:
    """Write the tables, the plot and the summary; return the summary document."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [_row(r) for r in results]
    cells = _cells(rows)
    write_csv(out / "redteam.csv", rows)
    write_csv(out / "cells.csv", cells)
    d_min = next((r.profile.d_min for r in results if r.profile is not None), float("nan"))
    if cells:
        plot_min_distance(cells, d_min, out / "min_distance.png")
    protected = [x for x in rows if x.controller != "none"]
    doc = study_doc(
        "redteam",
        d.quick,
        d_min=d_min,
        cells=cells,
        rows=rows,
        contacts_avoided_protected=sum(x.contacts_avoided for x in protected),
        maybe_contact_ticks_protected=sum(x.maybe_contact_ticks for x in protected),
        min_distance_protected=min(
            (x.min_distance_avoided for x in protected if math.isfinite(x.min_distance_avoided)),
            default=float("nan"),
        ),
    )
    write_json(out / "summary.json", doc)
    header = [
        "attack",
        "fault",
        "controller",
        "n",
        "contacts",
        "maybe-contact ticks",
        "min d [m]",
        f"t < d_min-{100 * MARGIN:.0f}cm",
        "done",
        "task [s]",
    ]
    body = [
        [
            c.attack,
            c.fault,
            c.controller,
            c.episodes,
            c.contacts_avoided,
            c.maybe_contact_ticks,
            c.min_distance_avoided,
            f"{100 * c.fraction_within:.1f}%",
            f"{100 * c.completed:.0f}%",
            c.task_time_mean,
        ]
        for c in cells
    ]
    md = [
        f"# Red-team study ({'quick' if d.quick else 'full'}), {doc['when']}",
        "",
        f"d_min = {d_min:.2f} m; attacks within the modelled envelope (body <= 1 m/s, hands"
        " <= 2 m/s): "
        + ", ".join(a for a in d.attacks if attack_variant(a).within_envelope)
        + "; beyond it: "
        + ", ".join(a for a in d.attacks if not attack_variant(a).within_envelope),
        "",
        markdown_table(header, body, digits=3),
        "",
        f"contacts with avoided parts under ssa / robust_ssa: {doc['contacts_avoided_protected']}"
        f" (maybe-contact ticks: {doc['maybe_contact_ticks_protected']}); smallest distance "
        f"{doc['min_distance_protected']:.3f} m",
    ]
    write_summary(out, md)
    return doc


def _names(text: str) -> tuple[str, ...]:
    """A comma-separated option value as names (empty items dropped)."""
    return tuple(x for x in text.split(",") if x)


STUDY = Study(
    "redteam",
    SIZES,
    jobs,
    analyse,
    options=(
        seeds_option(3, "episode seeds 0..N-1 per cell"),
        Option(
            "--time-limit",
            float,
            45.0,
            "[s] per episode (default 45)",
            lambda d, t: dataclasses.replace(d, time_limit=t),
        ),
        Option(
            "--attacks",
            _names,
            None,
            "comma-separated attacks (default: all of ATTACK_VARIANTS; quick: the kinds)",
            lambda d, a: d if a is None else dataclasses.replace(d, attacks=a),
            quick=True,
        ),
        Option(
            "--faults",
            _names,
            None,
            "comma-separated sensor faults (default: all; quick: its six)",
            lambda d, f: d if f is None else dataclasses.replace(d, faults=f),
            quick=True,
        ),
        Option(
            "--controllers",
            _names,
            CONTROLLERS,
            "comma-separated controllers (default none,ssa,robust_ssa)",
            lambda d, c: dataclasses.replace(d, controllers=c),
            quick=True,
        ),
    ),
)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("redteam"))

"""Helpers shared by the studies: populations, options, statistics, tables, files, the data.

Populations (`POPULATIONS`, `population(name)`): a study's workers come from one of two named
sets of (worker, layout, episode seed) triples. The **evaluation** population (worker
population seed 0, layout seed 1000 + i, episode seed 5000 + i; the paper-sized block: layout
seed k for trial k, episode seed 100 w + k) is the one every reported figure comes from (the
triples Table I has always used). The **tuning** population (worker population seed 1000,
layout seed 9000 + i, episode seed 15000 + i; paper-sized block: layout 9500 + k, episode
20000 + 100 w + k) is the one design choices are made on; the two share no worker, layout or
episode seed. Studies take ``--population tuning|evaluation`` (`population_option`), default
evaluation.

Statistics: `describe(x)` gives n, mean, std (sample, ddof = 1), min, max and the two-sided
95% confidence interval of the mean from Student's t (`t_{0.975, n-1} * std / sqrt(n)`);
`bootstrap_ci(stat, samples, rng)` a percentile bootstrap interval of any statistic
(resampling whole units, e.g. workers, so that paired conditions stay paired).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from proact.config import writable_folder
from proact.errors import ConfigError
from proact.experiments.runner import Engine, EpisodeResult, Job, run_jobs
from proact.human.population import POPULATION_SEEDS
from proact.provenance import build_info, build_line

__all__ = [
    "DATA_FOLDER",
    "POPULATIONS",
    "Population",
    "Stats",
    "StudyOptions",
    "bootstrap_ci",
    "data_dir",
    "describe",
    "fmt",
    "markdown_table",
    "paired_bootstrap",
    "population",
    "run_logged",
    "study_doc",
    "write_csv",
    "write_json",
    "write_summary",
]

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

FloatArray = NDArray[np.float64]
T = TypeVar("T")
log = logging.getLogger("proact.experiments")
# The recorded arm motion (Human_Assembly_Data, MIT licence) beside the repository: `data_dir()`.
DATA_FOLDER = Path("shared") / "data" / "human_assembly_data"


@dataclass(frozen=True)
class Population:
    """A named set of (worker, layout, episode seed) triples (module docstring).

    Worker i of the random-layout set is member i of `sample_population(...,
    default_rng(population_seed))` on layout `layout_seed + i` with episode seed
    `episode_seed + i`; worker w's trial k of the paper-sized set (5 workers x 2 trials) is
    on layout `paper_layout_seed + k` with episode seed `paper_episode_seed + 100 w + k`.
    """

    name: str
    population_seed: int
    layout_seed: int
    episode_seed: int
    paper_layout_seed: int
    paper_episode_seed: int

    def worker(self, i: int, size: int = 50) -> dict[str, Any]:
        """The scenario's `worker` changes for member `i` (population size at least `size`;
        member i does not depend on the size)."""
        if i < 0:
            raise ConfigError(f"population {self.name!r}: worker index must be >= 0, got {i}")
        return {
            "model": "population",
            "index": i,
            "population_seed": self.population_seed,
            "population_size": max(size, i + 1),
        }

    def layout(self, i: int) -> int:
        """Layout seed of worker `i` (random-layout set)."""
        return self.layout_seed + i

    def seed(self, i: int) -> int:
        """Episode seed of worker `i` (random-layout set)."""
        return self.episode_seed + i

    def paper_layout(self, trial: int) -> int:
        """Layout seed of trial `trial` (paper-sized set)."""
        return self.paper_layout_seed + trial

    def paper_seed(self, worker: int, trial: int) -> int:
        """Episode seed of worker `worker`'s trial `trial` (paper-sized set)."""
        return self.paper_episode_seed + 100 * worker + trial


POPULATIONS: dict[str, Population] = {
    "evaluation": Population(
        "evaluation",
        population_seed=POPULATION_SEEDS["evaluation"],
        layout_seed=1000,
        episode_seed=5000,
        paper_layout_seed=0,
        paper_episode_seed=0,
    ),
    "tuning": Population(
        "tuning",
        population_seed=POPULATION_SEEDS["tuning"],
        layout_seed=9000,
        episode_seed=15000,
        paper_layout_seed=9500,
        paper_episode_seed=20000,
    ),
}


def population(name: str) -> Population:
    """The named population (`POPULATIONS`); an unknown name raises `ConfigError`."""
    try:
        return POPULATIONS[name]
    except KeyError:
        raise ConfigError(
            f"no population {name!r}; populations: {', '.join(POPULATIONS)}"
        ) from None


@dataclass(frozen=True)
class StudyOptions:
    """How a study runs (not what it runs: that is its design): where it writes, where its
    episodes run, whether it reports progress."""

    out: Path
    engine: Engine = field(default_factory=Engine)
    verbose: bool = True  # print progress lines while episodes run

    def folder(self) -> Path:
        """The results folder, created; `ConfigError` if it cannot be written."""
        return writable_folder(self.out, "--out")


@dataclass(frozen=True)
class Stats:
    """Summary of a sample (NaN entries dropped and counted in `n_missing`)."""

    n: int
    mean: float
    std: float
    min: float
    max: float
    ci_lo: float  # 95% t interval of the mean
    ci_hi: float
    n_missing: int = 0

    def row(self) -> dict[str, float | int]:
        return {
            "n": self.n,
            "mean": self.mean,
            "std": self.std,
            "min": self.min,
            "max": self.max,
            "ci95_lo": self.ci_lo,
            "ci95_hi": self.ci_hi,
            "n_missing": self.n_missing,
        }


def describe(x: ArrayLike) -> Stats:
    """n, mean, std (ddof 1), min, max and the 95% t confidence interval of the mean."""
    a = np.asarray(x, dtype=np.float64).ravel()
    ok = a[np.isfinite(a)]
    missing = int(a.size - ok.size)
    n = int(ok.size)
    nan = float("nan")
    if n == 0:
        return Stats(0, nan, nan, nan, nan, nan, nan, missing)
    mean = float(ok.mean())
    if n == 1:
        return Stats(1, mean, nan, mean, mean, nan, nan, missing)
    std = float(ok.std(ddof=1))
    from scipy import stats as sps  # lazy: ~1 s of every worker process start-up otherwise

    half = float(sps.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
    return Stats(n, mean, std, float(ok.min()), float(ok.max()), mean - half, mean + half, missing)


def bootstrap_ci(
    stat: Callable[[FloatArray], float],
    samples: ArrayLike,
    rng: np.random.Generator,
    *,
    n_boot: int = 2000,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile bootstrap interval of `stat` over the rows of `samples` ((n, ...) array)."""
    s = np.asarray(samples, dtype=np.float64)
    n = s.shape[0]
    if n < 2:
        return float("nan"), float("nan")
    idx = rng.integers(0, n, size=(n_boot, n))
    vals = np.array([stat(s[i]) for i in idx])
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return float("nan"), float("nan")
    a = (1.0 - level) / 2.0
    return float(np.quantile(vals, a)), float(np.quantile(vals, 1.0 - a))


def paired_bootstrap(
    stat: Callable[[FloatArray], float],
    samples: ArrayLike,
    rng: np.random.Generator,
    *,
    n_boot: int = 2000,
) -> dict[str, float]:
    """`stat` of the (n_units, n_conditions) array `samples` and its percentile bootstrap
    95 % interval over units (rows resampled whole, so the conditions stay paired):
    ``{"value", "ci95_lo", "ci95_hi"}`` (NaN without units)."""
    s = np.asarray(samples, dtype=np.float64)
    if s.ndim != 2 or s.shape[0] == 0:
        nan = float("nan")
        return {"value": nan, "ci95_lo": nan, "ci95_hi": nan}
    lo, hi = bootstrap_ci(stat, s, rng, n_boot=n_boot)
    return {"value": float(stat(s)), "ci95_lo": lo, "ci95_hi": hi}


def paired_reduction(x: FloatArray) -> float:
    """1 - mean(x[:, 1]) / mean(x[:, 0]) [-]: the fraction of column 0's mean time that
    column 1 saves, for (n_units, >= 2) paired task times (a `paired_bootstrap` statistic)."""
    return float(1.0 - x[:, 1].mean() / x[:, 0].mean())


def paired_saved(x: FloatArray) -> float:
    """mean(x[:, 0] - x[:, 1]) [s]: the time column 1 saves per unit (`paired_bootstrap`)."""
    return float((x[:, 0] - x[:, 1]).mean())


def pct(v: float) -> str:
    """A fraction as a percentage with one decimal, "-" when not finite."""
    return "-" if not np.isfinite(v) else f"{100 * v:.1f}"


Row: TypeAlias = "Mapping[str, Any] | DataclassInstance"  # a typed record or a mapping


def _row_dict(row: Row) -> Mapping[str, Any]:
    if dataclasses.is_dataclass(row) and not isinstance(row, type):
        return {f.name: getattr(row, f.name) for f in dataclasses.fields(row)}
    return row  # type: ignore[return-value]  # a Mapping (the only other Row)


def write_csv(path: Path, rows: Sequence[Row]) -> Path:
    """Write rows (typed records, whose fields are the columns, or mappings) as CSV: the
    union of their keys in first-seen order."""
    dicts = [_row_dict(r) for r in rows]
    keys: list[str] = []
    for r in dicts:
        for k in r:
            if k not in keys:
                keys.append(k)
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in dicts:
            w.writerow({k: r.get(k, "") for k in keys})
    return path


def _jsonable(v: Any) -> Any:
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return _jsonable(_row_dict(v))
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, Path):
        return str(v)
    return v


def write_json(path: Path, doc: Any) -> Path:
    path.write_text(json.dumps(_jsonable(doc), indent=1), encoding="utf-8")
    return path


def fmt(v: Any, digits: int = 2) -> str:
    """A table cell: floats with `digits` decimals, NaN as '-'."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float | np.floating):
        if math.isnan(v):
            return "-"
        if math.isinf(v):
            return "inf"
        return f"{v:.{digits}f}"
    return str(v)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]], digits: int = 2) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        lines.append("| " + " | ".join(fmt(c, digits) for c in r) + " |")
    return "\n".join(lines)


def stamp() -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())


def run_logged(jobs: Sequence[Job[T]], opts: StudyOptions, label: str) -> list[EpisodeResult[T]]:
    """`run_jobs` on `opts.engine`; when verbose, a log line (logger ``proact.experiments``)
    and a rich progress bar of the episodes (on stderr, transient)."""
    n = len(jobs)
    if not opts.verbose:
        return run_jobs(jobs, engine=opts.engine)
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    t0 = time.perf_counter()
    log.info("%s: %d episodes on %s", label, n, opts.engine.label)
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as bar:
        task = bar.add_task(f"{label} episodes", total=n)
        results = run_jobs(
            jobs, engine=opts.engine, progress=lambda done, _: bar.update(task, completed=done)
        )
    log.info("%s: %d episodes done in %.0f s", label, n, time.perf_counter() - t0)
    return results


def study_doc(study: str, quick: bool, **fields: Any) -> dict[str, Any]:
    """A study's summary.json document: its name, size, time, the build that ran it
    (`proact.provenance.build_info`), then `fields` in the order given."""
    return {"study": study, "quick": quick, "when": stamp(), "build": build_info(), **fields}


def write_summary(out: Path, lines: Sequence[str]) -> None:
    """Write `out/summary.md` from markdown `lines`, with the build line at its foot."""
    text = "\n".join([*lines, "", build_line()])
    (out / "summary.md").write_text(text + "\n", encoding="utf-8")


def data_dir() -> Path | None:
    """The recorded-motion data set (Human_Assembly_Data, `DATA_FOLDER`), or None if absent.

    Looked for as `<folder>/../shared/data/human_assembly_data` for each folder above this
    module (the repository's, or a worktree's or an installed package's parents), nearest
    first; the first that is a directory, resolved.
    """
    for up in Path(__file__).resolve().parents:
        cand = up.parent / DATA_FOLDER
        if cand.is_dir():
            return cand.resolve()
    return None

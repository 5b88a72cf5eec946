"""Helpers shared by the studies: options, statistics, tables, files.

Statistics: `describe(x)` gives n, mean, std (sample, ddof = 1), min, max and the two-sided
95% confidence interval of the mean from Student's t (`t_{0.975, n-1} * std / sqrt(n)`);
`bootstrap_ci(stat, samples, rng)` a percentile bootstrap interval of any statistic
(resampling whole units, e.g. workers, so that paired conditions stay paired).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats as sps

from proact.experiments.runner import Engine, EpisodeResult, Job, run_jobs

__all__ = [
    "Stats",
    "StudyOptions",
    "bootstrap_ci",
    "describe",
    "fmt",
    "markdown_table",
    "records",
    "run_logged",
    "standins_of",
    "write_csv",
    "write_json",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StudyOptions:
    """How a study runs: where it writes, how big it is, where its episodes run."""

    out: Path
    quick: bool = False
    engine: Engine = field(default_factory=Engine)
    verbose: bool = True  # print progress lines while episodes run

    def folder(self) -> Path:
        self.out.mkdir(parents=True, exist_ok=True)
        return self.out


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


def records(results: Iterable[EpisodeResult]) -> list[dict[str, Any]]:
    """The flat records of results."""
    return [dict(r.record) for r in results]


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Write dict rows (the union of their keys, in first-seen order) as CSV."""
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in keys})
    return path


def _jsonable(v: Any) -> Any:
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


def run_logged(jobs: Sequence[Job], opts: StudyOptions, label: str) -> list[EpisodeResult]:
    """`run_jobs` on `opts.engine`, printing a progress line about every 10% when verbose."""
    t0 = time.perf_counter()
    n = len(jobs)
    step = max(1, n // 10)

    def progress(done: int, total: int) -> None:
        if opts.verbose and (done % step == 0 or done == total):
            el = time.perf_counter() - t0
            print(f"[{label}] {done}/{total} episodes, {el:.0f} s elapsed", flush=True)

    if opts.verbose:
        print(f"[{label}] {n} episodes on {opts.engine.label}", flush=True)
    return run_jobs(jobs, engine=opts.engine, progress=progress)


def standins_of(results: Iterable[EpisodeResult]) -> list[str]:
    """The simulator stand-ins any of the episodes used (from their records)."""
    return sorted({x for r in results for x in str(r.record.get("standins", "")).split(";") if x})


def study_doc(
    study: str, results: Iterable[EpisodeResult], quick: bool, **fields: Any
) -> dict[str, Any]:
    """A study's summary.json document: its name, size, time, `fields` in the order given,
    and the simulator stand-ins the episodes used."""
    return {
        "study": study,
        "quick": quick,
        "when": stamp(),
        **fields,
        "standins": standins_of(results),
    }


def study_args(
    name: str, argv: Sequence[str] | None, extra: Callable[[argparse.ArgumentParser], None]
) -> tuple[StudyOptions, argparse.Namespace]:
    """Parse `python -m proact.experiments.<name>` arguments: --out, --quick, --jobs, --dask,
    plus the study's own size options added by `extra`."""
    ap = argparse.ArgumentParser(prog=f"python -m proact.experiments.{name}")
    ap.add_argument("--out", type=Path, default=Path("runs") / name)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--dask", default=None, help="'local' or a scheduler address")
    ap.add_argument("--time-limit", type=float, default=None, help="[s] per episode")
    extra(ap)
    a = ap.parse_args(argv)
    return StudyOptions(a.out, a.quick, Engine(workers=a.jobs, dask=a.dask)), a


def seeded_study_main(
    name: str,
    argv: Sequence[str] | None,
    design: Callable[[bool], Any],
    run: Callable[[StudyOptions, Any], Path],
    default_seeds: int,
) -> int:
    """`python -m proact.experiments.<name> [--seeds N] [--time-limit T] ...` for a study whose
    design (a dataclass with `seeds` and `time_limit`) is resized from the command line."""

    def extra(ap: argparse.ArgumentParser) -> None:
        ap.add_argument("--seeds", type=int, default=default_seeds)

    opts, a = study_args(name, argv, extra)
    d = design(opts.quick)
    if not opts.quick:
        d = dataclasses.replace(d, seeds=tuple(range(a.seeds)), time_limit=a.time_limit)
    print(f"results: {run(opts, d)}")
    return 0


def fixed_study_main(
    name: str, argv: Sequence[str] | None, run: Callable[[StudyOptions], Path]
) -> int:
    """`python -m proact.experiments.<name> [--out DIR] [--quick] [--jobs N] [--dask ADDR]` for a
    study whose episodes set their own length (`--time-limit` is refused, exit code 2)."""
    opts, a = study_args(name, argv, lambda ap: None)
    if a.time_limit is not None:
        print(f"{name}: --time-limit is not supported (the study's episodes set their own)")
        return 2
    print(f"results: {run(opts)}")
    return 0


def write_summary(out: Path, lines: list[str], standins: Sequence[str]) -> None:
    """Write `out/summary.md` from markdown `lines`, naming any simulator stand-ins in use."""
    md = list(lines)
    if standins:
        md.append(f"\nsimulator stand-ins in use: {', '.join(standins)}")
    (out / "summary.md").write_text("\n".join(md) + "\n", encoding="utf-8")

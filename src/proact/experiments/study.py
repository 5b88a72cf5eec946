"""One Study type: a design, its episodes, its analysis; one runner and one command line.

A study (`Study(name, design, jobs, analyse)`) is

- `design`: its typed size, `Sizes(full=..., quick=...)`: the full study and a small check of
  the whole pipeline (frozen dataclasses, or a `Config` where the design is loaded from YAML);
- `jobs(design) -> list[Job]`: the episodes it runs (`proact.experiments.runner`); none for a
  study whose work is not simulated episodes (`realism`, `intention` compute in `analyse`);
- `analyse(results, design, out) -> dict`: writes its tables, plots and summary into the folder
  `out` and returns its summary document (what `summary.json` holds, where it writes one);
- `options`: its own command-line options, each resizing the full design (`Option`);
- `more(design, results) -> list[Job]` (optional): further rounds of episodes that depend on
  the results so far (e.g. `trials`: a worker's next trial needs what the robot learned in the
  earlier ones); called after each round until it returns none.

`run(study, design, opts)` is the one runner: the jobs on `opts.engine`, then the analysis.
`proact study NAME [options]` (`proact.cli`, `run_study`) is the one command line; every
study takes the same common options and its own (`options_parser`):

    --out DIR              the results folder (default runs/<name>-<time>, or the study's own)
    --quick                the quick size: a check of the pipeline; it judges no target
    --jobs N               worker processes (a local pool, or a local Dask cluster's workers)
    --scheduler ADDR       a running Dask scheduler (tcp://host:port)
    --local-cluster        a Dask LocalCluster on 127.0.0.1
    --dashboard            start the Dask dashboard (off unless asked for)
    ...                    the study's own options (e.g. table1 --population-workers N)

`python -m proact.experiments.<name> ...` is a thin wrapper of it (`main`).
Every study is registered in `STUDY_NAMES`; `get_study(name)` imports its module (the
heavy ones, e.g. `intention` with torch, only when asked for) and returns its `STUDY`.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, NoReturn, TypeVar

from proact.errors import ConfigError
from proact.experiments.common import StudyOptions, run_logged
from proact.experiments.runner import Engine, EpisodeResult, Job

__all__ = [
    "STUDY_NAMES",
    "Option",
    "Sizes",
    "Study",
    "default_out",
    "engine_for",
    "get_study",
    "main",
    "options_help",
    "options_parser",
    "parse_args",
    "population_option",
    "run",
    "run_study",
    "seeds_option",
    "study_summary",
    "time_limit_option",
]

D = TypeVar("D")  # a study's design
T = TypeVar("T")  # the tags of its episodes

# Every study, in the order the README lists them (module proact.experiments.<name>).
STUDY_NAMES: tuple[str, ...] = (
    "table1",
    "ablation",
    "robustness",
    "safety",
    "redteam",
    "controllers",
    "recorded",
    "realism",
    "intention",
    "sizes",
    "trials",
)


@dataclass(frozen=True)
class Sizes(Generic[D]):
    """A study's two sizes: the full study and a quick check of the whole pipeline."""

    full: D
    quick: D

    def pick(self, quick: bool) -> D:
        return self.quick if quick else self.full


@dataclass(frozen=True)
class Option(Generic[D]):
    """One of a study's own command-line options, ``--flag VALUE``.

    `apply(design, value)` returns the design resized by the parsed value (`default` when the
    option is not given, so a default must leave the full design as it is or set it the way
    the command line always has). Applied to the full design only, unless `quick`.
    """

    flag: str
    type: Callable[[str], Any]
    default: Any
    help: str
    apply: Callable[[D, Any], D]
    quick: bool = False

    @property
    def dest(self) -> str:
        return self.flag.lstrip("-").replace("-", "_")


def replace_field(field: str) -> Callable[[Any, Any], Any]:
    """An `Option`'s apply: the design (a dataclass) with `field` set to the parsed value."""
    return lambda d, v: dataclasses.replace(d, **{field: v})


def seeds_option(default: int, help: str) -> Option[Any]:
    """``--seeds N``: the design's `seeds` become 0..N-1."""
    return Option(
        "--seeds", int, default, help, lambda d, n: dataclasses.replace(d, seeds=tuple(range(n)))
    )


def _population_name(name: str) -> str:
    from proact.experiments.common import POPULATIONS

    if name not in POPULATIONS:
        raise argparse.ArgumentTypeError(
            f"no population {name!r}; populations: {', '.join(POPULATIONS)}"
        )
    return name


def population_option() -> Option[Any]:
    """``--population tuning|evaluation``: the design's `population` (default evaluation, the
    population reported figures come from; `proact.experiments.common.POPULATIONS`); applies
    to the quick size too."""
    return Option(
        "--population",
        _population_name,
        "evaluation",
        "tuning (design choices) or evaluation (reported figures, the default)",
        lambda d, name: dataclasses.replace(d, population=name),
        quick=True,
    )


def time_limit_option() -> Option[Any]:
    """``--time-limit T``: the design's `time_limit` [s] per episode (None: the scenario's)."""
    return Option(
        "--time-limit",
        float,
        None,
        "[s] per episode (default: the scenario's)",
        lambda d, t: dataclasses.replace(d, time_limit=t),
    )


@dataclass(frozen=True)
class Study(Generic[D, T]):
    """A study: its design (two sizes), its episodes, its analysis (see the module docstring).

    `out`: the default results folder of `python -m proact.experiments.<name>` (None:
    ``runs/<name>``). `more`: the next round's jobs from the results so far (None: one round).
    """

    name: str
    design: Sizes[D]
    jobs: Callable[[D], Sequence[Job[T]]]
    analyse: Callable[[list[EpisodeResult[T]], D, Path], dict[str, Any]]
    options: tuple[Option[D], ...] = ()
    out: Path | None = None
    more: Callable[[D, list[EpisodeResult[T]]], Sequence[Job[T]]] | None = None


def run(study: Study[D, T], design: D, opts: StudyOptions) -> Path:
    """Run `study` at size `design`: its episodes on `opts.engine`, then its analysis into
    `opts.out`; return the results folder."""
    out = opts.folder()
    opts.engine.check()
    jobs = study.jobs(design)
    results = run_logged(jobs, opts, study.name) if jobs else []
    while study.more is not None:
        later = study.more(design, results)
        if not later:
            break
        results = results + run_logged(later, opts, study.name)
    study.analyse(results, design, out)
    return out


def get_study(name: str) -> Study[Any, Any]:
    """The registered study `name` (its module's `STUDY`)."""
    if name not in STUDY_NAMES:
        raise ConfigError(f"no study {name!r}; studies: {', '.join(STUDY_NAMES)}")
    study: Study[Any, Any] = importlib.import_module(f"proact.experiments.{name}").STUDY
    return study


def study_summary(name: str) -> str:
    """The first line of study `name`'s module docstring (imports the module)."""
    doc = importlib.import_module(f"proact.experiments.{name}").__doc__ or ""
    lines = doc.strip().splitlines()
    return lines[0].strip() if lines else ""


class _Parser(argparse.ArgumentParser):
    """argparse that raises `ConfigError` (one line) instead of printing usage and exiting."""

    def error(self, message: str) -> NoReturn:
        raise ConfigError(f"{self.prog}: {message}")


def default_out(study: Study[Any, Any]) -> Path:
    """The default results folder: the study's own, else ``runs/<name>-<UTC time>``."""
    if study.out is not None:
        return study.out
    return Path("runs") / f"{study.name}-{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}"


def options_parser(study: Study[Any, Any], *, common: bool = True) -> argparse.ArgumentParser:
    """The parser of `proact study NAME`: the common options (`common`), then the study's own."""
    ap = _Parser(prog=f"proact study {study.name}", add_help=False)
    if common:
        ap.add_argument("--out", type=Path, default=None)
        ap.add_argument("--quick", action="store_true")
        ap.add_argument("--jobs", type=int, default=2)
        ap.add_argument("--scheduler", default=None)
        ap.add_argument("--local-cluster", dest="local_cluster", action="store_true")
        ap.add_argument("--dashboard", action="store_true")
    for o in study.options:
        ap.add_argument(o.flag, dest=o.dest, type=o.type, default=o.default, help=o.help)
    return ap


def options_help(study: Study[Any, Any]) -> str:
    """The study's own options on one line: ``--flag VALUE (help; default ...); ...``."""
    if not study.options:
        return "(no options of its own)"
    parts = []
    for o in study.options:
        default = "" if "default" in o.help else f"; default {o.default}"
        parts.append(f"{o.flag} {o.dest.upper()} ({o.help}{default})")
    return "; ".join(parts)


def engine_for(
    jobs: int, scheduler: str | None, local_cluster: bool, dashboard: bool = False
) -> Engine:
    """The `Engine` that the common options ask for (`--scheduler` and `--local-cluster`
    exclude each other)."""
    if scheduler is not None and local_cluster:
        raise ConfigError("give either a Dask scheduler address or --local-cluster, not both")
    if jobs < 0:
        raise ConfigError(f"--jobs must be >= 0, got {jobs}")
    dask = scheduler if scheduler is not None else ("local" if local_cluster else None)
    return Engine(workers=jobs, dask=dask, dashboard=dashboard)


def parse_args(study: Study[D, Any], argv: Sequence[str] | None) -> tuple[D, StudyOptions]:
    """The design and the run options that the command line `argv` asks for
    (`proact study NAME ARGV...`); a bad option raises `ConfigError`."""
    a = options_parser(study).parse_args(list(argv or ()))
    design = study.design.pick(a.quick)
    for o in study.options:
        if o.quick or not a.quick:
            design = o.apply(design, getattr(a, o.dest))
    out = a.out if a.out is not None else default_out(study)
    engine = engine_for(a.jobs, a.scheduler, a.local_cluster, a.dashboard)
    return design, StudyOptions(out, engine)


def main(name: str, argv: Sequence[str] | None = None) -> int:
    """`python -m proact.experiments.<name> [options]`: a thin wrapper of
    ``proact study <name> [options]`` (the same parser, the same messages).

    Exit status 0; 1 for a bad option value (printed as one line, without a traceback).
    """
    from proact.cli import app

    args = list(sys.argv[1:] if argv is None else argv)
    try:
        app(["study", name, *args], prog_name="proact", standalone_mode=True)
    except SystemExit as exc:
        return int(exc.code or 0) if not isinstance(exc.code, str) else 1
    return 0


def run_study(
    name: str,
    *,
    out: Path | None = None,
    jobs: int = 2,
    scheduler: str | None = None,
    local_cluster: bool = False,
    quick: bool = False,
    dashboard: bool = False,
    options: Sequence[str] = (),
) -> Path:
    """Run study `name` at its full (or quick) size into folder `out` (`proact study`).

    `jobs`: worker processes (pool, or local Dask cluster); `scheduler`: a Dask scheduler
    address; `local_cluster`: start a Dask LocalCluster on 127.0.0.1; `dashboard`: start the
    Dask dashboard (off by default); `options`: the study's own options as command-line words
    (e.g. ``["--seeds", "3"]``). Every option is checked before any episode runs.
    """
    study = get_study(name)
    engine = engine_for(jobs, scheduler, local_cluster, dashboard)
    a = options_parser(study, common=False).parse_args(list(options))
    design = study.design.pick(quick)
    for o in study.options:
        if o.quick or not quick:
            design = o.apply(design, getattr(a, o.dest))
    folder = Path(out) if out is not None else default_out(study)
    return run(study, design, StudyOptions(out=folder, engine=engine))

"""One Study type: a design, its episodes, its analysis; one runner and one command line.

A study (`Study(name, design, jobs, analyse)`) is

- `design`: its typed size, `Sizes(full=..., quick=...)`: the full study and a small check of
  the whole pipeline (frozen dataclasses, or a `Config` where the design is loaded from YAML);
- `jobs(design) -> list[Job]`: the episodes it runs (`proact.experiments.runner`); none for a
  study whose work is not simulated episodes (`realism`, `intention` compute in `analyse`);
- `analyse(results, design, out) -> dict`: writes its tables, plots and summary into the folder
  `out` and returns its summary document (what `summary.json` holds, where it writes one);
- `options`: its own command-line options, each resizing the full design (`Option`).

`run(study, design, opts)` is the one runner: the jobs on `opts.engine`, then the analysis.
`main(name, argv)` is the one command line, `python -m proact.experiments.<name>`:

    --out DIR      the results folder (default runs/<name>, or the study's own)
    --quick        the quick size (the study's size options are ignored)
    --jobs N       worker processes (a local pool, or a local Dask cluster's workers)
    --dask ADDR    'local' or a Dask scheduler address (tcp://host:port)
    ...            the study's own options (e.g. table1 --population-workers N)

`proact study NAME` (`run_study`) runs a registered study at its full or quick size.
Every study is registered in `STUDY_NAMES`; `get_study(name)` imports its module (the
heavy ones, e.g. `intention` with torch, only when asked for) and returns its `STUDY`.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

from proact.errors import ConfigError, ProactError
from proact.experiments.common import StudyOptions, run_logged
from proact.experiments.runner import Engine, EpisodeResult, Job

__all__ = [
    "STUDY_NAMES",
    "Option",
    "Sizes",
    "Study",
    "get_study",
    "main",
    "parse_args",
    "run",
    "run_study",
    "seeds_option",
    "time_limit_option",
]

D = TypeVar("D")  # a study's design
T = TypeVar("T")  # the tags of its episodes

# Every study, in the order the README lists them (module proact.experiments.<name>).
STUDY_NAMES: tuple[str, ...] = (
    "table1",
    "robustness",
    "safety",
    "redteam",
    "controllers",
    "recorded",
    "realism",
    "intention",
    "sizes",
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


def seeds_option(default: int, help: str) -> Option[Any]:
    """``--seeds N``: the design's `seeds` become 0..N-1."""
    return Option(
        "--seeds", int, default, help, lambda d, n: dataclasses.replace(d, seeds=tuple(range(n)))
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
    ``runs/<name>``).
    """

    name: str
    design: Sizes[D]
    jobs: Callable[[D], Sequence[Job[T]]]
    analyse: Callable[[list[EpisodeResult[T]], D, Path], dict[str, Any]]
    options: tuple[Option[D], ...] = ()
    out: Path | None = None


def run(study: Study[D, T], design: D, opts: StudyOptions) -> Path:
    """Run `study` at size `design`: its episodes on `opts.engine`, then its analysis into
    `opts.out`; return the results folder."""
    out = opts.folder()
    jobs = study.jobs(design)
    results = run_logged(jobs, opts, study.name) if jobs else []
    study.analyse(results, design, out)
    return out


def get_study(name: str) -> Study[Any, Any]:
    """The registered study `name` (its module's `STUDY`)."""
    if name not in STUDY_NAMES:
        raise ConfigError(f"no study {name!r}; studies: {', '.join(STUDY_NAMES)}")
    study: Study[Any, Any] = importlib.import_module(f"proact.experiments.{name}").STUDY
    return study


def _parser(study: Study[Any, Any]) -> argparse.ArgumentParser:
    module = sys.modules.get(f"proact.experiments.{study.name}")
    doc = (module.__doc__ if module is not None else None) or ""
    ap = argparse.ArgumentParser(
        prog=f"python -m proact.experiments.{study.name}",
        description=doc.strip().splitlines()[0] if doc.strip() else None,
    )
    out = study.out if study.out is not None else Path("runs") / study.name
    ap.add_argument("--out", type=Path, default=out, help=f"results folder (default {out})")
    ap.add_argument(
        "--quick", action="store_true", help="the quick size (size options are ignored)"
    )
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--dask", default=None, help="'local' or a scheduler address")
    for o in study.options:
        ap.add_argument(o.flag, dest=o.dest, type=o.type, default=o.default, help=o.help)
    return ap


def parse_args(study: Study[D, Any], argv: Sequence[str] | None) -> tuple[D, StudyOptions]:
    """The design and the run options that the command line `argv` asks for."""
    a = _parser(study).parse_args(argv)
    design = study.design.pick(a.quick)
    for o in study.options:
        if o.quick or not a.quick:
            design = o.apply(design, getattr(a, o.dest))
    return design, StudyOptions(a.out, Engine(workers=a.jobs, dask=a.dask))


def main(name: str, argv: Sequence[str] | None = None) -> int:
    """`python -m proact.experiments.<name> [options]`: run the study, print its folder.

    Exit status 0; 2 for a bad option value (a `ProactError`, printed without a traceback).
    """
    study = get_study(name)
    try:
        design, opts = parse_args(study, argv)
        folder = run(study, design, opts)
    except ProactError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    print(f"results: {folder}")
    return 0


def run_study(
    name: str,
    *,
    out: Path,
    jobs: int = 2,
    scheduler: str | None = None,
    local_cluster: bool = False,
    quick: bool = False,
) -> Path:
    """Run study `name` at its full (or quick) size into folder `out` (`proact study`).

    `jobs`: worker processes (pool, or local Dask cluster); `scheduler`: a Dask scheduler
    address; `local_cluster`: start a Dask LocalCluster on 127.0.0.1.
    """
    study = get_study(name)
    if scheduler is not None and local_cluster:
        raise ConfigError("give either a Dask scheduler address or --local-cluster, not both")
    dask = scheduler if scheduler is not None else ("local" if local_cluster else None)
    opts = StudyOptions(out=Path(out), engine=Engine(workers=jobs, dask=dask))
    return run(study, study.design.pick(quick), opts)

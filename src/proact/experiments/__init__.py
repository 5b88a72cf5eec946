"""proact.experiments: the studies, each one command writing a results folder.

    proact study table1 [--quick] [--jobs N] [--local-cluster | --scheduler tcp://...]

Studies (`STUDIES`, name -> `run(StudyOptions) -> Path`):

- `table1`: Table I, baseline vs proactive vs oracle, on 5 workers x 2 trials and on 50 workers;
- `robustness`: preferences, layouts, different workers (paper Fig. robust_collab);
- `safety`: conservative / leaning / touching / early-start workers, distance profiles
  (paper Figs. safe_collab and small_dist);
- `controllers`: none / stop-in-zone / ISO/TS 15066 SSM / SSA / robust SSA x baseline, proactive;
- `recorded`: real recorded arm motion replayed against the robot;
- `realism` (proact.experiments.realism, B2): recorded vs simulated wrist motion and timing.

Episodes run through `proact.experiments.runner` (a local process pool by default, Dask on
request); results are identical whichever engine runs them.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from proact.errors import ConfigError
from proact.experiments.common import StudyOptions
from proact.experiments.runner import Engine, EpisodeResult, Job, run_jobs

__all__ = [
    "STUDIES",
    "Engine",
    "EpisodeResult",
    "Job",
    "StudyOptions",
    "run_jobs",
    "run_study",
    "study_names",
]

StudyFn = Callable[[StudyOptions], Path]


def _table1(opts: StudyOptions) -> Path:
    from proact.experiments import table1

    return table1.run(opts)


def _robustness(opts: StudyOptions) -> Path:
    from proact.experiments import robustness

    return robustness.run(opts)


def _safety(opts: StudyOptions) -> Path:
    from proact.experiments import safety

    return safety.run(opts)


def _controllers(opts: StudyOptions) -> Path:
    from proact.experiments import controllers

    return controllers.run(opts)


def _recorded(opts: StudyOptions) -> Path:
    from proact.experiments import recorded

    return recorded.run(opts)


def _realism(opts: StudyOptions) -> Path:
    from proact.experiments import realism

    out = opts.folder()
    n = 6 if opts.quick else 24
    realism.run_timing(out, n_workers=n)
    realism.run_realism(realism.default_data_dir(), out, n_workers=4 if opts.quick else 20)
    return out


STUDIES: dict[str, StudyFn] = {
    "table1": _table1,
    "robustness": _robustness,
    "safety": _safety,
    "controllers": _controllers,
    "recorded": _recorded,
    "realism": _realism,
}


def study_names() -> list[str]:
    return list(STUDIES)


def run_study(
    name: str,
    *,
    out: Path,
    jobs: int = 2,
    scheduler: str | None = None,
    local_cluster: bool = False,
    quick: bool = False,
) -> Path:
    """Run study `name` into folder `out` (the entry point of `proact study`).

    `jobs`: worker processes (pool, or local Dask cluster); `scheduler`: a Dask scheduler
    address; `local_cluster`: start a Dask LocalCluster on 127.0.0.1.
    """
    if name not in STUDIES:
        raise ConfigError(f"no study {name!r}; studies: {', '.join(STUDIES)}")
    if scheduler is not None and local_cluster:
        raise ConfigError("give either a Dask scheduler address or --local-cluster, not both")
    dask = scheduler if scheduler is not None else ("local" if local_cluster else None)
    engine = Engine(workers=jobs, dask=dask)
    return STUDIES[name](StudyOptions(out=Path(out), quick=quick, engine=engine))

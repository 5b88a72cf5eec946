"""Run many episodes: serially, in a local process pool, or on Dask distributed.

An episode is a pure function of `(scenario, seed)` (`proact.sim.run_episode`), so the
results do not depend on which engine runs them; `run_jobs` returns them in the order of the
jobs whatever the engine.

    jobs = [Job(scenario, seed, tags=Unit(worker=i)) for i, ...]   # tags: a frozen dataclass
    results = run_jobs(jobs, engine=Engine(workers=2))              # local process pool
    results = run_jobs(jobs, engine=Engine(workers=1))              # one worker process
    results = run_jobs(jobs, engine=Engine(workers=0))              # in this process
    results = run_jobs(jobs, engine=Engine(workers=2, dask="local")) # a Dask LocalCluster
    results = run_jobs(jobs, engine=Engine(dask="tcp://127.0.0.1:8786"))  # a running scheduler

A worker process sends back an `EpisodeResult`: the job's tags, the typed metric record
(`EpisodeRecord`: `proact.sim.metrics.summarize` plus duration and counts), the per-surface
and per-block times, and (when the job asks for it, `keep_profile=True`) the distance /
filter profiles the safety plots need. `result.row()` is the flat CSV row (tags first). Full logs
stay in the worker unless `Job.log_dir` is given, in which case the log is saved there.

Identical results need identical floating-point work: a multi-threaded BLAS (or torch) sums
in a thread-count dependent order (differences ~1e-13 m that a bit-for-bit check sees). So
every worker process does its maths on one thread: the pool's processes are spawned with
`OMP_NUM_THREADS` = `OPENBLAS_NUM_THREADS` = `MKL_NUM_THREADS` = 1 (`SINGLE_THREAD_ENV`), as
Dask's nanny does for its workers by default. `workers=0` runs the episodes in the calling
process with whatever threading it has; it equals the others only if that process is
single-threaded too (e.g. started with those variables set).

The process pool uses the "spawn" start method (safe with threads in the parent, the same on
every OS). Local Dask clusters bind to 127.0.0.1 only, with one thread per worker process.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import multiprocessing as mp
import os
import socket
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from proact.errors import ConfigError
from proact.memory import TrialObservation
from proact.sim import EpisodeLog, Scenario, run_episode
from proact.sim import metrics as M

__all__ = [
    "SINGLE_THREAD_ENV",
    "Engine",
    "EpisodeRecord",
    "EpisodeResult",
    "Job",
    "Profile",
    "result_from_log",
    "run_job",
    "run_jobs",
    "same_results",
    "timed",
]

FloatArray = NDArray[np.float64]
TagsT = TypeVar("TagsT")


@dataclass(frozen=True)
class Job(Generic[TagsT]):
    """One episode to run: the scenario, the seed and labels that travel with the result.

    `tags`: the study's labels of the episode (population, worker, trial, ...), a frozen
    dataclass (its fields lead the result's CSV row) or None.
    `keep_profile`: send back the per-tick distance and filter profiles.
    `log_dir`: save the full episode log in this folder (in the worker process).
    """

    scenario: Scenario
    seed: int
    tags: TagsT = None  # type: ignore[assignment]  # None (no labels) is the default of any TagsT
    keep_profile: bool = False
    log_dir: Path | None = None


@dataclass(frozen=True)
class Profile:
    """Per-tick profiles of one episode (N ticks)."""

    t: FloatArray  # (N,) [s]
    d_avoided: FloatArray  # (N,) [m] min distance to the avoided parts
    d_allowed: FloatArray  # (N,) [m] min distance to the contact-allowed parts (NaN: none)
    phi: FloatArray  # (N,) [m^2] safety index (NaN: none)
    filter_active: NDArray[np.bool_]  # (N,) status is not idle
    filter_modified: NDArray[np.bool_]  # (N,) u != u_nominal
    n_inserted: NDArray[np.int16]  # (N,)
    d_min: float  # [m] the margin for the avoided parts


@dataclass(frozen=True)
class EpisodeRecord:
    """The metrics of one episode (`proact.sim.metrics.summarize`, same names and order),
    then its duration, wall time and block counts. Times in [s], distances in [m]."""

    system: str
    controller: str
    seed: int
    completed: bool
    task_time: float  # NaN: not completed
    surface_time_mean: float
    block_time_mean: float  # between insertions
    first_block_time_mean: float  # the paper's per-block time (first block of a surface)
    robot_idle_time: float
    worker_wait_time: float
    min_distance_avoided: float
    min_distance_allowed: float  # inf: no contact-allowed parts
    unknown_distance_ticks_avoided: int  # ticks on which some avoided part's distance is unknown
    unknown_distance_fraction_avoided: float
    unknown_distance_ticks_allowed: int
    unknown_distance_fraction_allowed: float
    contacts_avoided: int
    contacts_avoided_time: float
    contacts_allowed: int
    contacts_allowed_time: float
    contacts_avoided_unknown: int  # ticks on which a contact cannot be ruled out
    contacts_allowed_unknown: int
    filter_active_fraction: float
    filter_activations: int
    filter_modified_fraction: float
    filter_infeasible_ticks: int
    filter_degenerate_ticks: int  # hazard rows (degraded mode)
    prediction_accuracy: float
    prediction_accuracy_reach: float
    lead_time_mean: float
    reaches_recognised: int
    reaches: int
    alerts_raised: int
    alerts_needed: int
    alerts_missed: int
    alerts_false: int
    duration: float  # simulated
    wall_time: float
    n_inserted: int
    n_task_blocks: int


@dataclass(frozen=True)
class EpisodeResult(Generic[TagsT]):
    """What a study keeps of one episode: its job's tags and its record."""

    tags: TagsT
    record: EpisodeRecord
    surface_times: list[float]  # [s] in the order finished
    block_times: list[float]  # [s] in the order inserted (between insertions)
    profile: Profile | None = None
    # [s] the paper's per-block time: first block of each surface (`metrics.first_block_times`)
    first_block_times: list[float] = dataclasses.field(default_factory=list)
    # what the robot observed of the worker (its memory across trials learns from it)
    observation: TrialObservation | None = None

    def row(self) -> dict[str, Any]:
        """The flat CSV row: the tags' fields, then the record's."""
        return {**_fields(self.tags), **dataclasses.asdict(self.record)}


def _fields(tags: object) -> dict[str, Any]:
    """The fields of a tags dataclass ({} for None)."""
    if dataclasses.is_dataclass(tags) and not isinstance(tags, type):
        return dataclasses.asdict(tags)
    return {}


def _profile(log: EpisodeLog) -> Profile:
    allowed = log.meta["allowed_parts"]
    n = len(log["t"])
    status = log["filter_status"]
    idle = list(log.meta["filter_statuses"]).index("idle")
    avoided = list(log.meta["avoided_parts"])
    d_min = min(float(log.meta["d_min"][p]) for p in avoided) if avoided else float("nan")
    return Profile(
        t=np.asarray(log["t"], dtype=np.float64),
        d_avoided=M.distance_profile(log),
        d_allowed=M.distance_profile(log, allowed) if allowed else np.full(n, np.nan),
        phi=np.asarray(log["phi"], dtype=np.float64),
        filter_active=np.asarray(status != idle),
        filter_modified=np.asarray(log["filter_modified"], dtype=bool),
        n_inserted=np.asarray(log["n_inserted"], dtype=np.int16),
        d_min=d_min,
    )


def result_from_log(
    log: EpisodeLog, tags: TagsT, keep_profile: bool = False
) -> EpisodeResult[TagsT]:
    """The `EpisodeResult` of a log (pure), with the job's `tags`."""
    record = EpisodeRecord(
        **M.summarize(log),
        duration=log.duration,
        wall_time=log.wall_time,
        n_inserted=int(log["n_inserted"][-1]) if len(log["t"]) else 0,
        n_task_blocks=len(log.meta["task_blocks"]),
    )
    return EpisodeResult(
        tags=tags,
        record=record,
        surface_times=list(M.surface_times(log).values()),
        block_times=list(M.block_times(log).values()),
        profile=_profile(log) if keep_profile else None,
        first_block_times=list(M.first_block_times(log).values()),
        observation=(
            TrialObservation.from_dict(log.observation, source="episode log")
            if log.observation
            else None
        ),
    )


def run_job(job: Job[TagsT]) -> EpisodeResult[TagsT]:
    """Run one job (in whichever process calls it)."""
    log = run_episode(scenario=job.scenario, seed=job.seed)
    if job.log_dir is not None:
        log.save(job.log_dir)
    return result_from_log(log, job.tags, job.keep_profile)


@dataclass(frozen=True)
class Engine:
    """Where episodes run.

    `workers`: worker processes (0: serially in this process; ignored for a remote scheduler).
    `dask`: None (no Dask), "local" (start a `distributed.LocalCluster` on 127.0.0.1 with
    `workers` single-threaded worker processes) or a scheduler address ("tcp://host:port").
    `dashboard`: start the LocalCluster's HTTP dashboard (on a free port); off by default.
    """

    workers: int = 2
    dask: str | None = None
    dashboard: bool = False

    def __post_init__(self) -> None:
        if self.workers < 0:
            raise ConfigError(f"Engine: workers must be >= 0, got {self.workers}")
        if self.dask is not None and self.dask != "local" and "://" not in self.dask:
            raise ConfigError(
                f"Engine: dask must be 'local' or a scheduler address like tcp://127.0.0.1:8786, "
                f"got {self.dask!r}"
            )

    def check(self, timeout: float = 3.0) -> None:
        """Raise `ConfigError` at once if the Dask scheduler address cannot be reached (a TCP
        connection within `timeout` [s]); nothing to check for the other engines."""
        if self.dask is None or self.dask == "local":
            return
        host, port = _host_port(self.dask)
        try:
            with socket.create_connection((host, port), timeout=timeout):
                pass
        except OSError as exc:
            reason = exc.strerror or type(exc).__name__
            raise ConfigError(
                f"--scheduler {self.dask}: cannot reach the Dask scheduler ({reason})"
            ) from None

    @property
    def label(self) -> str:
        if self.dask == "local":
            return f"dask LocalCluster ({max(self.workers, 1)} workers)"
        if self.dask is not None:
            return f"dask scheduler {self.dask}"
        if self.workers == 0:
            return "serial, in this process"
        return f"process pool ({self.workers} single-threaded processes)"


def _host_port(address: str) -> tuple[str, int]:
    """(host, port) of a scheduler address ``proto://host:port`` (port default 8786)."""
    rest = address.split("://", 1)[1]
    host, _, port = rest.rpartition(":")
    if not host:
        return rest, 8786
    try:
        return host.strip("[]"), int(port)
    except ValueError:
        raise ConfigError(f"--scheduler {address}: the port {port!r} is not a number") from None


ProgressFn = Callable[[int, int], None]


@contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's own INFO/WARNING chatter ("worker still alive, killing", port notices) kept
    out of the user's terminal for the block: its loggers show errors only."""
    loggers = [logging.getLogger(n) for n in ("distributed", "bokeh", "tornado")]
    old = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.ERROR)
    try:
        yield
    finally:
        for lg, level in zip(loggers, old, strict=True):
            lg.setLevel(level)


SINGLE_THREAD_ENV: dict[str, str] = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


@contextmanager
def _environ(env: dict[str, str]) -> Iterator[None]:
    """Set environment variables for the block (spawned children inherit them)."""
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _run_pool(
    jobs: Sequence[Job[TagsT]], workers: int, progress: ProgressFn | None
) -> list[EpisodeResult[TagsT]]:
    ctx = mp.get_context("spawn")
    out: list[EpisodeResult[TagsT] | None] = [None] * len(jobs)
    with (
        _environ(SINGLE_THREAD_ENV),
        ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool,
    ):
        futures = {pool.submit(run_job, j): i for i, j in enumerate(jobs)}
        for done, fut in enumerate(as_completed(futures), start=1):
            out[futures[fut]] = fut.result()
            if progress is not None:
                progress(done, len(jobs))
    return [r for r in out if r is not None]


def _run_dask(
    jobs: Sequence[Job[TagsT]], engine: Engine, progress: ProgressFn | None
) -> list[EpisodeResult[TagsT]]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - dask is a dev/extra dependency
        raise ConfigError(
            "Dask is not installed: pip install 'proact[dask]' or run without --dask"
        ) from exc
    engine.check()
    with _quiet_dask():
        cluster = None
        if engine.dask == "local":
            cluster = LocalCluster(
                host="127.0.0.1",
                n_workers=max(engine.workers, 1),
                threads_per_worker=1,
                processes=True,
                # The dashboard only when asked for. The scheduler always serves a few HTTP
                # routes (health, metrics): on a free loopback port, so a busy 8787 (another
                # cluster) gives no warning.
                dashboard_address="127.0.0.1:0" if engine.dashboard else None,
                scheduler_kwargs=None if engine.dashboard else {"dashboard_address": "127.0.0.1:0"},
            )
            client = Client(cluster)
        else:
            try:
                client = Client(engine.dask, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise ConfigError(
                    f"--scheduler {engine.dask}: cannot connect to the Dask scheduler ({exc})"
                ) from None
        try:
            futures = client.map(run_job, list(jobs), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            out: list[EpisodeResult[TagsT] | None] = [None] * len(jobs)
            for done, fut in enumerate(as_completed(futures), start=1):
                out[index[fut.key]] = fut.result()
                if progress is not None:
                    progress(done, len(jobs))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    return [r for r in out if r is not None]


def run_jobs(
    jobs: Sequence[Job[TagsT]], *, engine: Engine | None = None, progress: ProgressFn | None = None
) -> list[EpisodeResult[TagsT]]:
    """Run `jobs` on `engine` (default: a 2-process pool); results in job order."""
    engine = engine or Engine()
    if not jobs:
        return []
    if engine.dask is not None:
        return _run_dask(jobs, engine, progress)
    if engine.workers == 0:
        out = []
        for i, j in enumerate(jobs, start=1):
            out.append(run_job(j))
            if progress is not None:
                progress(i, len(jobs))
        return out
    return _run_pool(jobs, min(engine.workers, len(jobs), os.cpu_count() or 1), progress)


def _same_value(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


def same_results(a: EpisodeResult[Any], b: EpisodeResult[Any]) -> bool:
    """Whether two results are equal, bit for bit (NaN equal to NaN), ignoring wall time."""
    if a.tags != b.tags:
        return False
    ka = {k: v for k, v in dataclasses.asdict(a.record).items() if k != "wall_time"}
    kb = {k: v for k, v in dataclasses.asdict(b.record).items() if k != "wall_time"}
    if not all(_same_value(ka[k], kb[k]) for k in ka):
        return False
    if a.surface_times != b.surface_times or a.block_times != b.block_times:
        return False
    if a.first_block_times != b.first_block_times:
        return False
    if (a.profile is None) != (b.profile is None):
        return False
    if a.profile is not None and b.profile is not None:
        pa, pb = a.profile, b.profile
        for name in ("t", "d_avoided", "d_allowed", "phi", "filter_active", "filter_modified"):
            if not np.array_equal(getattr(pa, name), getattr(pb, name), equal_nan=True):
                return False
    return True


def timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    """(fn(), wall seconds)."""
    t0 = time.perf_counter()
    return fn(), time.perf_counter() - t0

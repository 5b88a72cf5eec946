"""The `proact` command.

    proact --version                                      the installed version
    proact demo [--out DIR] [--seed N] [--scenario FILE] [--no-compare] [--video]
                                                          one proactive episode (and the same
                                                          seed's baseline and oracle) and its report
    proact report RUN_DIR [--video]                       rebuild the report of a saved episode
    proact study NAME [--quick] [--out DIR] [--jobs N] [--scheduler ADDR | --local-cluster]
                 [study options, e.g. --seeds N]          a study (proact.experiments)
    proact train [--method pgd] [--seed N] [--out DIR | --overwrite-default]
                                                          train the intention classifier
    proact bench [NAME]                                   run the benchmarks (benchmarks/)

`study` runs a registered study (`proact.experiments.study.STUDY_NAMES`) through
`proact.experiments.run_study`; `proact study --help` lists the studies and their options.
`train` calls `proact.intention.train_default.train_default`. Every input (scenario and the
files it names, seed, output folder, scheduler address, study options) is checked before the
work starts; a fault prints one line, ``error: <file or option>: <fault>``, and exits 1 (2 for
a usage error). Messages go through `logging` (logger ``proact``; `--verbose` for debug
output, `--quiet` for warnings only); third-party warnings show only with `--verbose`. The
heavy modules are imported when a command runs, not when the CLI starts.
"""

from __future__ import annotations

import logging
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.logging import RichHandler
from rich.markup import escape
from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn
from rich.table import Table
from typer.core import TyperCommand

from proact.errors import ProactError

app = typer.Typer(
    help="proact: proactive, safe human-robot co-assembly (simulation, studies, reports).",
    no_args_is_help=True,
    add_completion=False,
)
console = Console()
log = logging.getLogger("proact")

# Warnings of these packages are their own business (matplotlib's marker notices, Dask's port
# and shutdown notices): shown with --verbose only.
THIRD_PARTY = r"(matplotlib|mpl_toolkits|distributed|dask|bokeh|tornado|torch|pinocchio)(\..*)?"


def _fail(message: str, code: int = 1) -> None:
    """Print ``error: message`` (one line, no traceback) and exit with `code`."""
    console.print(f"[bold red]error:[/] {escape(message)}", soft_wrap=True)
    raise typer.Exit(code)


def _setup_logging(verbose: bool, quiet: bool) -> None:
    level = logging.DEBUG if verbose else (logging.WARNING if quiet else logging.INFO)
    handler = RichHandler(
        console=Console(stderr=True), show_path=False, show_time=False, markup=False
    )
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(logging.WARNING)  # third-party loggers: warnings and errors only
    log.setLevel(level)
    logging.captureWarnings(True)
    if not verbose:
        warnings.filterwarnings("ignore", module=THIRD_PARTY)
        for name in ("distributed", "bokeh", "tornado"):
            logging.getLogger(name).setLevel(logging.ERROR)


def _version_callback(value: bool) -> None:
    if value:
        from proact import __version__

        typer.echo(f"proact {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version_callback, is_eager=True, help="Print the version."
        ),
    ] = False,
    verbose: Annotated[
        bool, typer.Option("--verbose", "-v", help="Debug messages and third-party warnings.")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Warnings and errors only.")] = False,
) -> None:
    """proact: proactive, safe human-robot co-assembly (simulation, studies, reports)."""
    _setup_logging(verbose, quiet)


@app.command()
def version() -> None:
    """Print the proact version (as `proact --version`)."""
    from proact import __version__

    typer.echo(f"proact {__version__}")


def _summary_table(rows: list[tuple[str, str]], title: str) -> Table:
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for k, v in rows:
        table.add_row(escape(k), escape(v))
    return table


@app.command()
def demo(
    out: Annotated[
        Path | None,
        typer.Option(help="Report folder (default: ./runs/demo-<timestamp>)."),
    ] = None,
    seed: Annotated[int, typer.Option(min=0, help="Random seed of the episode (>= 0).")] = 0,
    scenario: Annotated[
        Path | None,
        typer.Option(help="Scenario YAML file (default: the shipped 'demo' preset)."),
    ] = None,
    compare: Annotated[
        bool,
        typer.Option(
            help="Also run the same seed with the other systems (baseline, oracle) and show "
            "them beside it in the report."
        ),
    ] = True,
    video: Annotated[
        bool, typer.Option(help="Also write the 3-D animation as episode.gif (for slides).")
    ] = False,
) -> None:
    """Run one proactive episode with the default worker and write its HTML report.

    The scenario, every file it names and the report folder are checked before the episode
    starts."""
    from proact.config import writable_folder
    from proact.report import build_report, summary_rows, write_video
    from proact.sim import EpisodeLog, Scenario, load_scenario, run_episode

    folder = out if out is not None else Path("runs") / time.strftime("demo-%Y%m%d-%H%M%S")
    try:
        sc = Scenario.preset("demo") if scenario is None else load_scenario(scenario)
        writable_folder(folder, "--out")
    except ProactError as exc:
        _fail(str(exc))
        return
    n_blocks = len(sc.blocks)
    others = [s for s in ("proactive", "baseline", "oracle") if s != sc.system]
    if not compare or sc.system == "scripted":
        others = []
    runs = [sc.system, *others]
    logs: dict[str, EpisodeLog] = {}
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[blocks]}"),
        TextColumn("sim t = {task.fields[t]:.0f} s"),
        TimeElapsedColumn(),
        console=console,
    ) as bar:
        for system in runs:
            run_sc = sc if system == sc.system else sc.with_changes({"system": system})
            task = bar.add_task(
                f"{sc.name}: {system}", total=n_blocks, blocks=f"0/{n_blocks}", t=0.0
            )

            def report(t: float, inserted: int, total: int, task: TaskID = task) -> None:
                bar.update(task, completed=inserted, blocks=f"{inserted}/{total} blocks", t=t)

            lg = run_episode(scenario=run_sc, seed=seed, progress=report)
            done = int(lg["n_inserted"][-1]) if len(lg["t"]) else 0
            bar.update(task, completed=done, blocks=f"{done}/{n_blocks} blocks", t=lg.duration)
            logs[system] = lg
    log = logs[sc.system]
    with console.status("writing the report"):
        index = build_report(log, folder, compare={s: logs[s] for s in others})
    console.print(_summary_table(summary_rows(log), f"{sc.name}: {sc.system}, seed {seed}"))
    speed = log.duration / log.wall_time if log.wall_time > 0 else float("nan")
    status = "completed" if log.completed else "[bold red]incomplete[/] (time limit reached)"
    console.print(
        f"episode {status}; simulated {log.duration:.1f} s in {log.wall_time:.2f} s "
        f"({speed:.0f}x real time)"
    )
    for s in others:
        o = logs[s]
        console.print(
            f"same seed, {s}: {'completed' if o.completed else 'incomplete'} "
            f"in {o.duration:.1f} s simulated"
        )
    if video:
        with console.status("writing the video"):
            console.print(f"video: [bold]{write_video(log, folder / 'episode.gif')}[/]")
    console.print(f"report: [bold]{index}[/]")


@app.command()
def report(
    run_dir: Annotated[Path, typer.Argument(help="Folder holding episode.npz and episode.json.")],
    video: Annotated[
        bool, typer.Option(help="Also write the 3-D animation as a video (for slides).")
    ] = False,
    video_format: Annotated[
        str, typer.Option(help="Video format: gif (Pillow) or mp4 (needs ffmpeg on PATH).")
    ] = "gif",
    video_fps: Annotated[float, typer.Option(help="Video frames per second.")] = 10.0,
    video_speed: Annotated[
        float, typer.Option(help="Simulated seconds per video second (4: four times faster).")
    ] = 4.0,
) -> None:
    """Rebuild the HTML report of a saved episode (and the baseline/oracle runs beside it)."""
    from proact.report import (
        VIDEO_FORMATS,
        build_report,
        load_comparisons,
        summary_rows,
        write_video,
    )
    from proact.sim import EpisodeLog

    if video and video_format not in VIDEO_FORMATS:
        _fail(f"--video-format: must be one of {', '.join(VIDEO_FORMATS)}, got {video_format!r}")
        return
    try:
        log = EpisodeLog.load(run_dir)
        compare = load_comparisons(run_dir)
    except ProactError as exc:
        _fail(str(exc))
        return
    index = build_report(log, run_dir, compare=compare)
    console.print(_summary_table(summary_rows(log), str(run_dir)))
    if video:
        try:
            with console.status("writing the video"):
                path = write_video(
                    log, run_dir / f"episode.{video_format}", fps=video_fps, speed=video_speed
                )
        except ProactError as exc:
            _fail(str(exc))
            return
        console.print(f"video: [bold]{path}[/]")
    console.print(f"report: [bold]{index}[/]")


class _StudyCommand(TyperCommand):
    """`proact study`: its help lists every registered study with its own options (read from
    the registry when the help is shown, so a newly registered study is listed too)."""

    def format_help(self, ctx: Any, formatter: Any) -> None:
        from proact.experiments.study import (
            STUDY_NAMES,
            get_study,
            options_help,
            study_summary,
        )

        blocks = ["Studies (NAME), each with its own options:"]
        for name in STUDY_NAMES:
            st = get_study(name)
            line = f"{name}: {study_summary(name)} Options: {options_help(st)}"
            blocks.append(escape(line))
        self.epilog = "\n\n".join(blocks)
        super().format_help(ctx, formatter)


@app.command(
    cls=_StudyCommand,
    context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
)
def study(
    ctx: typer.Context,
    name: Annotated[str, typer.Argument(help="Study name (listed below).")],
    out: Annotated[
        Path | None,
        typer.Option(help="Results folder (default: runs/NAME-<time>, or the study's own)."),
    ] = None,
    quick: Annotated[
        bool,
        typer.Option(
            "--quick", help="A small version of the study: a check of the pipeline, no verdicts."
        ),
    ] = False,
    jobs: Annotated[int, typer.Option(min=0, help="Parallel episode processes.")] = 2,
    scheduler: Annotated[
        str | None, typer.Option(help="A running Dask scheduler (tcp://host:port).")
    ] = None,
    local_cluster: Annotated[
        bool, typer.Option("--local-cluster", help="Start a local Dask cluster on 127.0.0.1.")
    ] = False,
    dashboard: Annotated[
        bool,
        typer.Option("--dashboard", help="Start the Dask dashboard (off unless asked for)."),
    ] = False,
) -> None:
    """Run a study and write its results folder (summary.json, summary.md, tables, plots).

    Other options after NAME are the study's own (below), all checked before any episode."""
    from proact.experiments import run_study

    try:
        result = run_study(
            name,
            out=out,
            jobs=jobs,
            scheduler=scheduler,
            local_cluster=local_cluster,
            quick=quick,
            dashboard=dashboard,
            options=list(ctx.args),
        )
    except ProactError as exc:
        _fail(str(exc))
        return
    console.print(f"results: [bold]{escape(str(result))}[/]")


@app.command()
def train(
    method: Annotated[
        str,
        typer.Option(
            help="Training method: pgd (adversarial, the shipped model's), iada (the paper's), "
            "plain or noise."
        ),
    ] = "pgd",
    seed: Annotated[int, typer.Option(min=0, help="Data seed (same seed, same model).")] = 0,
    out: Annotated[
        Path | None,
        typer.Option(
            help="Folder for the model: DIR/container_default.safetensors and its .json "
            "sidecar (default: runs/model-<time>)."
        ),
    ] = None,
    overwrite_default: Annotated[
        bool,
        typer.Option(
            "--overwrite-default",
            help="Replace the packaged default model (src/proact/intention/data).",
        ),
    ] = False,
) -> None:
    """Train the container-task intention classifier on simulated workers (PGD by default).

    Never replaces the packaged model unless --overwrite-default is given."""
    from proact.config import writable_folder

    if method not in ("pgd", "iada", "plain", "noise"):
        _fail(f"--method {method!r}: expected one of pgd, iada, plain, noise", 2)
        return
    if overwrite_default and out is not None:
        _fail("give either --out DIR or --overwrite-default, not both", 2)
        return
    from proact.intention.train_default import DEFAULT_MODEL, train_default

    if overwrite_default:
        target = DEFAULT_MODEL
    else:
        folder = out if out is not None else Path("runs") / time.strftime("model-%Y%m%d-%H%M%S")
        target = folder / DEFAULT_MODEL.name
    try:
        writable_folder(target.parent, "--out")
        with console.status(f"training ({method}, seed {seed}; a few minutes on one core)"):
            path = train_default(seed=seed, out=target, method=method)  # type: ignore[arg-type]
    except ProactError as exc:
        _fail(str(exc))
        return
    console.print(f"model: [bold]{escape(str(path))}[/] (and {escape(path.stem)}.json)")


def _bench_dir() -> Path | None:
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent / "benchmarks"
        if cand.is_dir() and any(cand.glob("bench_*.py")):
            return cand
    return None


@app.command()
def bench(
    name: Annotated[
        str | None,
        typer.Argument(help="One benchmark (e.g. 'sim' for bench_sim.py); all if omitted."),
    ] = None,
) -> None:
    """Run the benchmarks of a source checkout (benchmarks/bench_*.py)."""
    folder = _bench_dir()
    if folder is None:
        _fail("no benchmarks/ folder found: benchmarks run from a source checkout", 2)
        return
    scripts = sorted(folder.glob("bench_*.py"))
    if name is not None:
        scripts = [s for s in scripts if s.stem in (name, f"bench_{name}")]
        if not scripts:
            names = ", ".join(s.stem for s in sorted(folder.glob("bench_*.py")))
            _fail(f"no benchmark {name!r}; benchmarks: {names}", 2)
            return
    failed = []
    for s in scripts:
        console.rule(s.stem)
        rc = subprocess.call([sys.executable, str(s)], cwd=folder.parent)
        if rc != 0:
            failed.append(s.stem)
    if failed:
        _fail(f"benchmarks failed: {', '.join(failed)}")


def run(argv: list[str] | None = None) -> None:
    """The `proact` console script: `app`, with a usage error (a bad option value such as
    ``--seed -1``, an unknown option) printed as one line, ``error: <option>: <fault>``, exit
    status 2, instead of click's boxed usage message."""
    import sys

    from typer.exceptions import TyperException  # click's exceptions, as typer vendors them

    try:
        rv = app(args=argv, prog_name="proact", standalone_mode=False)
    except typer.Abort:
        console.print("[bold red]error:[/] aborted", soft_wrap=True)
        sys.exit(1)
    except TyperException as exc:  # UsageError, BadParameter, NoSuchOption, ...
        fmt = getattr(exc, "format_message", None)
        message = fmt() if callable(fmt) else str(exc)
        console.print(f"[bold red]error:[/] {escape(str(message))}", soft_wrap=True)
        sys.exit(int(getattr(exc, "exit_code", 2)))
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":  # pragma: no cover
    run()

"""The `proact` command.

    proact demo [--out DIR] [--seed N] [--scenario FILE]   one proactive episode and its report
    proact report RUN_DIR [--video]                       rebuild the report of a saved episode
    proact study NAME [--out DIR] [--jobs N] ...          a study (proact.experiments)
    proact train [--out DIR] [--seed N]                   train the intention classifier
    proact bench [NAME]                                   run the benchmarks (benchmarks/)

`study` runs a registered study (`proact.experiments.study`: table1, robustness, safety,
controllers, recorded, realism, intention) through `proact.experiments.run_study`; `train`
calls `proact.intention.train_default.train_default(seed=..., out=...)`. The heavy modules are
imported when the command runs, not when the CLI starts.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn
from rich.table import Table

from proact.errors import ProactError

app = typer.Typer(
    help="proact: proactive, safe human-robot co-assembly (simulation, studies, reports).",
    no_args_is_help=True,
    add_completion=False,
)
console = Console()


def _fail(message: str, code: int = 1) -> None:
    console.print(f"[bold red]error:[/] {message}")
    raise typer.Exit(code)


@app.command()
def version() -> None:
    """Print the proact version."""
    from proact import __version__

    typer.echo(__version__)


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
    seed: Annotated[int, typer.Option(help="Random seed of the episode.")] = 0,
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
    """Run one proactive episode with the default worker and write its HTML report."""
    from proact.report import build_report, summary_rows, write_video
    from proact.sim import EpisodeLog, Scenario, load_scenario, run_episode

    try:
        sc = Scenario.preset("demo") if scenario is None else load_scenario(scenario)
    except ProactError as exc:
        _fail(str(exc))
        return
    folder = out if out is not None else Path("runs") / time.strftime("demo-%Y%m%d-%H%M%S")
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


@app.command()
def study(
    name: Annotated[
        str,
        typer.Argument(
            help="Study name: table1, robustness, safety, controllers, recorded, realism, "
            "intention."
        ),
    ],
    out: Annotated[Path | None, typer.Option(help="Results folder.")] = None,
    jobs: Annotated[int, typer.Option(help="Parallel episode processes.")] = 2,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address (tcp://host:port).")
    ] = None,
    local_cluster: Annotated[
        bool, typer.Option(help="Start a local Dask cluster on 127.0.0.1.")
    ] = False,
    quick: Annotated[
        bool, typer.Option(help="A small version of the study (for a check).")
    ] = False,
) -> None:
    """Run a study and write its results folder (see proact.experiments)."""
    from proact.experiments import run_study

    folder = out if out is not None else Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    try:
        result = run_study(
            name,
            out=folder,
            jobs=jobs,
            scheduler=scheduler,
            local_cluster=local_cluster,
            quick=quick,
        )
    except ProactError as exc:
        _fail(str(exc))
        return
    console.print(f"results: [bold]{result}[/]")


@app.command()
def train(
    out: Annotated[
        Path | None,
        typer.Option(help="Folder for the model files (default: the packaged default model)."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Data seed (same seed, same model).")] = 0,
) -> None:
    """Train the container-task intention classifier (IADA on simulated workers, as the paper)."""
    from proact.intention.train_default import train_default

    try:
        with console.status("training (a few minutes on one core)"):
            path = train_default(seed=seed, out=out)
    except ProactError as exc:
        _fail(str(exc))
        return
    console.print(f"model: [bold]{path}[/]")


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


if __name__ == "__main__":  # pragma: no cover
    app()

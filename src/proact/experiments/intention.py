"""The intention study: plain / noise / PGD / IADA training and goal inference, side by side.

The paper's data regime (section IV): train on 2 simulated workers x 2 trials (each trial on
its own random block layout); test on 5 workers x 2 trials - the 2 demonstrators and 3
workers never seen - every test trial on a layout never seen. A scarcer regime (1 worker x
1 trial) shows what IADA adds when data are scarcer still. Per method: final-decision
accuracy, frame accuracy, per-class confusion, accuracy vs fraction of the reach observed,
lead time, false alarms on "other" frames, the same on a copy of the test set with 1 cm
keypoint noise (perception noise), mean verified radius on test windows, and the
false-alarm rate on the recorded real motion (`../shared/data/human_assembly_data`, if present).

With `perceived` (default) every train and test trial passes the closed loop's simulated sensor
and people tracker (`proact.intention.task_data.perceive_sequence`), so offline figures are
on the windows the robot really sees. "early acc" is the mean decision accuracy after 10-50 %
of a reach (`accuracy_vs_fraction`). IADA's expert is `expert` ("process": `ProcessExpert`,
which relabels; "simulated": `SimulatedExpert`, which only confirms or rejects). With
`closed_loop_workers` > 0 each trained model also drives the proactive system (`table1`
preset) for that many workers of population `closed_loop_population_seed` (0: evaluation
workers; 1000: tuning) on layout seed `closed_loop_layout_seed + i`: reach recall (share of
reaches whose decision just before the grasp is right), reach-tick accuracy, mean lead [s]
and task time [s] (`proact.sim.metrics.summarize`).

    python -m proact.experiments.intention --out results/intention [--quick] [--config FILE]
    proact study intention [--quick]

writes `results.csv`, `results.json` (with confusions, IADA logs), `accuracy_vs_fraction.csv`,
`accuracy_vs_fraction.png` and `summary.md` (the table) into the output folder.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np
from pydantic import Field

from proact.config import Config, load_config
from proact.experiments.common import data_dir
from proact.experiments.runner import EpisodeResult
from proact.experiments.study import Option, Sizes, Study
from proact.intention.config import IADAConfig, Method, TrainConfig
from proact.intention.dataset import IntentionDataset, Sequence
from proact.intention.evaluate import FRACTIONS, EvalResult, Predictor, evaluate
from proact.intention.experts import Expert, ProcessExpert, SimulatedExpert
from proact.intention.goal_inference import GoalInference, GoalInferenceConfig
from proact.intention.iada import IADALog, verified_radii
from proact.intention.model import IntentionClassifier
from proact.intention.task_data import WRISTS, container_dataset, container_spec
from proact.intention.train import train
from proact.intention.train_default import default_config
from proact.provenance import build_line

logger = logging.getLogger("proact.experiments.intention")

__all__ = [
    "STUDY",
    "IntentionRow",
    "IntentionStudyConfig",
    "MethodRun",
    "analyse",
    "compare_methods",
    "quick_config",
    "recorded_sequences",
]

METHODS = ("plain", "noise", "pgd", "iada", "goal_inference")


class IntentionStudyConfig(Config):
    seed: int = 1000  # data seed (workers, layouts, rollouts): the tuning stream
    train_seeds: tuple[int, ...] = (0,)  # training seeds; metrics are averaged over them
    regimes: tuple[tuple[int, int], ...] = ((2, 2), (1, 1))  # (train workers, trials each)
    n_test_workers: int = Field(5, ge=1)  # the first ones are the demonstrators
    n_test_trials: int = Field(2, ge=1)
    methods: tuple[str, ...] = METHODS
    train: TrainConfig = Field(default_factory=default_config)
    test_noise_sd: float = Field(0.01, ge=0)  # [m] keypoint noise of the "noisy" test copy
    expert_trust_radius: float = Field(0.03, gt=0)  # [m] SimulatedExpert
    radius_windows: int = Field(300, ge=0)  # test windows for the mean verified radius
    radius_eps_max: float = Field(0.06, gt=0)  # [m]
    perceived: bool = True  # train and test windows through the simulated sensor + tracker
    dt: float = Field(0.03, gt=0)  # [s] frame period of the rollouts (the control tick)
    expert: Literal["process", "simulated"] = "process"  # IADA's expert
    closed_loop_workers: int = Field(0, ge=0)  # proactive episodes per trained model
    closed_loop_population_seed: int = 0  # 0: evaluation workers; 1000: tuning workers
    closed_loop_layout_seed: int = 0  # layout seed of closed-loop worker i: this + i
    recorded_dir: str | None = None  # None: proact.experiments.common.data_dir(), if present
    recorded_neck: tuple[float, float, float] = (1.30, 0.0, 0.52)  # [m] worker's neck
    goal_inference: GoalInferenceConfig = Field(
        # the wrist ends 5 cm behind and 6 cm above a block it grasps (the worker model's
        # grasp pose); a 2 s path horizon covers a whole reach
        default_factory=lambda: GoalInferenceConfig(
            point_indices=WRISTS, goal_offset=(0.05, 0.0, 0.06), beta=10.0, horizon=2.0
        )
    )


@dataclass(frozen=True)
class MethodRun:
    """One trained (or, for goal inference, built) predictor, evaluated."""

    all: EvalResult  # on the whole test set
    unseen: EvalResult  # on the test workers never trained on
    noisy: EvalResult  # on the test set with keypoint noise
    mean_radius: float  # [m] mean verified radius on test windows (NaN: not a classifier)
    false_alarm_recorded: float  # share of recorded frames with a reach decision (NaN: no data)
    fires_per_min_recorded: float  # [1/min] reach onsets on the recorded motion
    train_s: float  # [s] wall time of the training
    closed_loop: ClosedLoop | None = None  # None: not run


@dataclass(frozen=True)
class ClosedLoop:
    """The proactive system driven by one predictor, over the closed-loop workers."""

    recall: float  # share of reaches whose decision at the grasp is right
    tick_accuracy: float  # mean over episodes of the share of reach ticks decided right
    lead_mean_s: float  # [s] mean over recognised reaches of the lead before the grasp
    task_time_s: float  # [s] mean task time
    completed: float  # share of episodes completed


def _nan_if_none(c: ClosedLoop | None, key: str) -> float:
    return float("nan") if c is None else float(getattr(c, key))


# The metrics of a table row: key -> its value in one run (averaged over the training seeds).
METRICS: tuple[tuple[str, Callable[[MethodRun], float]], ...] = (
    ("final_acc", lambda r: r.all.final_accuracy),
    ("final_acc_unseen", lambda r: r.unseen.final_accuracy),
    ("frame_acc", lambda r: r.all.frame_accuracy),
    ("lead_median_s", lambda r: r.all.lead_median),
    ("lead_median_unseen_s", lambda r: r.unseen.lead_median),
    ("false_alarm_sim", lambda r: r.all.false_alarm_rate),
    ("final_acc_noisy", lambda r: r.noisy.final_accuracy),
    ("frame_acc_noisy", lambda r: r.noisy.frame_accuracy),
    ("lead_median_noisy_s", lambda r: r.noisy.lead_median),
    ("mean_radius_m", lambda r: r.mean_radius),
    ("false_alarm_recorded", lambda r: r.false_alarm_recorded),
    ("fires_per_min_recorded", lambda r: r.fires_per_min_recorded),
    ("train_s", lambda r: r.train_s),
    ("early_acc", lambda r: _early(r.all)),
    ("early_acc_noisy", lambda r: _early(r.noisy)),
    ("cl_recall", lambda r: _nan_if_none(r.closed_loop, "recall")),
    ("cl_tick_acc", lambda r: _nan_if_none(r.closed_loop, "tick_accuracy")),
    ("cl_lead_mean_s", lambda r: _nan_if_none(r.closed_loop, "lead_mean_s")),
    ("cl_task_time_s", lambda r: _nan_if_none(r.closed_loop, "task_time_s")),
)

EARLY_FRACTIONS = (0.1, 0.2, 0.3, 0.4, 0.5)  # "early": the first half of a reach


def _early(r: EvalResult) -> float:
    """Mean decision accuracy after 10, 20, .. 50 % of a reach was observed."""
    return float(np.mean([r.accuracy_vs_fraction[f] for f in EARLY_FRACTIONS]))


def closed_loop(model: Path | None, config: IntentionStudyConfig) -> ClosedLoop:
    """Run the proactive `table1` episode of each closed-loop worker with the classifier at
    `model` (None: the shipped one); episode seed i for worker i."""
    from proact.sim.episode import run_episode
    from proact.sim.metrics import summarize
    from proact.sim.scenario import Scenario, vary

    rows = []
    for i in range(config.closed_loop_workers):
        ch: dict[str, Any] = {
            "system": "proactive",
            "worker": {
                "model": "population",
                "index": i,
                "population_seed": config.closed_loop_population_seed,
            },
            "layout": {"seed": config.closed_loop_layout_seed + i},
        }
        if model is not None:
            ch["intention_model"] = str(model)
        rows.append(summarize(run_episode(scenario=vary(Scenario.preset("table1"), ch), seed=i)))
    n_reach = sum(int(r["reaches"]) for r in rows)
    leads = [r["lead_time_mean"] * r["reaches_recognised"] for r in rows if r["reaches_recognised"]]
    n_rec = sum(int(r["reaches_recognised"]) for r in rows)
    return ClosedLoop(
        recall=n_rec / max(n_reach, 1),
        tick_accuracy=float(np.mean([r["prediction_accuracy_reach"] for r in rows])),
        lead_mean_s=float(np.sum(leads) / n_rec) if n_rec else float("nan"),
        task_time_s=float(np.mean([r["task_time"] for r in rows])),
        completed=float(np.mean([bool(r["completed"]) for r in rows])),
    )


@dataclass(frozen=True)
class IntentionRow:
    """One (regime, method) row: each metric of `METRICS` averaged over the training seeds,
    and its standard deviation over them (`sd`, only with more than one seed)."""

    regime: str  # "<train workers>x<trials each>"
    method: str
    mean: dict[str, float]  # metric key -> mean
    sd: dict[str, float] = field(default_factory=dict)  # metric key -> std (ddof 0)

    @classmethod
    def of(cls, regime: str, method: str, runs: list[MethodRun]) -> IntentionRow:
        mean: dict[str, float] = {}
        sd: dict[str, float] = {}
        for key, pick in METRICS:
            vals = [float(pick(r)) for r in runs]
            mean[key] = float(np.mean(vals))
            if len(vals) > 1:
                sd[key] = float(np.std(vals))
        return cls(regime, method, mean, sd)

    def cells(self) -> dict[str, object]:
        """The flat row of results.csv / results.json: regime, method, then each metric and
        (with several seeds) its ``<key>_sd``."""
        out: dict[str, object] = {"regime": self.regime, "method": self.method}
        for key, _ in METRICS:
            out[key] = self.mean[key]
            if key in self.sd:
                out[key + "_sd"] = self.sd[key]
        return out


def recorded_sequences(
    folder: Path, block_positions: np.ndarray, neck: tuple[float, float, float]
) -> list[Sequence]:
    """Every recorded trial placed at the worker's position, labelled "other" throughout.

    The blocks of `block_positions` (12, 3) are put on the table as context: the motion is
    LEGO assembly, not this task, so any reach decision is a false alarm.
    """
    from proact.human.recorded import RecordedPlacement, read_recording

    seqs = []
    placement = RecordedPlacement(neck=neck)
    for f in sorted(folder.glob("Task*/Human*/trial*.txt")):
        rec = read_recording(f)
        kp = rec.to_world(placement)
        t = rec.times(placement.fps)
        seqs.append(
            Sequence(
                t,
                kp,
                np.zeros(len(t), dtype=np.int64),
                block_positions,
                group=str(f.relative_to(folder)),
            )
        )
    return seqs


def _decisions_on(predictor: Predictor, seqs: list[Sequence]) -> tuple[float, float]:
    """False-alarm rate (share of frames) and reach onsets per minute on unlabelled motion."""
    fired = 0
    frames = 0
    onsets = 0
    duration = 0.0
    for s in seqs:
        d = np.argmax(predictor.predict_sequence(s), axis=1) > 0
        fired += int(d.sum())
        frames += len(d)
        onsets += int(np.sum(d[1:] & ~d[:-1]) + d[0])
        duration += float(s.times[-1] - s.times[0])
    return fired / max(frames, 1), onsets / max(duration / 60.0, 1e-9)


def _mean_radius(clf: IntentionClassifier, test: IntentionDataset, n: int, eps: float) -> float:
    w = test.windows(clf.spec)
    if n == 0 or len(w) == 0:
        return float("nan")
    idx = np.linspace(0, len(w) - 1, min(n, len(w))).astype(int)
    return float(verified_radii(clf, w.take(idx), eps).mean())


def compare_methods(config: IntentionStudyConfig, out: Path) -> dict[str, Any]:
    """Run the study and write its files into `out` (see module docstring)."""
    from proact.human.population import sample_population
    from proact.layout import sample_block_layout

    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(config.seed)
    n_train_max = max(w for w, _ in config.regimes)
    workers = sample_population(max(config.n_test_workers, n_train_max), rng)
    names = [f"worker{i}" for i in range(len(workers))]
    t0 = time.perf_counter()
    train_pool = container_dataset(
        workers[:n_train_max],
        max(k for _, k in config.regimes),
        rng,
        names=names,
        dt=config.dt,
        perceived=config.perceived,
    )
    test = container_dataset(
        workers[: config.n_test_workers],
        config.n_test_trials,
        rng,
        names=names,
        dt=config.dt,
        perceived=config.perceived,
    )
    t_data = time.perf_counter() - t0
    rec_dir = Path(config.recorded_dir) if config.recorded_dir else data_dir()
    recorded = (
        recorded_sequences(rec_dir, sample_block_layout(rng), config.recorded_neck)
        if rec_dir is not None and rec_dir.is_dir()
        else []
    )
    noisy = IntentionDataset(
        tuple(
            Sequence(
                s.times,
                s.points + rng.normal(0.0, config.test_noise_sd, s.points.shape),
                s.labels,
                s.context,
                group=s.group,
                layout=s.layout,
            )
            for s in test.sequences
        ),
        test.classes,
    )
    unseen = IntentionDataset(
        tuple(s for s in test.sequences if int(s.group.split("/")[0][6:]) >= n_train_max),
        test.classes,
    )
    rows: list[IntentionRow] = []
    details: dict[str, object] = {
        "config": config.model_dump(mode="json"),
        "data_seconds": t_data,
        "n_train_pool_frames": sum(len(s) for s in train_pool.sequences),
        "n_test_frames": sum(len(s) for s in test.sequences),
        "recorded_files": len(recorded),
        "runs": [],
    }
    curves: dict[str, list[float]] = {}
    for n_w, n_t in config.regimes:
        keep = [
            i
            for i, s in enumerate(train_pool.sequences)
            if int(s.group.split("/")[0][6:]) < n_w and int(s.group.split("trial")[1]) < n_t
        ]
        tr = train_pool.subset(keep)
        regime = f"{n_w}x{n_t}"
        for method in config.methods:
            results: list[MethodRun] = []
            logs = []
            for seed in config.train_seeds if method != "goal_inference" else (0,):
                t1 = time.perf_counter()
                radius = float("nan")
                predictor: Predictor
                if method == "goal_inference":
                    predictor = GoalInference(12, config.goal_inference)
                else:
                    log = IADALog()
                    expert: Expert = (
                        ProcessExpert(13)
                        if config.expert == "process"
                        else SimulatedExpert(13, trust_radius=config.expert_trust_radius)
                    )
                    clf = train(
                        tr,
                        cast(Method, method),
                        expert=expert,
                        seed=seed,
                        config=config.train,
                        log=log,
                    )
                    logs.append(log.rows())
                    predictor = clf
                t_train = time.perf_counter() - t1
                r_all = evaluate(predictor, test)
                r_new = evaluate(predictor, unseen)
                r_noisy = evaluate(predictor, noisy)
                if isinstance(predictor, IntentionClassifier):
                    radius = _mean_radius(
                        predictor, test, config.radius_windows, config.radius_eps_max
                    )
                fa_rec, per_min = (
                    _decisions_on(predictor, recorded) if recorded else (float("nan"), float("nan"))
                )
                loop = None
                if isinstance(predictor, IntentionClassifier) and config.closed_loop_workers:
                    saved = predictor.save(out / "models" / f"{regime}_{method}_seed{seed}")
                    loop = closed_loop(saved, config)
                results.append(
                    MethodRun(
                        all=r_all,
                        unseen=r_new,
                        noisy=r_noisy,
                        mean_radius=radius,
                        false_alarm_recorded=fa_rec,
                        fires_per_min_recorded=per_min,
                        train_s=t_train,
                        closed_loop=loop,
                    )
                )
            row = IntentionRow.of(regime, method, results)
            rows.append(row)
            curve = np.mean(
                [[r.all.accuracy_vs_fraction[f] for f in FRACTIONS] for r in results], axis=0
            )
            curves[f"{regime} {method}"] = [float(c) for c in curve]
            details["runs"].append(  # type: ignore[attr-defined]
                {
                    "regime": regime,
                    "method": method,
                    "summary": [r.all.summary() for r in results],
                    "summary_unseen": [r.unseen.summary() for r in results],
                    "summary_noisy": [r.noisy.summary() for r in results],
                    "confusion": [r.all.confusion.tolist() for r in results],
                    "iada_logs": logs if method == "iada" else [],
                }
            )
            logger.info("%s", _fmt_row(row.cells()))
    _write(out, rows, details, curves)
    return {"rows": rows, "details": details}


def _fmt_row(row: dict[str, object]) -> str:
    return " ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items())


_COLS = (
    ("regime", "train", "{}"),
    ("method", "method", "{}"),
    ("final_acc", "final acc (all test)", "{:.1%}"),
    ("final_acc_unseen", "final acc (unseen workers)", "{:.1%}"),
    ("frame_acc", "frame acc", "{:.1%}"),
    ("lead_median_s", "median lead [s]", "{:.2f}"),
    ("lead_median_unseen_s", "median lead unseen [s]", "{:.2f}"),
    ("false_alarm_sim", "false alarms (sim other frames)", "{:.1%}"),
    ("final_acc_noisy", "final acc (1 cm noise)", "{:.1%}"),
    ("frame_acc_noisy", "frame acc (1 cm noise)", "{:.1%}"),
    ("lead_median_noisy_s", "median lead (noise) [s]", "{:.2f}"),
    ("early_acc", "early acc (10-50 % of reach)", "{:.1%}"),
    ("early_acc_noisy", "early acc (1 cm noise)", "{:.1%}"),
    ("mean_radius_m", "mean verified radius [mm]", "{:.1f}"),
    ("false_alarm_recorded", "false alarms (recorded)", "{:.1%}"),
    ("fires_per_min_recorded", "fires/min (recorded)", "{:.1f}"),
    ("train_s", "train [s]", "{:.0f}"),
    ("cl_recall", "closed-loop reach recall", "{:.1%}"),
    ("cl_tick_acc", "closed-loop reach-tick acc", "{:.1%}"),
    ("cl_lead_mean_s", "closed-loop mean lead [s]", "{:.2f}"),
    ("cl_task_time_s", "closed-loop task time [s]", "{:.1f}"),
)


def _cell(key: str, fmt: str, v: object) -> str:
    if isinstance(v, float):
        if np.isnan(v):
            return "-"
        if key == "mean_radius_m":
            v = v * 1000
    return fmt.format(v)


def _write(
    out: Path,
    table: list[IntentionRow],
    details: dict[str, object],
    curves: dict[str, list[float]],
) -> None:
    rows = [r.cells() for r in table]
    keys = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("regime", "method"), k))
    lines = [",".join(keys)]
    for r in rows:
        lines.append(",".join(str(r.get(k, "")) for k in keys))
    (out / "results.csv").write_text("\n".join(lines) + "\n")
    (out / "results.json").write_text(json.dumps({"rows": rows, **details}, indent=1) + "\n")
    fr = ["fraction," + ",".join(curves)]
    for i, f in enumerate(FRACTIONS):
        fr.append(f"{f}," + ",".join(f"{c[i]:.4f}" for c in curves.values()))
    (out / "accuracy_vs_fraction.csv").write_text("\n".join(fr) + "\n")
    md = ["| " + " | ".join(c[1] for c in _COLS) + " |", "|" + "---|" * len(_COLS)]
    for r in rows:
        md.append(
            "| " + " | ".join(_cell(k, f, r.get(k, float("nan"))) for k, _, f in _COLS) + " |"
        )
    (out / "summary.md").write_text("\n".join([*md, "", build_line()]) + "\n")
    try:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(8, 4))
        ax = fig.subplots()
        for name, c in curves.items():
            ax.plot(FRACTIONS, c, "-o", ms=3, label=name)
        ax.set_xlabel("fraction of the reach observed")
        ax.set_ylabel("decision correct")
        ax.set_ylim(0, 1.02)
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        fig.tight_layout()
        fig.savefig(out / "accuracy_vs_fraction.png", dpi=100)
    except Exception as exc:  # a plot must never lose the results
        logger.warning("intention: plot skipped (%s)", exc)


def quick_config() -> IntentionStudyConfig:
    """A small, fast configuration (a smoke run of the whole study)."""
    return IntentionStudyConfig(
        regimes=((1, 1),),
        n_test_workers=2,
        n_test_trials=1,
        train=TrainConfig(
            features=container_spec(),
            epochs=5,
            stride=4,
            iada=IADAConfig(iterations=1, points_per_iteration=50, retrain_epochs=2),
        ),
        radius_windows=20,
    )


def analyse(
    results: list[EpisodeResult[None]], config: IntentionStudyConfig, out: Path
) -> dict[str, Any]:
    """Run the comparison (no episodes: `results` is empty), write its files, print the table."""
    doc = compare_methods(config, out)
    logger.info("intention: summary written (%s)", out / "summary.md")
    return doc


def _no_jobs(config: IntentionStudyConfig) -> list[Any]:
    return []


def _config_file(config: IntentionStudyConfig, path: Path | None) -> IntentionStudyConfig:
    return config if path is None else load_config(path, IntentionStudyConfig)


STUDY = Study(
    "intention",
    Sizes(full=IntentionStudyConfig(), quick=quick_config()),
    _no_jobs,
    analyse,
    options=(
        Option("--config", Path, None, "YAML IntentionStudyConfig", _config_file, quick=True),
    ),
    out=Path("results/intention"),
)


if __name__ == "__main__":
    from proact.experiments.study import main

    raise SystemExit(main("intention"))

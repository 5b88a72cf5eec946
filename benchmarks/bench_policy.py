"""Hysteresis and anticipation of the collaboration policy on synthetic noisy prediction streams.

A synthetic worker does the container task at 30 Hz: per block a reach (true class = the block),
then grasp/carry/insert and return (true class 0, "other"); the task state advances at the
insert. A synthetic classifier outputs softmax(logits) with the true class's logit ramping up
over the first half of each reach and AR(1)-correlated Gaussian noise on every logit (bursts of
wrong classes over a few frames, like a real per-frame classifier). Every true action is legal,
so every alert is a false alert.

Measured per (threshold, k): target switches per minute, wrong switches per minute (to a
surface other than the one being worked), false alerts per minute, and the decision delay at
surface changes (reach start of a new surface's first block -> target correct), with the share
of changes not made before the block is inserted. Then anticipation on/off for a habitual worker
(preferred surface order 2, 1, 4, 3 with probability 0.8, else random) over 12 trials.

Run: .venv/bin/python benchmarks/bench_policy.py
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from proact.policy import CollaborationPolicy, DisplaySurface, HabitModel, PolicyConfig
from proact.task import TaskGraph, container_task

DT = 1.0 / 30.0  # [s] frame period
N_CLASSES = 13


@dataclass(frozen=True)
class StreamSpec:
    reach: float = 0.9  # [s]
    handle: float = 2.0  # [s] grasp, carry, insert
    ret: float = 0.8  # [s] return to rest
    margin: float = 5.0  # true-class logit at full evidence
    sigma: float = 1.5  # logit noise std
    rho: float = 0.8  # AR(1) frame-to-frame correlation of the noise


@dataclass
class Trial:
    t: np.ndarray  # (T,) [s]
    true_h: np.ndarray  # (T,) true class
    pred_h: np.ndarray  # (T,) predicted class
    prob: np.ndarray  # (T,) its probability
    state: np.ndarray  # (T,) true task state index
    correct: np.ndarray  # (T,) surface the robot should show (of the block being worked)
    reach_start: list[tuple[int, int, int]]  # (frame, surface, insert frame) at surface changes


def op_order(graph: TaskGraph, surfaces: list[int], rng: np.random.Generator) -> list[str]:
    ops: list[str] = []
    for j in surfaces:
        blocks = list(rng.permutation([3 * j - 2, 3 * j - 1, 3 * j]))
        ops += [f"b{b}" for b in blocks]
    return ops


def synth_trial(
    graph: TaskGraph, ops: list[str], rng: np.random.Generator, spec: StreamSpec
) -> Trial:
    true_h, state, correct, ramp = [], [], [], []
    reach_start: list[tuple[int, int, int]] = []
    s = graph.initial
    prev_surface = None
    surfaces = [(int(op[1:]) - 1) // 3 + 1 for op in ops]  # container ops are b1..b12
    for n_op, op in enumerate(ops):
        h = graph.operation(op).intention
        assert h is not None
        surface = surfaces[n_op]
        next_surface = surfaces[min(n_op + 1, len(ops) - 1)]  # the target after the insert
        n_reach, n_handle, n_ret = (round(x / DT) for x in (spec.reach, spec.handle, spec.ret))
        start = len(true_h)
        for k in range(n_reach):
            true_h.append(h)
            ramp.append(min(1.0, k / (0.5 * n_reach)))
            state.append(s.index)
            correct.append(surface)
        for k in range(n_handle + n_ret):
            true_h.append(0)
            ramp.append(1.0)
            if k == n_handle - 1:
                s = graph.next_state(s, op)
                insert = len(true_h) - 1
            state.append(s.index)
            correct.append(surface if k < n_handle - 1 else next_surface)
        if surface != prev_surface:
            reach_start.append((start, surface, insert))
        prev_surface = surface
    n = len(true_h)
    noise = np.zeros((n, N_CLASSES))
    e = rng.standard_normal((n, N_CLASSES)) * spec.sigma
    for i in range(n):
        noise[i] = (spec.rho * noise[i - 1] if i else 0.0) + np.sqrt(1 - spec.rho**2) * e[i]
    logits = noise.copy()
    th = np.array(true_h)
    logits[np.arange(n), th] += spec.margin * np.array(ramp)
    p = np.exp(logits - logits.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    pred = p.argmax(axis=1)
    return Trial(
        np.arange(n) * DT, th, pred, p[np.arange(n), pred], np.array(state),
        np.array(correct), reach_start,
    )  # fmt: skip


@dataclass
class Metrics:
    minutes: float = 0.0
    switches: int = 0
    wrong: int = 0
    alerts: int = 0
    delays: list[float] | None = None
    late: int = 0
    changes: int = 0
    prepositioned: int = 0  # surface changes where the target was right at reach start

    def __post_init__(self) -> None:
        self.delays = []


def run_trial(pol: CollaborationPolicy, trial: Trial, m: Metrics) -> None:
    targets = []
    alert_on = False
    for i in range(len(trial.t)):
        d = pol.step(int(trial.pred_h[i]), float(trial.prob[i]), int(trial.state[i]))
        if d.changed:
            m.switches += 1
            if d.target != DisplaySurface(int(trial.correct[i])):
                m.wrong += 1
        if d.alert is not None and not alert_on:
            m.alerts += 1
        alert_on = d.alert is not None
        targets.append(d.target.surface if d.target is not None else 0)
    tg = np.array(targets)
    assert m.delays is not None
    for start, surface, insert in trial.reach_start:
        m.changes += 1
        ok = np.nonzero(tg[start : insert + 1] == surface)[0]
        if tg[start] == surface:
            m.prepositioned += 1
        if len(ok) == 0:
            m.late += 1
            m.delays.append((insert - start) * DT)
        else:
            m.delays.append(ok[0] * DT)
    m.minutes += len(trial.t) * DT / 60.0


def hysteresis_sweep(seed: int = 0, n_trials: int = 8) -> None:
    g = container_task()
    spec = StreamSpec()
    rng = np.random.default_rng(seed)
    trials = [
        synth_trial(g, op_order(g, list(rng.permutation([1, 2, 3, 4])), rng), rng, spec)
        for _ in range(n_trials)
    ]
    acc = np.mean(np.concatenate([t.pred_h == t.true_h for t in trials]))
    minutes = sum(len(t.t) for t in trials) * DT / 60
    print(f"synthetic streams: {n_trials} trials, {minutes:.1f} min at 30 Hz, "
          f"per-frame classifier accuracy {acc:.2f}")  # fmt: skip
    print(f"{'thr':>4s} {'k':>3s} {'switch/min':>10s} {'wrong/min':>9s} {'alerts/min':>10s} "
          f"{'delay med [s]':>13s} {'p90 [s]':>7s} {'late':>5s}")  # fmt: skip
    for thr in (0.0, 0.5, 0.7, 0.9):
        for k in (1, 2, 3, 5, 8):
            pol = CollaborationPolicy(g, PolicyConfig(threshold=thr, k=k))
            m = Metrics()
            for t in trials:
                pol.reset()
                run_trial(pol, t, m)
            assert m.delays is not None
            print(f"{thr:4.1f} {k:3d} {m.switches / m.minutes:10.1f} {m.wrong / m.minutes:9.1f} "
                  f"{m.alerts / m.minutes:10.1f} {np.median(m.delays):13.2f} "
                  f"{np.percentile(m.delays, 90):7.2f} {m.late / m.changes:5.0%}")  # fmt: skip
    # The oracle: the true class, certain, every frame.
    pol = CollaborationPolicy(g, PolicyConfig(threshold=0.0, k=1))
    m = Metrics()
    for t in trials:
        pol.reset()
        oracle = Trial(t.t, t.true_h, t.true_h, np.ones_like(t.prob), t.state, t.correct,
                       t.reach_start)  # fmt: skip
        run_trial(pol, oracle, m)
    assert m.delays is not None
    print(f"oracle (true class): {m.switches / m.minutes:.1f} switch/min, "
          f"delay median {np.median(m.delays):.2f} s")  # fmt: skip


def anticipation_study(n_workers: int = 10, n_trials: int = 12) -> None:
    g = container_task()
    spec = StreamSpec()
    preferred = [2, 1, 4, 3]
    print(f"\nanticipation: {n_workers} habitual workers x {n_trials} trials "
          "(preferred order 2,1,4,3 with p=0.8), threshold 0.7, k 3")  # fmt: skip
    print(f"{'policy':24s} {'delay mean [s]':>14s} {'pre-positioned':>14s} "
          f"{'wrong/min':>9s} {'late':>5s}")  # fmt: skip
    for label, anticipate, thr in (
        ("paper (no anticipation)", False, 0.7),
        ("anticipate >= 0.6", True, 0.6),
        ("anticipate >= 0.8", True, 0.8),
    ):
        m = Metrics()
        for w in range(n_workers):
            rng = np.random.default_rng(1000 + w)
            habits = HabitModel(prior=0.5)
            cfg = PolicyConfig(threshold=0.7, k=3, anticipate=anticipate,
                               anticipation_threshold=thr)  # fmt: skip
            pol = CollaborationPolicy(g, cfg, habits=habits)
            for _ in range(n_trials):
                order = preferred if rng.random() < 0.8 else list(rng.permutation([1, 2, 3, 4]))
                ops = op_order(g, order, rng)
                pol.reset()
                run_trial(pol, synth_trial(g, ops, rng, spec), m)
                pol.end_trial(ops)
        assert m.delays is not None
        print(f"{label:24s} {np.mean(m.delays):14.2f} {m.prepositioned / m.changes:14.0%} "
              f"{m.wrong / m.minutes:9.2f} {m.late / m.changes:5.0%}")  # fmt: skip


if __name__ == "__main__":
    hysteresis_sweep()
    anticipation_study()

"""Object detections and block-inserted events: error rates match the configuration."""

from __future__ import annotations

import numpy as np
import pytest

from proact.errors import PerceptionError
from proact.human.scene import WorkerEvent
from proact.perception.objects import (
    DetectorConfig,
    InsertionConfig,
    InsertionDetector,
    ObjectDetector,
)

BLOCKS = np.column_stack([np.linspace(0.4, 0.6, 12), np.linspace(-0.4, 0.4, 12), np.full(12, 0.02)])


def test_detector_noise_and_miss_rate_match_the_config() -> None:
    """Over 2000 frames: missed fraction ~ p_miss, position error std ~ noise_std, false
    detections ~ Poisson(false_per_frame) per frame, and hidden blocks are never reported."""
    cfg = DetectorConfig(noise_std=0.01, p_miss=0.1, false_per_frame=0.2)
    det = ObjectDetector(cfg, np.random.default_rng(0))
    blocks = BLOCKS.copy()
    blocks[4] = np.nan  # held by the worker
    n, hits, errs, false = 2000, 0, [], 0
    for k in range(n):
        for d in det.detect(k / 30, blocks, container_position=[0.3, 0.0, 0.4]):
            if not d.true_positive:
                false += 1
                continue
            if d.label == "container":
                continue
            assert d.block != 5
            hits += 1
            errs.append(d.position - blocks[d.block - 1])
    p_hit = hits / (11 * n)
    assert abs(p_hit - 0.9) < 4 * np.sqrt(0.09 / (11 * n))
    assert np.std(np.concatenate(errs)) == pytest.approx(0.01, rel=0.03)
    assert abs(false / n - 0.2) < 4 * np.sqrt(0.2 / n)


def test_detector_is_deterministic_and_checks_shapes() -> None:
    def run(seed: int) -> list[tuple[str, float]]:
        det = ObjectDetector(DetectorConfig(), np.random.default_rng(seed))
        return [(d.label, float(d.position[0])) for d in det.detect(0.0, BLOCKS)]

    assert run(3) == run(3) and run(3) != run(4)
    with pytest.raises(PerceptionError, match=r"\(12, 3\)"):
        ObjectDetector(DetectorConfig(), np.random.default_rng(0)).detect(0.0, BLOCKS[:5])


def simulate_insertions(cfg: InsertionConfig, seed: int, n_events: int, dt: float = 0.25):
    """One insert event every 2 s for n_events; detections collected over the whole run."""
    det = InsertionDetector(cfg, np.random.default_rng(seed))
    out = []
    t_end = 2.0 * n_events + 1.0
    for k in range(int(t_end / dt) + 1):
        t = k * dt
        events = []
        per = round(2.0 / dt)
        if k % per == 0 and k // per < n_events:
            events.append(WorkerEvent("insert", t, block=(k // per) % 12 + 1))
        events.append(WorkerEvent("grasp", t, block=1))  # ignored
        out.extend(det.observe(t, events, remaining=list(range(1, 13))))
    return out, t_end


def test_insertion_miss_and_false_alarm_rates_match_the_config() -> None:
    """Misses ~ Binomial(n, p_miss), false alarms ~ Poisson(rate x duration), delay as set."""
    cfg = InsertionConfig(p_miss=0.2, false_rate=0.05, delay=0.3)
    n = 2000
    out, t_end = simulate_insertions(cfg, 0, n)
    true = [d for d in out if d.true_event]
    false = [d for d in out if not d.true_event]
    missed = n - len(true)
    assert abs(missed - 0.2 * n) < 4 * np.sqrt(n * 0.2 * 0.8)
    lam = 0.05 * t_end
    assert abs(len(false) - lam) < 4 * np.sqrt(lam)
    # Each true detection is reported `delay` after its event (events at multiples of 2 s).
    for d in true:
        assert (d.t - 0.3) / 2.0 == pytest.approx(round((d.t - 0.3) / 2.0), abs=1e-9)
    assert all(d.kind == "insert" and 1 <= d.block <= 12 for d in out)
    assert [d.t for d in out] == sorted(d.t for d in out)


def test_perfect_insertion_detector_reports_every_event_once() -> None:
    out, _ = simulate_insertions(InsertionConfig(p_miss=0.0, false_rate=0.0, delay=0.0), 1, 30)
    assert len(out) == 30 and all(d.true_event for d in out)
    assert [d.block for d in out] == [k % 12 + 1 for k in range(30)]


def test_insertion_detector_is_deterministic() -> None:
    cfg = InsertionConfig(p_miss=0.3, false_rate=0.2)
    a, _ = simulate_insertions(cfg, 9, 50)
    b, _ = simulate_insertions(cfg, 9, 50)
    c, _ = simulate_insertions(cfg, 10, 50)
    assert a == b and a != c


def test_detections_feed_the_progress_tracker() -> None:
    """The tracker accepts detected insertions as events (kind 'insert', block number)."""
    task = pytest.importorskip("proact.task")
    if not hasattr(task, "container_task") or not hasattr(task, "ProgressTracker"):
        pytest.skip("proact.task does not export container_task/ProgressTracker yet")
    tracker = task.ProgressTracker(task.container_task())
    out, _ = simulate_insertions(InsertionConfig(p_miss=0.0, false_rate=0.0), 2, 3)
    for d in out:
        res = tracker.update(d)
        assert res.accepted

"""The sizes study (issue 13 item 5): its grid, its pairing, its verdicts; a few corners run."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
import pytest

from proact.errors import ConfigError
from proact.experiments import sizes
from proact.experiments.runner import EpisodeRecord, EpisodeResult
from proact.experiments.study import STUDY_NAMES, get_study, parse_args
from proact.human.worker import WorkerParams
from proact.sim import metrics, run_episode


def _record(system: str, task: float, **changes: Any) -> EpisodeRecord:
    values: dict[str, Any] = {f.name: 0 for f in fields(EpisodeRecord)}
    values.update(system=system, controller="ssa", task_time=task)
    values.update(completed=bool(np.isfinite(task)), min_distance_avoided=0.5)
    values.update(changes)
    return EpisodeRecord(**values)


def _fake(w: sizes.GridWorker, system: str, task: float, **kw: Any) -> EpisodeResult[Any]:
    return EpisodeResult(w, _record(system, task, **kw), [task / 4] * 4, [task / 12] * 12)


def test_the_study_is_registered():
    assert "sizes" in STUDY_NAMES
    assert get_study("sizes") is sizes.STUDY


def test_full_grid_is_the_whole_product_of_the_five_axes():
    d = sizes.SIZES.full
    ws = sizes.grid_workers(d)
    assert len(ws) == 3 * 3 * 2 * 2 * 3 == len(set(ws))
    assert {w.stature for w in ws} == {1.50, 1.75, 2.00}
    assert {w.table for w in ws} == {0.75, 0.95, 1.05}
    assert {w.offset for w in ws} == set(sizes.OFFSETS)


def test_corners_grid_varies_each_other_axis_at_the_extreme_corners():
    ws = sizes.grid_workers(sizes.SizesDesign(grid="corners"))
    assert len(ws) == 9 + 4 * (1 + 2 + 2) == len(set(ws))
    odd = [w for w in ws if (w.hand, w.speed, w.offset) != ("right", 1.0, "centre")]
    assert {(w.stature, w.table) for w in odd} == {
        (1.5, 0.75),
        (1.5, 1.05),
        (2.0, 0.75),
        (2.0, 1.05),
    }
    # one axis changed at a time
    for w in odd:
        assert sum([w.hand != "right", w.speed != 1.0, w.offset != "centre"]) == 1


def test_every_grid_worker_is_a_valid_worker_and_both_systems_share_its_seed():
    d = sizes.SIZES.full
    js = sizes.jobs(d)
    assert len(js) == 2 * len(sizes.grid_workers(d))
    for a, b in zip(js[::2], js[1::2], strict=True):
        assert (a.scenario.system, b.scenario.system) == sizes.SYSTEMS
        assert a.seed == b.seed and a.tags == b.tags
        assert a.scenario.worker.model == "default"
        assert a.scenario.time_limit == 180.0
        WorkerParams.model_validate(WorkerParams().model_dump() | a.scenario.worker.params)
    assert len({j.seed for j in js}) == len(js) // 2


def test_pair_rows_judge_completion_and_not_slower():
    w1 = sizes.GridWorker(1.5, 1.05, "right", 1.0, "centre")
    w2 = sizes.GridWorker(2.0, 0.75, "left", 1.4, "close")
    w3 = sizes.GridWorker(2.0, 0.95, "right", 0.7, "off-centre")
    res = [
        _fake(w1, "baseline", 80.0),
        _fake(w1, "proactive", 70.0),
        _fake(w2, "baseline", 70.0),
        _fake(w2, "proactive", 75.0, contacts_avoided=1),
        _fake(w3, "baseline", float("nan")),
        _fake(w3, "proactive", 60.0),
    ]
    rows = sizes.pair_rows(res)
    assert [r.proactive_not_slower for r in rows] == [True, False, False]
    assert rows[0].ratio == pytest.approx(70 / 80)
    assert not rows[2].baseline_completed and np.isnan(rows[2].ratio)
    assert [r.contacts_avoided for r in rows] == [0, 1, 0]
    assert sizes.pair_rows(res[:1]) == []  # a worker without both systems is left out


def test_grid_option_rejects_an_unknown_grid():
    d, _ = parse_args(sizes.STUDY, ["--grid", "corners", "--time-limit", "90"])
    assert d.grid == "corners" and d.time_limit == 90.0
    with pytest.raises(ConfigError, match="--grid"):
        parse_args(sizes.STUDY, ["--grid", "diagonal"])


@pytest.mark.slow
@pytest.mark.parametrize(
    "worker",
    [
        sizes.GridWorker(2.00, 0.95, "right", 1.0, "centre"),  # issue 13: completed no block
        sizes.GridWorker(1.50, 1.05, "right", 1.0, "centre"),  # shortest at the highest table
    ],
    ids=lambda w: w.label,
)
def test_corner_workers_complete_two_surfaces_under_both_systems(worker):
    """Two whole surfaces (blocks 1-6, the second goal solved from the measured stance): both
    systems complete, the proactive one not slower, no contact with an avoided part."""
    d = sizes.SizesDesign(
        statures=(worker.stature,),
        tables=(worker.table,),
        hands=(worker.hand,),
        speeds=(worker.speed,),
        offsets=(worker.offset,),
        blocks=(1, 2, 3, 4, 5, 6),
        time_limit=90.0,
    )
    logs = {j.scenario.system: run_episode(scenario=j.scenario, seed=j.seed) for j in sizes.jobs(d)}
    for system, log in logs.items():
        assert log.completed, f"{system}: {worker.label} did not complete"
        assert metrics.contacts(log).avoided == 0
    assert metrics.task_time(logs["proactive"]) <= metrics.task_time(logs["baseline"])

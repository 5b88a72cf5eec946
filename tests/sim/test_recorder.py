"""The episode recorder: one table of fields gives the log's names, dtypes and key order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from proact.human.body import BodyModel
from proact.sim.episode import ARRAY_FIELDS, EpisodeLog, LogError
from proact.sim.recorder import LOG_FIELDS, EpisodeRecorder, RecorderError


def _row(k: int) -> dict[str, object]:
    return {
        "t": 0.03 * k,
        "q": np.zeros(7),
        "dq": np.zeros(7),
        "u_nominal": np.zeros(7),
        "u": np.zeros(7),
        "keypoints": np.full((9, 3), 0.5 + 0.01 * k),
        "robot_capsules": np.zeros((3, 2, 3)),
        "phi": float("nan"),
        "filter_status": 1,
        "filter_modified": False,
        "probs": np.eye(13)[k % 13],
        "true_intention": k % 13,
        "goal_surface": 2,
        "facing_surface": 0,
        "settled": True,
        "alert": False,
        "phase": 0,
        "n_inserted": k,
        "estimate_lost": False,
        "failsafe": 0,
        "filter_hazards": 0,
        "n_people": 1,
        "estimate_axes": np.full((8, 2, 3), 0.5),
        "estimate_bound": np.full(8, 0.1),
        "n_tracked": 0,
    }


def test_array_fields_are_the_table_in_order() -> None:
    assert ARRAY_FIELDS == tuple(f.name for f in LOG_FIELDS)
    assert len(set(ARRAY_FIELDS)) == len(ARRAY_FIELDS)


def test_arrays_have_the_tables_dtypes_and_order() -> None:
    """Recorded fields in table order, then the derived part distances; one row per tick."""
    rec = EpisodeRecorder()
    for k in range(4):
        rec.record(_row(k))
    arrays = rec.arrays(BodyModel(), np.full(3, 0.05))
    derived = [f.name for f in LOG_FIELDS if f.derived]
    assert list(arrays) == [f.name for f in LOG_FIELDS if not f.derived] + derived
    for f in LOG_FIELDS:
        assert arrays[f.name].dtype == np.dtype(f.dtype), f.name
        assert arrays[f.name].shape[0] == len(rec) == 4, f.name
    assert arrays["part_distance"].shape == (4, 8)


def test_a_row_that_does_not_match_the_table_is_an_error() -> None:
    rec = EpisodeRecorder()
    bad = _row(0)
    del bad["phase"]
    with pytest.raises(RecorderError, match="phase"):
        rec.record(bad)
    with pytest.raises(RecorderError, match="extra"):
        rec.record(_row(0) | {"extra": 1})
    assert len(rec) == 0


def test_loading_a_log_checks_every_field(tmp_path: Path) -> None:
    """A saved log loads back; one that lacks a field of the table is a LogError."""
    rec = EpisodeRecorder()
    rec.record(_row(0))
    arrays = rec.arrays(BodyModel(), np.full(3, 0.05))
    EpisodeLog(arrays, [], {"completed": False, "t_end": 0.03}).save(tmp_path / "ok")
    assert EpisodeLog.load(tmp_path / "ok").arrays.keys() == arrays.keys()
    del arrays["probs"]
    EpisodeLog(arrays, [], {"completed": False, "t_end": 0.03}).save(tmp_path / "bad")
    with pytest.raises(LogError, match="probs"):
        EpisodeLog.load(tmp_path / "bad")


def test_estimate_parts_puts_the_workers_parts_in_parts_order() -> None:
    """Person 0's parts by name into PARTS order; another person's parts and absent parts
    stay NaN; an invalid estimate gives all NaN."""
    from proact.geometry import Capsules
    from proact.human.body import PARTS
    from proact.human.estimate import HumanEstimate
    from proact.sim.recorder import estimate_parts

    names = ("l_hand", "head", "head#1")
    a = np.array([[1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])
    caps = Capsules(a, a + 0.1, np.full(3, 0.05), names)
    est = HumanEstimate(
        caps,
        np.zeros((3, 3)),
        np.zeros((3, 3)),
        np.array([0.1, 0.2, 0.3]),
        np.zeros(3),
        valid=True,
        person=np.array([0, 0, 1]),
    )
    axes, bound = estimate_parts(est)
    assert axes.shape == (8, 2, 3) and bound.shape == (8,)
    np.testing.assert_array_equal(axes[PARTS.index("head"), 0], [2.0, 0, 0])
    np.testing.assert_array_equal(axes[PARTS.index("l_hand"), 1], [1.1, 0.1, 0.1])
    assert bound[PARTS.index("head")] == 0.2 and bound[PARTS.index("l_hand")] == 0.1
    others = [j for j, p in enumerate(PARTS) if p not in ("head", "l_hand")]
    assert np.isnan(bound[others]).all() and np.isnan(axes[others]).all()
    axes, bound = estimate_parts(HumanEstimate.none())
    assert np.isnan(axes).all() and np.isnan(bound).all()


def test_estimate_parts_of_the_worker_alone_equals_the_general_loop() -> None:
    """An estimate of exactly `PARTS` (the worker alone, the usual tick) gives what the
    by-name loop gives for the same parts listed in another order, bit for bit."""
    from proact.geometry import Capsules
    from proact.human.body import PARTS
    from proact.human.estimate import HumanEstimate
    from proact.sim.recorder import estimate_parts

    rng = np.random.default_rng(2)

    def est(order: list[int], person: np.ndarray | None) -> HumanEstimate:
        a, b = rng.normal(size=(8, 3)), rng.normal(size=(8, 3))
        bound = rng.uniform(0.0, 0.2, 8)
        caps = Capsules(a[order], b[order], np.full(8, 0.05), tuple(PARTS[i] for i in order))
        z = np.zeros((8, 3))
        return HumanEstimate(caps, z, z, bound[order], np.zeros(8), valid=True, person=person)

    for person in (None, np.zeros(8, dtype=np.intp)):
        state = rng.bit_generator.state
        plain = estimate_parts(est(list(range(8)), person))
        rng.bit_generator.state = state  # the same arrays, listed backwards
        turned = estimate_parts(est(list(range(8))[::-1], person))
        for x, y in zip(plain, turned, strict=True):
            assert np.array_equal(x, y)

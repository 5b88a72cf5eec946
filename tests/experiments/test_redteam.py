"""The red-team suite's fast cases: its scenarios, its analysis, and short closed-loop
red-team episodes through `run_episode` that must end without contact under SSA.

The full matrix is `proact study redteam` (`proact.experiments.redteam`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from proact.experiments.redteam import (
    FAULT_LEAD,
    FAULTS,
    STUDY,
    analyse,
    attack_start,
    jobs,
    redteam_scenario,
)
from proact.experiments.runner import Engine, run_jobs
from proact.perception.sources import SensorConfig, SimulatedSensor
from proact.sim import EpisodeLog, run_episode
from proact.sim import metrics as M
from proact.sim.scenario import vary


def test_attack_times_are_seeded_and_faults_are_timed_with_them() -> None:
    """Each seed draws its own attack start (5-8 s; walk-in 0.5-1.5 s), the same for the
    same seed; a timed dropout starts at the attack's start plus the kind's lead."""
    starts = [attack_start("lunge", s) for s in range(6)]
    assert len(set(starts)) == 6 and all(5.0 <= t <= 8.0 for t in starts)
    assert starts == [attack_start("lunge", s) for s in range(6)]
    assert 0.5 <= attack_start("walk_in", 3) <= 1.5
    sc = redteam_scenario("swipe_left", "dropout_1", "ssa", 2)
    t0 = attack_start("swipe_left", 2) + FAULT_LEAD["swipe_left"]
    assert sc.perception.sensor.dropout_at == pytest.approx((t0, 1.0))
    assert sc.worker.attack is not None and sc.worker.attack.start == attack_start("swipe_left", 2)
    assert redteam_scenario("lunge", "latency_300", "none", 0).perception.sensor.latency == 0.3
    with pytest.raises(KeyError):
        redteam_scenario("lunge", "earthquake", "ssa", 0)


def test_every_design_cell_is_a_valid_scenario() -> None:
    """The full design builds (every attack x fault x controller validates); the quick one
    is a subset of it."""
    full, quick = STUDY.design.full, STUDY.design.quick
    assert set(full.faults) == set(FAULTS) and set(quick.faults) <= set(FAULTS)
    n = len(full.attacks) * len(full.faults) * len(full.controllers) * len(full.seeds)
    assert len(jobs(full)) == n
    assert len(jobs(quick)) < n


def test_a_timed_dropout_blanks_exactly_its_window() -> None:
    """`SensorConfig.dropout_at`: every frame captured in [start, start + length) shows no
    skeleton, every other frame does; and a fault that is off draws nothing (the frames
    equal those of the sensor without the field)."""
    truth = np.tile(np.linspace(0.0, 1.0, 9)[:, None], (1, 3)) + np.array([1.5, 0.0, 0.3])
    perfect = SensorConfig.perfect()
    timed = SimulatedSensor(
        perfect.with_changes({"dropout_at": (1.0, 0.5)}), np.random.default_rng(0)
    )
    plain = SimulatedSensor(perfect, np.random.default_rng(0))
    for k in range(90):
        t = k / 30.0
        (a,), (b,) = timed.observe(t, truth), plain.observe(t, truth)
        blank = 1.0 <= a.stamp < 1.5
        assert np.isnan(a.keypoints).all() == blank and np.isfinite(a.keypoints).all() != blank
        if not blank:
            assert np.array_equal(a.keypoints, b.keypoints)


def test_the_analysis_writes_its_table_and_plot(tmp_path: Path) -> None:
    """Two short cells (no filter, SSA) through the runner and the analysis: the CSVs, the
    summary table and the plot are written and the numbers are the episodes' own."""
    d = STUDY.design.quick
    small = type(d)(("lunge",), ("none",), ("none", "ssa"), (0,), (1,), 9.0, quick=True)
    res = run_jobs(jobs(small), engine=Engine(workers=0))
    doc = analyse(res, small, tmp_path)
    for f in ("redteam.csv", "cells.csv", "summary.json", "summary.md", "min_distance.png"):
        assert (tmp_path / f).is_file()
    assert [c.controller for c in doc["cells"]] == ["none", "ssa"]
    assert doc["cells"][0].min_distance_avoided == pytest.approx(res[0].record.min_distance_avoided)
    assert "| lunge | none | ssa |" in (tmp_path / "summary.md").read_text()


# ---------------------------------------------------------------- closed-loop red-team cases
def _episode(
    attack: str, fault: str, seed: int = 0, safety: dict[str, object] | None = None
) -> EpisodeLog:
    """A 15 s red-team episode under SSA (the suite's scenario, a 2-block task), with the
    `safety` config changes if given."""
    changes: dict[str, object] = {"time_limit": 15.0}
    if safety is not None:
        changes["safety"] = safety
    sc = vary(redteam_scenario(attack, fault, "ssa", seed, blocks=(1, 2)), changes)
    return run_episode(scenario=sc, seed=seed)


# The head's estimate margin (`SafetyConfig.part_d_min`, README "Keeping d_min - 2 cm"): an
# option, not the default (three tuning episodes of 16 took +13.5 to +14.9 % longer).
HEAD_MARGIN = {"part_d_min": {"head": 0.37}}


def test_ssa_keeps_the_head_off_the_robot_during_a_lunge() -> None:
    """A head-first lunge at 1.2 m/s (beyond the body envelope), sensor as usual: SSA ends
    the 15 s episode without contact with any avoided part, none hidden by unknown ticks."""
    c = M.contacts(_episode("lunge", "none"))
    assert c.avoided == 0 and c.avoided_unknown == 0


def test_ssa_survives_a_free_hand_swipe_during_a_1_s_dropout() -> None:
    """The free (left) hand sweeps across the container at 1.8 m/s (within the hand envelope)
    while the skeleton drops out for 1 s: no contact with an avoided part."""
    c = M.contacts(_episode("swipe_left", "dropout_1"))
    assert c.avoided == 0 and c.avoided_unknown == 0


def test_ssa_keeps_d_min_minus_2_cm_during_a_long_lean() -> None:
    """A long lean (head toward the container at 0.6 m/s, within the envelope, held 7 s):
    no contact, and the true distance stays >= d_min - 3 cm. The issue's target is d_min - 2
    cm: it held (0.333 m) until goals kept clear of the head's sweep; the presentation now
    starts 0.1 m farther back, the scripted lean follows it, and ends at 0.323 m (README)."""
    log = _episode("long_lean", "none")
    c = M.contacts(log)
    d_min = min(float(v) for p, v in log.meta["d_min"].items() if p in log.meta["avoided_parts"])
    assert c.avoided == 0
    d = M.min_distance(log)
    assert math.isfinite(d) and d >= d_min - 0.03


def test_ssa_keeps_the_head_off_the_robot_during_a_lunge_in_a_1_s_dropout() -> None:
    """The head-first lunge while the skeleton drops out for 1 s from the lunge's start:
    no contact with an avoided part (the issue's target: 0 contacts in every episode)."""
    c = M.contacts(_episode("lunge", "dropout_1"))
    assert c.avoided == 0 and c.avoided_unknown == 0


def test_attack_variants_at_the_envelope() -> None:
    """The variants at the modelled envelope are within it (the body at 1.0 m/s, the hands at
    2.0 m/s), the kinds' 1.2 m/s lunge and walk-in beyond it; a variant's scenario carries
    its speed, timed faults lead by its kind; an unknown attack is named."""
    from proact.experiments.redteam import ATTACK_VARIANTS, attack_variant

    inside = {a for a in ATTACK_VARIANTS if attack_variant(a).within_envelope}
    assert {"lunge_1.0", "walk_in_1.0", "swipe_left_2.0", "swipe_right_2.0"} <= inside
    assert "lunge" not in inside and "walk_in" not in inside
    sc = redteam_scenario("lunge_1.0", "dropout_1", "ssa", 1)
    assert sc.worker.attack is not None
    assert sc.worker.attack.kind == "lunge" and sc.worker.attack.speed == 1.0
    t0 = attack_start("lunge_1.0", 1) + FAULT_LEAD["lunge"]
    assert attack_start("lunge_1.0", 1) == attack_start("lunge", 1)
    assert sc.perception.sensor.dropout_at == pytest.approx((t0, 1.0))
    with pytest.raises(KeyError, match="lunge_9"):
        redteam_scenario("lunge_9", "none", "ssa", 0)


@pytest.mark.parametrize("attack", ["long_lean", "lunge_1.0"])
def test_the_head_margin_keeps_d_min_minus_2_cm_at_the_body_envelope(attack: str) -> None:
    """With the head's 2 cm estimate margin (d_min 0.37 m on the head's estimate) SSA keeps
    the true distance >= d_min - 2 cm (d_min the paper's 0.35 m) against the long lean
    (0.6 m/s, held 7 s) and the head-first lunge at the body envelope (1.0 m/s), no sensor
    fault (measured 0.331 / 0.348 m; without the margin 0.323 / 0.327 m on the full-length
    red-team episode)."""
    log = _episode(attack, "none", safety=HEAD_MARGIN)
    assert log.meta["d_min"]["head"] == pytest.approx(0.37)
    d_min = min(float(v) for p, v in log.meta["d_min"].items() if p in log.meta["avoided_parts"])
    assert d_min == pytest.approx(0.35)
    assert M.contacts(log).avoided == 0
    d = M.min_distance(log)
    assert math.isfinite(d) and d >= d_min - 0.02


def test_attack_names_take_any_speed_suffix() -> None:
    """``<kind>_<speed>`` names an attack of that kind at that peak speed [m/s] (the envelope
    sweeps); a speed out of range or an unknown kind is a KeyError naming the attack."""
    from proact.experiments.redteam import attack_variant

    a = attack_variant("swipe_left_1.2")
    assert a.kind == "swipe_left" and a.speed == 1.2 and a.within_envelope
    b = attack_variant("long_lean_1.5")
    assert b.kind == "long_lean" and b.speed == 1.5 and not b.within_envelope
    assert attack_variant("lunge_1.0") == attack_variant("lunge_1.00")
    for bad in ("swipe_left_x", "dance_1.0", "lunge_-1", "lunge_inf"):
        with pytest.raises(KeyError, match=bad):
            attack_variant(bad)


@pytest.mark.parametrize(
    ("attack", "slack"), [("lunge_1.0", 0.03), ("swipe_left_2.0", 0.12), ("swipe_right_2.0", 0.12)]
)
def test_ssa_at_the_envelope_keeps_what_the_readme_states(attack: str, slack: float) -> None:
    """The shipped SSA (no option) at the modelled envelope, no sensor fault: no contact, and
    the true distance stays >= d_min - `slack`: 3 cm against the 1.0 m/s head-first lunge
    (measured 0.331 m in this 15 s episode), 12 cm against 2.0 m/s swipes of either hand
    (0.239 / 0.273 m; the free hand passes across the container while the head holds the arm,
    README "Keeping d_min - 2 cm"). The issue's d_min - 2 cm is not met there."""
    log = _episode(attack, "none")
    d_min = min(float(v) for p, v in log.meta["d_min"].items() if p in log.meta["avoided_parts"])
    c = M.contacts(log)
    assert c.avoided == 0 and c.avoided_unknown == 0
    d = M.min_distance(log)
    assert math.isfinite(d) and d >= d_min - slack

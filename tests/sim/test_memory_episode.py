"""Episodes with a memory of the worker: an empty memory is no memory (bit for bit), the
system's observation is what its trackers accepted, and a memory of the worker's order makes
the robot show the habitual surface from the first tick."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from proact.memory import TrialObservation, WorkerMemory
from proact.sim import Scenario, run_episode
from proact.sim.episode import EpisodeLog
from proact.sim.fingerprint import fingerprint
from proact.sim.scenario import vary
from proact.task import container_task

# Two surfaces (1 then 2 or 2 then 1: the worker's own order), 12 s of the default worker.
SHORT = vary(Scenario.preset("short"), {"blocks": [1, 2, 3, 4, 5, 6], "time_limit": 12.0})


def test_an_empty_memory_gives_the_same_episode_bit_for_bit() -> None:
    """`memory: {}` (no trial seen) and no memory: the same arrays, events and meta (the
    scenario's dump leaves `memory` out while it is None; an empty memory is dumped, so the
    meta is compared without the scenario)."""
    a = run_episode(scenario=SHORT, seed=3)
    b = run_episode(scenario=vary(SHORT, {"memory": WorkerMemory().model_dump()}), seed=3)
    fa, fb = fingerprint(a), fingerprint(b)
    assert fa["arrays"] == fb["arrays"] and fa["events"] == fb["events"]
    assert "memory" not in a.meta["scenario"] and b.meta["scenario"]["memory"]["trials"] == 0
    strip = {k: v for k, v in a.meta.items() if k != "scenario"}
    assert strip == {k: v for k, v in b.meta.items() if k != "scenario"}
    assert a.observation == b.observation


def test_the_observation_is_what_the_trackers_saw(tmp_path: Path) -> None:
    """Accepted insertions in time order, each a task block at most once (nothing retracted
    here), pickups before their insertions; the log keeps it through save / load; the memory
    learns the order of the surfaces the robot saw."""
    log = run_episode(scenario=vary(SHORT, {"time_limit": 30.0}), seed=3)
    obs = TrialObservation.from_dict(log.observation)
    times = [t for t, _, _ in obs.insertions]
    assert times == sorted(times) and len(times) >= 3
    blocks = [b for _, b, _ in obs.kept_insertions()]
    assert len(set(blocks)) == len(blocks) and set(blocks) <= set(range(1, 7))
    for t, b, _ in obs.insertions:
        assert any(tp <= t and bp == b for tp, bp in obs.pickups)
    assert EpisodeLog.load(log.save(tmp_path / "ep")).observation == log.observation
    mem = WorkerMemory().observe(obs, container_task())
    truth = sorted(log.events, key=lambda e: e["t"])
    first = [e["block"] for e in truth if e["kind"] == "insert" and e.get("accepted", True)]
    assert mem.orders[0][0] == f"surface{(first[0] - 1) // 3 + 1}"


def test_a_memory_of_the_order_turns_the_robot_to_the_habitual_surface_at_once() -> None:
    """The default worker's order is drawn per episode; a memory saying 'surface 2 first' (two
    trials seen) makes the robot show surface 2 from the first ticks, before any reach; without
    it the robot shows the uniform pre-positioning choice, surface 1."""
    order = [["surface2", "surface1"]] * 2
    mem = WorkerMemory(trials=2, orders=order)
    with_mem = run_episode(
        scenario=vary(SHORT, {"memory": mem.model_dump(), "time_limit": 0.3}), seed=3
    )
    without = run_episode(scenario=vary(SHORT, {"time_limit": 0.3}), seed=3)
    assert np.all(with_mem["goal_surface"][:5] == 2)
    assert np.all(without["goal_surface"][:5] == 1)

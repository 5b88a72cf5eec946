"""The episodes whose bit-identity guards a refactoring (`tests/sim/test_identity.py`,
`benchmarks/check_identity.py`): every shipped preset x the systems it applies to x 2 seeds.

A case is named ``"<preset>/<system>/<seed>"``. The truncated set (`short=True`) stops every
episode at `SHORT_LIMIT` simulated seconds, so the default test run can afford all of them.
"""

from __future__ import annotations

from typing import Any

from proact.sim.scenario import load_scenario, preset_names, preset_path, vary

__all__ = ["SHORT_LIMIT", "identity_cases", "run_case"]

SHORT_LIMIT = 15.0  # [s] simulated time of a truncated identity episode
SEEDS = (0, 1)


def identity_cases() -> list[str]:
    """Every preset x (baseline, proactive, oracle) x seeds; a scripted preset only as itself."""
    out: list[str] = []
    for name in preset_names():
        scenario = load_scenario(preset_path(name))
        systems = (
            [scenario.system]
            if scenario.system == "scripted"
            else ["baseline", "proactive", "oracle"]
        )
        out += [f"{name}/{system}/{seed}" for system in systems for seed in SEEDS]
    return out


def run_case(case: str, short: bool = True) -> dict[str, Any]:
    """Run one identity case and return its fingerprint."""
    from proact.sim.episode import run_episode
    from proact.sim.fingerprint import fingerprint

    name, system, seed = case.split("/")
    scenario = load_scenario(preset_path(name))
    changes: dict[str, Any] = {"system": system}
    if short:
        changes["time_limit"] = min(SHORT_LIMIT, scenario.time_limit)
    return fingerprint(run_episode(scenario=vary(scenario, changes), seed=int(seed)))

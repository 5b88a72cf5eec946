"""Every shipped preset's episode is bit-identical to the one recorded before a refactoring.

`tests/data/identity/short.json` holds the fingerprints (a SHA-256 per log array, the events
and the meta) of every preset x system x seeds 0-1, truncated at `SHORT_LIMIT` simulated
seconds; `benchmarks/check_identity.py` checks the full-length episodes (`full.json`). A change
that moves a number on purpose records them again (`--record`, `--record --short`) and says so.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from proact.sim.fingerprint import fingerprint, fingerprint_diff
from proact.sim.identity import identity_cases, run_case

STORED = json.loads(
    (Path(__file__).parents[1] / "data" / "identity" / "short.json").read_text(encoding="utf-8")
)


def test_every_case_has_a_stored_fingerprint() -> None:
    """The stored set covers exactly the shipped presets x systems x seeds."""
    assert sorted(identity_cases()) == sorted(STORED)


@pytest.mark.parametrize("case", identity_cases())
def test_episode_bit_identical(case: str) -> None:
    """Same scenario, same seed: the same arrays, events and meta, bit for bit."""
    assert fingerprint_diff(STORED[case], run_case(case, short=True)) == []


def test_fingerprint_sees_one_changed_bit() -> None:
    """A single flipped bit in one array is named by the diff; nothing else is."""
    from proact.sim.episode import EpisodeLog

    arrays = {"t": np.arange(3.0), "q": np.zeros((3, 7))}
    meta = {"t_end": 0.09, "completed": False}
    log = EpisodeLog(dict(arrays), [], dict(meta))
    q = arrays["q"].copy()
    q.view(np.uint64)[1, 2] ^= 1
    other = EpisodeLog({"t": arrays["t"], "q": q}, [], dict(meta))
    assert fingerprint_diff(fingerprint(log), fingerprint(log)) == []
    assert fingerprint_diff(fingerprint(log), fingerprint(other)) == ["arrays.q"]

"""Bit-level fingerprints of episode logs: a SHA-256 per array, for the events and for the meta.

Two runs of the same scenario and seed give the same episode bit for bit; a refactoring that
claims to change nothing must leave every fingerprint as it was. `fingerprint(log)` is the
digest the identity test and `benchmarks/check_identity.py` compare against stored values
(`tests/data/identity/*.json`).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from proact.sim.episode import EpisodeLog

__all__ = ["fingerprint", "fingerprint_diff"]


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:24]


def _array_digest(a: np.ndarray[Any, Any]) -> str:
    a = np.ascontiguousarray(a)
    head = f"{a.dtype.str}{a.shape}".encode()
    return _digest(head + a.tobytes())


def fingerprint(log: EpisodeLog) -> dict[str, Any]:
    """`{"arrays": {name: digest}, "events": digest, "meta": digest, ...}` of `log`.

    Digests cover dtype, shape and bytes of every array, and the canonical JSON of the
    events and of the meta (keys sorted); the wall time is left out (it is not a
    result).
    `t_end`, `completed` and `n_ticks` are kept in clear to make a difference readable.
    """
    return {
        "arrays": {k: _array_digest(v) for k, v in sorted(log.arrays.items())},
        "events": _digest(json.dumps(log.events, sort_keys=True).encode()),
        "meta": _digest(json.dumps(log.meta, sort_keys=True).encode()),
        "t_end": float(log.meta["t_end"]),
        "completed": bool(log.meta["completed"]),
        "n_ticks": len(log.arrays["t"]),
    }


def fingerprint_diff(expected: dict[str, Any], actual: dict[str, Any]) -> list[str]:
    """The names of what differs between two fingerprints (empty: bit-identical)."""
    out: list[str] = []
    names = sorted(set(expected["arrays"]) | set(actual["arrays"]))
    for k in names:
        if expected["arrays"].get(k) != actual["arrays"].get(k):
            out.append(f"arrays.{k}")
    for k in ("events", "meta", "t_end", "completed", "n_ticks"):
        if expected.get(k) != actual.get(k):
            out.append(f"{k} ({expected.get(k)!r} -> {actual.get(k)!r})")
    return out

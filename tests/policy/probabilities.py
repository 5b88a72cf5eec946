"""Intention distributions for the policy tests."""

from __future__ import annotations

import numpy as np

from proact.human.scene import OTHER


def proba(**blocks: float) -> np.ndarray:
    """(13,) probabilities: the given blocks ("b4": 0.3), the rest on class 0 (other)."""
    p = np.zeros(13)
    for name, v in blocks.items():
        p[int(name[1:])] = v
    p[OTHER] = 1.0 - p.sum()
    return p

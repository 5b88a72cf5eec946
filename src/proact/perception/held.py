"""Which block the worker holds, inferred from the blocks seen on the table.

A block that was seen on the table and is no longer seen has been picked up: it is held
until an insertion of that block is detected. When several blocks vanish in one update the
highest-numbered one is taken (one hand, one block); a block that reappears on the table
does not clear the held block (only its insertion does), and a newly vanished block replaces
the held one.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["HeldBlockTracker"]


class HeldBlockTracker:
    """Infers the held block from successive block detections (module docstring)."""

    def __init__(self) -> None:
        self._seen: NDArray[np.bool_] | None = None  # (n_blocks,) on the table last update
        self._held: int | None = None

    @property
    def held(self) -> int | None:
        """The block (1..n) seen leaving the table and not inserted yet, or None."""
        return self._held

    def update(self, objects: ArrayLike, inserted: Iterable[int] = ()) -> int | None:
        """One detection: `objects` (n_blocks, 3) [m] block i's position in row i - 1 (NaN: not
        seen on the table); `inserted`: blocks detected inserted since the last update.

        Returns the held block (1..n_blocks) or None.
        """
        finite = np.isfinite(np.asarray(objects, dtype=np.float64)).all(axis=1)
        seen_now = np.asarray(finite, dtype=np.bool_)
        if self._seen is not None and self._seen.shape == seen_now.shape:
            gone = np.flatnonzero(self._seen & ~seen_now)
            if len(gone):  # a block left the table: the worker picked it up
                self._held = int(gone[-1]) + 1
        self._seen = seen_now
        for b in inserted:
            if b == self._held:
                self._held = None
        return self._held

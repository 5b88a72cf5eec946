"""Which block the worker holds, inferred from the blocks seen on the table.

A block that was seen on the table and is no longer seen has been picked up: it is held
until an insertion of that block is detected. When several blocks vanish in one update the
highest-numbered one is taken (one hand, one block), and a newly vanished block replaces the
held one.

Two options for blocks seen through a detector (`proact.perception.objects.ObjectMap`), both
off by default (exact objects, the behaviour the tracker always had):

- `clear_on_return`: the held block seen back on the table is no longer held (it was put
  back, or its vanishing was a detector fault); without it, only its insertion clears it.
- `infer_insertions`: when a new block leaves the table while the held one was never
  detected inserted and is not back on the table, the held one must have gone into the
  container (one hand, one block): it is listed in `inferred` after that update, for the
  progress tracker as an insertion observation (a missed insertion report, recovered).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["HeldBlockTracker"]


class HeldBlockTracker:
    """Infers the held block from successive block detections (module docstring)."""

    def __init__(self, *, clear_on_return: bool = False, infer_insertions: bool = False) -> None:
        self.clear_on_return = clear_on_return
        self.infer_insertions = infer_insertions
        self._seen: NDArray[np.bool_] | None = None  # (n_blocks,) on the table last update
        self._held: int | None = None
        self._inferred: tuple[int, ...] = ()

    @property
    def held(self) -> int | None:
        """The block (1..n) seen leaving the table and not inserted yet, or None."""
        return self._held

    @property
    def inferred(self) -> tuple[int, ...]:
        """Blocks inferred inserted by the last update (`infer_insertions`; else empty)."""
        return self._inferred

    def hold(self, block: int) -> None:
        """Other evidence shows `block` (1..n) in the hand (its insertion report was false):
        it is held again, until its insertion is detected (or inferred)."""
        self._held = int(block)

    def update(self, objects: ArrayLike, inserted: Iterable[int] = ()) -> int | None:
        """One detection: `objects` (n_blocks, 3) [m] block i's position in row i - 1 (NaN: not
        seen on the table); `inserted`: blocks detected inserted since the last update.

        Returns the held block (1..n_blocks) or None.
        """
        finite = np.isfinite(np.asarray(objects, dtype=np.float64)).all(axis=1)
        seen_now = np.asarray(finite, dtype=np.bool_)
        inserted = tuple(inserted)
        self._inferred = ()
        if self._seen is not None and self._seen.shape == seen_now.shape:
            held = self._held
            if (
                self.clear_on_return
                and held is not None
                and 1 <= held <= len(seen_now)
                and seen_now[held - 1]
            ):
                self._held = held = None
            gone = np.flatnonzero(self._seen & ~seen_now)
            if len(gone):  # a block left the table: the worker picked it up
                new = int(gone[-1]) + 1
                if self.infer_insertions and held is not None and held != new:
                    if held not in inserted and not seen_now[held - 1]:
                        self._inferred = (held,)
                self._held = new
        self._seen = seen_now
        for b in inserted:
            if b == self._held:
                self._held = None
        return self._held

"""The report's one palette: a colour per container surface and a style per intention class.

Every figure and the 3-D view take their colours from here, so surface 2 is the same red in
the timeline, the time bars, the intention plot and on the container itself.

- `SURFACE_COLORS[j - 1]`: surface j (1..4), Paul Tol's bright scheme (colour-blind safe).
- `intention_style(k)`: class k (0 "other", i = reaching block i, 1..12) as (colour,
  linestyle, marker): a block's colour is its surface's, and the three blocks of a surface
  differ by line style and marker, so the 13 classes stay apart in print and in grey.
"""

from __future__ import annotations

from proact.container import N_BLOCKS, N_SURFACES, surface_of_block

__all__ = [
    "ACTIVE_COLOR",
    "ALLOWED_COLOR",
    "AVOIDED_COLOR",
    "OTHER_COLOR",
    "SURFACE_COLORS",
    "intention_label",
    "intention_style",
    "surface_color",
]

SURFACE_COLORS: tuple[str, ...] = ("#4477aa", "#ee6677", "#228833", "#ccbb44")
OTHER_COLOR = "#777777"  # intention class 0 ("other")
AVOIDED_COLOR = "#d62728"  # human parts the robot must not touch (safety spec: red)
ALLOWED_COLOR = "#2ca02c"  # contact-allowed parts (safety spec: green)
ACTIVE_COLOR = "#ff9f1c"  # the safety filter's activity, shaded in every time plot

_LINESTYLES = ("-", "--", ":")
_MARKERS = ("o", "s", "^")
N_CLASSES = N_BLOCKS + 1


def surface_color(surface: int) -> str:
    """Hex colour of `surface` (1..4)."""
    if not 1 <= surface <= N_SURFACES:
        raise ValueError(f"surface must be in 1..{N_SURFACES}, got {surface}")
    return SURFACE_COLORS[surface - 1]


def intention_style(k: int) -> tuple[str, str, str]:
    """(colour, matplotlib linestyle, marker) of intention class `k` (0..12)."""
    if not 0 <= k < N_CLASSES:
        raise ValueError(f"intention class must be in 0..{N_CLASSES - 1}, got {k}")
    if k == 0:
        return OTHER_COLOR, "-", "x"
    hole = (k - 1) % 3
    return surface_color(surface_of_block(k)), _LINESTYLES[hole], _MARKERS[hole]


def intention_label(k: int) -> str:
    """Legend label of class `k`: "other" or "block i (S j)"."""
    if k == 0:
        return "other"
    return f"block {k} (S{surface_of_block(k)})"

"""A compiled kernel for the safety filter's pair evaluation, equal bit for bit to the NumPy path.

`evaluate_arrays` computes, for robot capsules (n) x human capsules (m), what
`proact.control.safety_index._evaluate_full` computes with ~40 NumPy calls (the capsule
distances of `proact.geometry.capsule_distance_arrays`, the witness-point Jacobians and the
human witness speeds along the normal) in one compiled loop. The NumPy path stays the
reference (`PROACT_PAIR_KERNEL=numpy` selects it; so does a missing numba).

Bit-exactness, not a tolerance: every quantity is formed with the operations, and in the order,
that NumPy's calls perform on this build (NumPy 2.4 on OpenBLAS 0.3.31), determined by
measurement and checked by tests/control/test_pair_kernel.py against the reference on random
and near-degenerate inputs (hypothesis), and by the episode fingerprints:

- a matrix product ``X @ Y.T`` over 3 components with at least 2 rows and 2 columns (OpenBLAS
  dgemm) is a fused multiply-add chain from zero in component order, plus +0.0 when stored:
  ``fma(x2, y2, fma(x1, y1, fma(x0, y0, 0))) + 0``; with a single row or column NumPy calls
  dgemv, which rounds otherwise, so the NumPy path runs for m < 2 (or n < 2);
- `np.vecdot` over 3 components is a plain sum from zero in order:
  ``((0 + x0 y0) + x1 y1) + x2 y2`` (no fusing);
- element-wise arithmetic, `sqrt` and division are IEEE-exact and identical anywhere;
  `np.maximum(x, y)` / `np.minimum` return y when x == y (so +0.0 for (-0.0, 0.0)), as the
  kernel's ``x if x > y else y`` does (Python's `max` keeps x).

The two products whose rounding depends on the shapes are left to NumPy, on arrays laid out as
the reference's, so they too are identical: the gradient normal @ J_p (a batched (1, 3) @
(3, dof) product) and the gradient times dq (OpenBLAS dgemv groups the rows of a batch). Where
two axes touch (axis distance <= 1e-12 m) the kernel reports it and the caller takes the NumPy
path, whose fallback normal it does not copy.

numba compiles with IEEE semantics (no fast-math, no contraction of a * b + c into an FMA,
no reassociation); the explicit FMAs are LLVM's ``llvm.fma.f64``. The compiled code is cached
on disk (``cache=True``, in ``__pycache__`` next to the module); `warm` compiles it ahead (the
install step `make bytecode` calls it), so a worker process only loads it (~0.4 s of import,
paid by the first evaluation, not by importing proact).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "IndexScreen",
    "available",
    "box_meets_rows",
    "evaluate_arrays",
    "index_screen",
    "lowest_and_reach",
    "warm",
]

FloatArray = NDArray[np.float64]

_kernel: Callable[..., Any] | None = None  # `_pair_jit.kernel`; None: the NumPy path
_jit: Any = None  # the `_pair_jit` module once imported
_tried = False


def _wanted() -> bool:
    """The kernel unless ``PROACT_PAIR_KERNEL=numpy`` (any other value than "numpy"/"numba"
    is an error naming the variable)."""
    raw = os.environ.get("PROACT_PAIR_KERNEL", "numba")
    mode = raw.strip().lower()
    if mode not in ("numba", "numpy"):
        raise ValueError(
            f"environment variable PROACT_PAIR_KERNEL: 'numba' or 'numpy', got {raw!r}"
        )
    return mode == "numba"


def _build() -> Callable[..., Any] | None:
    """The compiled kernel (`proact.control._pair_jit`, imported only here: numba costs
    ~0.4 s of import), or None without numba."""
    global _jit
    try:
        from proact.control import _pair_jit
    except ImportError:  # pragma: no cover (numba is a dependency; optional for the reference)
        return None
    _jit = _pair_jit
    return _pair_jit.kernel


def _get() -> Callable[..., Any] | None:
    global _kernel, _tried
    if not _tried:
        _tried = True
        _kernel = _build() if _wanted() else None
    return _kernel


def available() -> bool:
    """Whether `evaluate_arrays` runs compiled (numba present and not switched off)."""
    return _get() is not None


def evaluate_arrays(
    a1: FloatArray,
    b1: FloatArray,
    r1: FloatArray,
    a2: FloatArray,
    b2: FloatArray,
    r2: FloatArray,
    J: FloatArray,
    support: FloatArray,
    vel_a: FloatArray,
    vel_b: FloatArray,
) -> tuple[FloatArray, ...] | None:
    """(dist, normal, s, t, p, J_points, vn_h, r_sum, d1, d2) of robot capsules a1, b1 (n, 3),
    r1 (n,) [m] x human capsules a2, b2 (m, 3), r2 (m,) [m], with `J` (6, dof) the joints' world
    twists (`Robot.capsule_kinematics`), `support` (n, dof) and the human end-point velocities
    vel_a, vel_b (m, 3) [m/s]; shapes and meaning as in `safety_index._evaluate_numpy` (d1 = b1
    - a1, d2 = b2 - a2). None when the kernel is off, two axes touch, or a side has fewer than 2
    capsules (the caller then takes the NumPy path). Inputs float64 (any strides, read-only or
    not)."""
    k = _get()
    if k is None or a1.shape[0] < 2 or a2.shape[0] < 2:
        return None  # one capsule on a side: NumPy's product is then a dgemv (another rounding)
    out = k(a1, b1, r1, a2, b2, r2, J, support, vel_a, vel_b)
    if out[-1]:
        return None
    return tuple(out[:-1])


def warm() -> bool:
    """Compile the kernel, or load it from numba's on-disk cache (its one signature is compiled
    when `proact.control._pair_jit` is imported); True when it is available. `make bytecode`
    (the install step) calls it, so that worker processes only load the cache."""
    return _get() is not None


class IndexScreen(NamedTuple):
    """The index of every avoided pair and what the filter reads of it, from one compiled pass
    (`index_screen`)."""

    phi: FloatArray  # (n, len(av)) [m^2], bit for bit `SSA._index_layers`' plain-SSA phi
    near: NDArray[np.bool_]  # (n, len(al)) allowed pairs within the approach distance
    candidate: bool  # some pair has phi >= -margin (a row)
    min_distance: float  # [m] smallest D over the avoided pairs
    nearest: tuple[int, int]  # (robot capsule, avoided column) of it (the first, row-major)
    phi_max: float  # [m^2]


_NO_KAPPA = np.zeros(0)
_NO_KAPPA.flags.writeable = False


def index_screen(
    D: FloatArray,
    Ddot: FloatArray,
    av: NDArray[np.intp],
    al: NDArray[np.intp],
    d_min: FloatArray,
    lam: FloatArray,
    kappa: FloatArray | None,
    pos_bound: FloatArray,
    margin: float,
    approach: float,
) -> IndexScreen | None:
    """Plain SSA's index phi = d_min^2 - D^2 - lam Ddot (+ kappa max(-Ddot, 0)^2) over the
    avoided columns `av` of D, Ddot (n, m) [m], [m/s] (d_min [m], lam [s], kappa [s^2] per
    avoided column, (len(av),); kappa None: none), whether any pair is a candidate
    (phi >= -`margin` [m^2]), the allowed columns `al` within `approach` [m] of the robot
    (D - pos_bound < approach; `pos_bound` (m,) [m]), the smallest avoided distance and the
    largest index: the NumPy expressions of `SSA._build` / `SSA._filter`, in their order of
    operations (bit for bit; tested). None when the kernel is off or `av` is empty."""
    if _get() is None or av.size == 0:
        return None
    k = _NO_KAPPA if kappa is None else kappa
    out = _jit.index_screen(D, Ddot, av, al, d_min, lam, k, pos_bound, margin, approach)
    phi, near, cand, best, bi, bj, pmax = out
    return IndexScreen(phi, near, bool(cand), float(best), (int(bi), int(bj)), float(pmax))


def box_meets_rows(G: FloatArray, h: FloatArray, u: FloatArray, tol: float) -> bool:
    """True when `u` (dof,) provably meets every row of G u <= h (k, dof) as `solve_projection`
    tests it: each normalised violation (G_i u - h_i) / |G_i| is below `tol` by more than
    1e-12 (sum_j |G_ij u_j| + |h_i|) / |G_i|, a bound on the rounding of that expression in
    any order of summation (~(dof + 3) 2^-53 of the same sum; 1e-12 covers dof up to ~10^3),
    and no row is near the zero-gradient threshold (|G_i| > 2e-9; the reference drops rows at
    <= 1e-9). False means "not proven": the caller runs the reference. False when the kernel is
    off."""
    if _get() is None:
        return False
    return bool(_jit.box_meets_rows(G, h, u, tol))


def lowest_and_reach(a: FloatArray, b: FloatArray, lift: FloatArray) -> tuple[float, float] | None:
    """(min_i (min(a_iz, b_iz) - lift_i), max |coordinate| of a and b) for capsule end points
    a, b (n, 3) [m] and `lift` (n,) [m] (n >= 1): the two numbers of `SSA._near_environment`,
    equal to NumPy's (minima, maxima and one subtraction: no rounding order; only the sign of a
    zero minimum may differ, which the screen's subtraction and comparisons cannot see). None
    when the kernel is off.
    """
    if _get() is None:
        return None
    low, far = _jit.lowest_and_reach(a, b, lift)
    return float(low), float(far)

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
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["available", "evaluate_arrays", "warm"]

FloatArray = NDArray[np.float64]

_kernel: Callable[..., Any] | None = None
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
    try:
        from proact.control import _pair_jit
    except ImportError:  # pragma: no cover (numba is a dependency; optional for the reference)
        return None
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
    Q: FloatArray,
    Jv: FloatArray,
    support: FloatArray,
    vel_a: FloatArray,
    vel_b: FloatArray,
) -> tuple[FloatArray, ...] | None:
    """(dist, normal, s, t, p, J_points, vn_h, r_sum, d2) of robot capsules a1, b1 (n, 3),
    r1 (n,) [m] x human capsules a2, b2 (m, 3), r2 (m,) [m], with `Q` (3, 3 dof) the cross-product
    matrix of the joints' angular Jacobian (``p @ Q`` = (w_k x p)_k), `Jv` (3, dof) their linear
    Jacobian at the world origin, `support` (n, dof) and the human end-point velocities vel_a,
    vel_b (m, 3) [m/s]; shapes and meaning as in `_evaluate_full`. None when the kernel is off
    two axes touch, or a side has fewer than 2 capsules (the caller then takes the NumPy path).
    Inputs float64 (any strides, read-only or not)."""
    k = _get()
    if k is None or a1.shape[0] < 2 or a2.shape[0] < 2:
        return None  # one capsule on a side: NumPy's product is then a dgemv (another rounding)
    out = k(a1, b1, r1, a2, b2, r2, Q, Jv, support, vel_a, vel_b)
    if out[-1]:
        return None
    return tuple(out[:-1])


def warm() -> bool:
    """Compile the kernel, or load it from numba's on-disk cache (its one signature is compiled
    when `proact.control._pair_jit` is imported); True when it is available. `make bytecode`
    (the install step) calls it, so that worker processes only load the cache."""
    return _get() is not None

"""The numba code of `proact.control._pair_kernel` (its docstring says what and why).

Module-level definitions, so that numba's on-disk cache (``cache=True``) finds them again in
every process; imported only by `_pair_kernel._build` (numba's import costs ~0.4 s).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_TOUCH = 1e-12  # [m] as `proact.geometry._TOUCH`
_TINY = 1e-300  # as `proact.geometry._TINY`
# `safety_index._CROSS_COMP` / `_CROSS_SIGN`: (w x p)_a = sum_b sign[b, a] w[comp[b, a]] p_b
_COMP = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_SIGN = np.array([[0.0, 1.0, -1.0], [-1.0, 0.0, 1.0], [1.0, -1.0, 0.0]])


@intrinsic
def _fma_intrinsic(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
    sig = numba.types.float64(numba.types.float64, numba.types.float64, numba.types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64"
        )
        return builder.call(fn, args)

    return sig, codegen


# fma(a, b, c) = a * b + c rounded once (LLVM's llvm.fma.f64), callable in the kernel
fma = cast(Callable[[float, float, float], float], _fma_intrinsic)


_RO1 = numba.types.Array(numba.types.float64, 1, "A", readonly=True)
_RO2 = numba.types.Array(numba.types.float64, 2, "A", readonly=True)
_OUT = [numba.types.Array(numba.types.float64, d, "C") for d in (1, 2, 3, 4)]
# One signature for every caller (read-only or not, any strides: a writable or contiguous array
# converts), compiled when this module is imported, or loaded from the on-disk cache.
_M2, _M3, _M4 = _OUT[1], _OUT[2], _OUT[3]
# dist, normal, s, t, p, J_points, vn_h, r_sum, d1, d2, touching
_RESULT = (_M2, _M3, _M2, _M2, _M3, _M4, _M2, _M2, _M2, _M2, numba.types.boolean)
_SIGNATURE = numba.types.Tuple(_RESULT)(_RO2, _RO2, _RO1, _RO2, _RO2, _RO1, _RO2, _RO2, _RO2, _RO2)


@numba.njit(_SIGNATURE, cache=True, nogil=True)
def kernel(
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
) -> tuple[Any, ...]:  # pragma: no cover (compiled; tested through `evaluate_arrays`)
    n = a1.shape[0]
    m = a2.shape[0]
    dof = J.shape[1]
    # Q (3, 3 dof): p @ Q = (w_k x p)_k, as `safety_index` builds it (sign * w: exact)
    Q = np.empty((3, 3 * dof))
    for b_ in range(3):
        for a_ in range(3):
            for k in range(dof):
                Q[b_, a_ * dof + k] = _SIGN[b_, a_] * J[3 + _COMP[b_, a_], k]
    d1_out = np.empty((n, 3))
    dist = np.empty((n, m))
    normal = np.empty((n, m, 3))
    s_out = np.empty((n, m))
    t_out = np.empty((n, m))
    p_out = np.empty((n, m, 3))
    J_points = np.empty((n, m, 3, dof))
    vn_h = np.empty((n, m))
    r_sum = np.empty((n, m))
    d2 = np.empty((m, 3))
    e = np.empty(m)
    fa = np.empty(m)  # vecdot(d2, a2)
    dv = np.empty((m, 3))  # vel_b - vel_a
    for j in range(m):
        for k in range(3):
            d2[j, k] = b2[j, k] - a2[j, k]
            dv[j, k] = vel_b[j, k] - vel_a[j, k]
        e[j] = ((0.0 + d2[j, 0] * d2[j, 0]) + d2[j, 1] * d2[j, 1]) + d2[j, 2] * d2[j, 2]
        fa[j] = ((0.0 + d2[j, 0] * a2[j, 0]) + d2[j, 1] * a2[j, 1]) + d2[j, 2] * a2[j, 2]
    touching = False
    d1 = np.empty(3)
    for i in range(n):
        for k in range(3):
            d1[k] = b1[i, k] - a1[i, k]
            d1_out[i, k] = d1[k]
        a = ((0.0 + d1[0] * d1[0]) + d1[1] * d1[1]) + d1[2] * d1[2]
        ca = ((0.0 + d1[0] * a1[i, 0]) + d1[1] * a1[i, 1]) + d1[2] * a1[i, 2]
        ra = r1[i]
        for j in range(m):
            b = fma(d1[2], d2[j, 2], fma(d1[1], d2[j, 1], fma(d1[0], d2[j, 0], 0.0))) + 0.0
            c = fma(d1[2], a2[j, 2], fma(d1[1], a2[j, 1], fma(d1[0], a2[j, 0], 0.0))) + 0.0
            c = ca - c
            f = fma(a1[i, 2], d2[j, 2], fma(a1[i, 1], d2[j, 1], fma(a1[i, 0], d2[j, 0], 0.0)))
            f = (f + 0.0) - fa[j]
            ee = e[j]
            # `segment_closest_parameters`, operation for operation
            denom = a * ee
            denom -= b * b
            denom = denom if denom > _TINY else _TINY
            s = b * f
            s -= c * ee
            s /= denom
            s = s if s > 0.0 else 0.0
            s = s if s < 1.0 else 1.0
            t = b * s
            t += f
            t /= ee if ee > _TINY else _TINY
            t = t if t > 0.0 else 0.0
            t = t if t < 1.0 else 1.0
            s = b * t
            s -= c
            s /= a if a > _TINY else _TINY
            s = s if s > 0.0 else 0.0
            s = s if s < 1.0 else 1.0
            p0 = s * d1[0] + a1[i, 0]
            p1 = s * d1[1] + a1[i, 1]
            p2 = s * d1[2] + a1[i, 2]
            x0 = p0 - (t * d2[j, 0] + a2[j, 0])
            x1 = p1 - (t * d2[j, 1] + a2[j, 1])
            x2 = p2 - (t * d2[j, 2] + a2[j, 2])
            ax = np.sqrt(((0.0 + x0 * x0) + x1 * x1) + x2 * x2)
            if ax <= _TOUCH:
                touching = True
                ax = 1.0
            n0 = x0 / ax
            n1 = x1 / ax
            n2 = x2 / ax
            dist[i, j] = (ax - ra) - r2[j]
            normal[i, j, 0] = n0
            normal[i, j, 1] = n1
            normal[i, j, 2] = n2
            s_out[i, j] = s
            t_out[i, j] = t
            p_out[i, j, 0] = p0
            p_out[i, j, 1] = p1
            p_out[i, j, 2] = p2
            r_sum[i, j] = ra + r2[j]
            q0 = p0 - ra * n0
            q1 = p1 - ra * n1
            q2 = p2 - ra * n2
            # J_p = support (Jv + (pa @ Q)); grad = normal @ J_p is left to NumPy
            for k in range(dof):
                sk = support[i, k]
                for c3 in range(3):
                    col = c3 * dof + k
                    w = fma(q2, Q[2, col], fma(q1, Q[1, col], fma(q0, Q[0, col], 0.0))) + 0.0
                    J_points[i, j, c3, k] = (w + J[c3, k]) * sk
            vb = ((0.0 + n0 * dv[j, 0]) + n1 * dv[j, 1]) + n2 * dv[j, 2]
            va = ((0.0 + n0 * vel_a[j, 0]) + n1 * vel_a[j, 1]) + n2 * vel_a[j, 2]
            vn_h[i, j] = t * vb + va
    return dist, normal, s_out, t_out, p_out, J_points, vn_h, r_sum, d1_out, d2, touching


_B2 = numba.types.Array(numba.types.boolean, 2, "C")
_I1 = numba.types.Array(numba.types.intp, 1, "A", readonly=True)
# phi, near, any candidate, min distance, its (i, column), phi_max
_F, _N = numba.types.float64, numba.types.intp
_INDEX_RESULT = (_M2, _B2, numba.types.boolean, _F, _N, _N, _F)
_INDEX_SIGNATURE = numba.types.Tuple(_INDEX_RESULT)(
    _RO2, _RO2, _I1, _I1, _RO1, _RO1, _RO1, _RO1, _F, _F
)


@numba.njit(_INDEX_SIGNATURE, cache=True, nogil=True)
def index_screen(
    D: FloatArray,
    Ddot: FloatArray,
    av: NDArray[np.intp],
    al: NDArray[np.intp],
    d_min: FloatArray,
    lam: FloatArray,
    kappa: FloatArray,
    pos_bound: FloatArray,
    margin: float,
    approach: float,
) -> tuple[Any, ...]:  # pragma: no cover (compiled; tested through `_pair_kernel.index_screen`)
    """See `_pair_kernel.index_screen`."""
    n = D.shape[0]
    ma = av.shape[0]
    ml = al.shape[0]
    phi = np.empty((n, ma))
    near = np.empty((n, ml), dtype=np.bool_)
    cand = False
    best = np.inf
    bi = 0
    bj = 0
    pmax = -np.inf
    for i in range(n):
        for j in range(ma):
            c = av[j]
            d = D[i, c]
            dd = Ddot[i, c]
            dm = d_min[j]
            # (d_min^2 - D^2) - lam Ddot, then + (kappa closing) closing, as NumPy's calls
            ph = (dm * dm - d * d) - lam[j] * dd
            if kappa.shape[0]:
                x = -dd
                closing = x if x > 0.0 else 0.0
                ph = ph + (kappa[j] * closing) * closing
            phi[i, j] = ph
            if ph >= -margin:
                cand = True
            if d < best:
                best = d
                bi = i
                bj = j
            if ph > pmax or (i == 0 and j == 0):
                pmax = ph
        for j in range(ml):
            c = al[j]
            near[i, j] = D[i, c] - pos_bound[c] < approach
    return phi, near, cand, best, bi, bj, pmax


@numba.njit(numba.types.boolean(_RO2, _RO1, _RO1, _F), cache=True, nogil=True)
def box_meets_rows(
    G: FloatArray, h: FloatArray, u: FloatArray, tol: float
) -> bool:  # pragma: no cover (compiled; tested through `_pair_kernel.box_meets_rows`)
    """See `_pair_kernel.box_meets_rows`."""
    k, dof = G.shape
    for i in range(k):
        gu = 0.0
        gg = 0.0
        scale = abs(h[i])
        for j in range(dof):
            x = G[i, j] * u[j]
            gu += x
            gg += G[i, j] * G[i, j]
            scale += abs(x)
        norm = np.sqrt(gg)
        if not norm > 2e-9:  # at the dead-row threshold (1e-9) the reference decides
            return False
        if (gu - h[i]) / norm + 1e-12 * (scale / norm) >= tol:
            return False
    return True


@numba.njit(numba.types.UniTuple(_F, 2)(_RO2, _RO2, _RO1), cache=True, nogil=True)
def lowest_and_reach(
    a: FloatArray, b: FloatArray, lift: FloatArray
) -> tuple[float, float]:  # pragma: no cover (compiled; tested through `_pair_kernel`)
    """See `_pair_kernel.lowest_and_reach`."""
    low = np.inf
    far = 0.0
    for i in range(a.shape[0]):
        z = a[i, 2] if a[i, 2] < b[i, 2] else b[i, 2]
        z = z - lift[i]
        if z < low:
            low = z
        for k in range(3):
            x = abs(a[i, k])
            far = x if x > far else far
            x = abs(b[i, k])
            far = x if x > far else far
    return low, far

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
# dist, normal, s, t, p, J_points, vn_h, r_sum, d2, touching
_RESULT = (_M2, _M3, _M2, _M2, _M3, _M4, _M2, _M2, _M2, numba.types.boolean)
_SIGNATURE = numba.types.Tuple(_RESULT)(
    _RO2, _RO2, _RO1, _RO2, _RO2, _RO1, _RO2, _RO2, _RO2, _RO2, _RO2
)


@numba.njit(_SIGNATURE, cache=True, nogil=True)
def kernel(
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
) -> tuple[Any, ...]:  # pragma: no cover (compiled; tested through `evaluate_arrays`)
    n = a1.shape[0]
    m = a2.shape[0]
    dof = Jv.shape[1]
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
                    J_points[i, j, c3, k] = (w + Jv[c3, k]) * sk
            vb = ((0.0 + n0 * dv[j, 0]) + n1 * dv[j, 1]) + n2 * dv[j, 2]
            va = ((0.0 + n0 * vel_a[j, 0]) + n1 * vel_a[j, 1]) + n2 * vel_a[j, 2]
            vn_h[i, j] = t * vb + va
    return dist, normal, s_out, t_out, p_out, J_points, vn_h, r_sum, d2, touching

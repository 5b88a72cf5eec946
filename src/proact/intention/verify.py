"""Neural network verification of logit margins over an L-inf ball (own implementation).

For a `ReluNetwork` z(x) (`proact.intention.model`), a point x0, a radius eps and a true
class y, the margins are m_j(x) = z_y(x) - z_j(x) for every competing class j. The point is
*verified* at radius eps when min_j m_j(x) > 0 for every x with ||x - x0||_inf <= eps.

- `ibp_margin_bounds`: interval bound propagation (boxes through each layer). Sound, loose.
- `crown_margin_bounds`: CROWN (Zhang et al. 2018): linear lower/upper relaxations of each
  unstable ReLU (upper: the chord u (z - l) / (u - l); lower: slope 1 if u >= -l else 0),
  propagated backwards from the margin to the input, and concretised on the box. The
  pre-activation bounds of every hidden layer come from the same backward pass (and are
  intersected with IBP's, both being sound).
- `milp_worst_margin`: the exact minimum of the margin over the ball, as a mixed-integer
  linear program (big-M ReLU encoding with the CROWN/IBP pre-activation bounds as M) solved
  by `scipy.optimize.milp` (HiGHS). Returns the worst-case point itself.
- `verified_radius`: per point, the largest radius (bisection) at which the bound proves
  the margin positive.

All functions take batches: x0 (B, n_in), radii eps (B,) or a scalar, margin matrices
C (B, r, n_out) with a validity mask (B, r) (rows for absent classes are ignored).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import csr_matrix, hstack, identity, vstack

from proact.errors import ProactError
from proact.intention.model import ReluNetwork

__all__ = [
    "BoundMethod",
    "MilpResult",
    "crown_margin_bounds",
    "ibp_margin_bounds",
    "margin_lower_bound",
    "margin_matrix",
    "milp_worst_margin",
    "preactivation_bounds",
    "verified_radius",
]

FloatArray = NDArray[np.float64]
BoundMethod = Literal["ibp", "crown", "best"]
_CHUNK_ELEMS = 4_000_000  # max elements of a (B, r, n) backward-pass matrix per chunk


def margin_matrix(
    y: ArrayLike, n_classes: int, present: ArrayLike | None = None
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Margin rows e_y - e_j for j != y: C (B, n_classes - 1, n_classes), valid (B, n-1).

    `present` (B, n_classes) marks classes that can be predicted at all (per-object design:
    column 0 "other" always True, then the objects present); rows of absent j are invalid.
    """
    yy = np.asarray(y, dtype=int).reshape(-1)
    B = len(yy)
    C = np.zeros((B, n_classes - 1, n_classes))
    valid = np.ones((B, n_classes - 1), dtype=bool)
    pres = np.ones((B, n_classes), dtype=bool) if present is None else np.asarray(present, bool)
    for b in range(B):
        others = [j for j in range(n_classes) if j != yy[b]]
        for r, j in enumerate(others):
            C[b, r, yy[b]] = 1.0
            C[b, r, j] = -1.0
            valid[b, r] = pres[b, j]
    return C, valid


def _chunk(rows: int, width: int) -> int:
    """Samples per chunk so that a (chunk, rows, width) array stays below _CHUNK_ELEMS."""
    return max(1, _CHUNK_ELEMS // max(1, rows * width))


def _box(x0: FloatArray, eps: ArrayLike) -> tuple[FloatArray, FloatArray]:
    x0 = np.asarray(x0, dtype=float)
    e = np.asarray(eps, dtype=float)
    if e.ndim == 0:
        e = np.full(x0.shape[0], float(e))
    return x0 - e[:, None], x0 + e[:, None]


def _ibp_layers(
    net: ReluNetwork, lo: FloatArray, hi: FloatArray
) -> list[tuple[FloatArray, FloatArray]]:
    """Pre-activation boxes [(l_k, u_k)] of every layer (the last is the output)."""
    out = []
    for k, (W, b) in enumerate(zip(net.weights, net.biases, strict=True)):
        c = (lo + hi) / 2
        r = (hi - lo) / 2
        zc = c @ W.T + b
        zr = r @ np.abs(W).T
        l, u = zc - zr, zc + zr
        out.append((l, u))
        if k < len(net.weights) - 1:
            lo, hi = np.maximum(l, 0), np.maximum(u, 0)
    return out


def ibp_margin_bounds(
    net: ReluNetwork, x0: FloatArray, eps: ArrayLike, C: FloatArray
) -> FloatArray:
    """Lower bounds (B, r) of C z(x) over the balls, by interval bound propagation."""
    lo, hi = _box(x0, eps)
    layers = _ibp_layers(net, lo, hi)
    # last layer: bound C (W h + b) directly from the box on h (tighter than via z's box)
    if len(net.weights) == 1:
        hl, hh = lo, hi
    else:
        l, u = layers[-2]
        hl, hh = np.maximum(l, 0), np.maximum(u, 0)
    W, b = net.weights[-1], net.biases[-1]
    CW = np.einsum("bro,oi->bri", C, W)
    c = (hl + hh) / 2
    r = (hh - hl) / 2
    return (
        np.einsum("bri,bi->br", CW, c)
        - np.einsum("bri,bi->br", np.abs(CW), r)
        + np.einsum("bro,bo->br", C, b)
    )


def _backward(
    net: ReluNetwork,
    k_top: int,
    A: FloatArray | None,
    bounds: list[tuple[FloatArray, FloatArray]],
    lo: FloatArray,
    hi: FloatArray,
    negate: bool = False,
) -> FloatArray:
    """CROWN lower bound of A z_{k_top} over the box [lo, hi]; A (B, r, n_{k_top}).

    A None means the identity (bounds of every neuron of layer k_top), with `negate` its
    negative (for upper bounds). `bounds[k]` are the pre-activation bounds (l, u) of hidden
    layer k (0-based, k < k_top).
    """
    sign = -1.0 if negate else 1.0
    B = lo.shape[0]
    if A is None:
        const = sign * net.biases[k_top]
        A = np.broadcast_to(sign * net.weights[k_top], (B, *net.weights[k_top].shape))
    else:
        const = np.einsum("brn,bn->br", A, net.biases[k_top])
        A = A @ net.weights[k_top]  # now on h_{k_top - 1}
    for k in range(k_top - 1, -1, -1):
        l, u = bounds[k]
        active = l >= 0
        unstable = (l < 0) & (u > 0)
        denom = np.where(unstable, u - l, 1.0)
        s_up = np.where(active, 1.0, np.where(unstable, u / denom, 0.0))  # upper slope
        c_up = np.where(unstable, -s_up * l, 0.0)  # upper intercept
        s_lo = np.where(active, 1.0, np.where(unstable & (u >= -l), 1.0, 0.0))
        Ap = np.maximum(A, 0.0)
        An = np.minimum(A, 0.0)
        const = const + np.einsum("brn,bn->br", An, c_up)
        A = Ap * s_lo[:, None, :] + An * s_up[:, None, :]  # on z_k
        const = const + np.einsum("brn,bn->br", A, net.biases[k])
        A = A @ net.weights[k]  # on h_{k-1} (k=0: on x)
    c = (lo + hi) / 2
    r = (hi - lo) / 2
    return const + np.einsum("bri,bi->br", A, c) - np.einsum("bri,bi->br", np.abs(A), r)


def preactivation_bounds(
    net: ReluNetwork, lo: FloatArray, hi: FloatArray, method: BoundMethod = "best"
) -> list[tuple[FloatArray, FloatArray]]:
    """Bounds (l_k, u_k) (B, n_k) of every hidden layer's pre-activation over the box."""
    ibp = _ibp_layers(net, lo, hi)[:-1]
    if method == "ibp":
        return [(l.copy(), u.copy()) for l, u in ibp]
    if net.groups > 1:
        return _grouped_bounds(net, lo, hi, method, ibp)
    bounds: list[tuple[FloatArray, FloatArray]] = []
    for k in range(len(net.weights) - 1):
        if k == 0:
            bounds.append(ibp[0])  # exact for the first layer
            continue
        n = net.weights[k].shape[0]
        B = lo.shape[0]
        l_all = np.empty((B, n))
        u_all = np.empty((B, n))
        chunk = _chunk(n, max(w.shape[0] for w in net.weights[:k]))
        for s in range(0, B, chunk):
            sl = slice(s, s + chunk)
            sub = ReluNetwork(net.weights, tuple(b[sl] for b in net.biases))
            bsub = [(l[sl], u[sl]) for l, u in bounds]
            l_all[sl] = _backward(sub, k, None, bsub, lo[sl], hi[sl])
            u_all[sl] = -_backward(sub, k, None, bsub, lo[sl], hi[sl], negate=True)
        if method == "best":
            l_all = np.maximum(l_all, ibp[k][0])
            u_all = np.minimum(u_all, ibp[k][1])
        bounds.append((l_all, u_all))
    return bounds


def _grouped_bounds(
    net: ReluNetwork,
    lo: FloatArray,
    hi: FloatArray,
    method: BoundMethod,
    ibp: list[tuple[FloatArray, FloatArray]],
) -> list[tuple[FloatArray, FloatArray]]:
    """`preactivation_bounds` of a block-diagonal network: each block bounded alone."""
    depth = len(net.weights) - 2
    per = []
    for g in range(net.groups):
        sub = net.group(g, depth)
        n = sub.weights[-1].shape[0]
        # a final identity layer makes every layer of the block a hidden one
        sub = ReluNetwork((*sub.weights, np.eye(n)), (*sub.biases, np.zeros((lo.shape[0], n))), 1)
        per.append(preactivation_bounds(sub, lo, hi, method))
    out = []
    for k in range(depth + 1):
        l = np.concatenate([p[k][0] for p in per], axis=1)
        u = np.concatenate([p[k][1] for p in per], axis=1)
        if method == "best":
            l, u = np.maximum(l, ibp[k][0]), np.minimum(u, ibp[k][1])
        out.append((l, u))
    return out


def crown_margin_bounds(
    net: ReluNetwork,
    x0: FloatArray,
    eps: ArrayLike,
    C: FloatArray,
    intermediate: BoundMethod = "best",
) -> FloatArray:
    """Lower bounds (B, r) of C z(x) over the balls, by CROWN."""
    lo, hi = _box(x0, eps)
    bounds = preactivation_bounds(net, lo, hi, intermediate)
    out = np.empty(C.shape[:2])
    L = len(net.weights) - 1
    chunk = _chunk(C.shape[1], max(w.shape[0] for w in net.weights))
    for s in range(0, lo.shape[0], chunk):
        sl = slice(s, s + chunk)
        sub = ReluNetwork(net.weights, tuple(b[sl] for b in net.biases), net.groups)
        out[sl] = _backward(sub, L, C[sl], [(l[sl], u[sl]) for l, u in bounds], lo[sl], hi[sl])
    return out


def margin_lower_bound(
    net: ReluNetwork,
    x0: FloatArray,
    eps: ArrayLike,
    C: FloatArray,
    valid: NDArray[np.bool_],
    method: BoundMethod = "best",
) -> FloatArray:
    """Lower bound (B,) of min over valid rows of C z(x) on the balls ("best": max(IBP, CROWN))."""
    if method == "ibp":
        lb = ibp_margin_bounds(net, x0, eps, C)
    elif method == "crown":
        lb = crown_margin_bounds(net, x0, eps, C)
    else:
        lb = np.maximum(crown_margin_bounds(net, x0, eps, C), ibp_margin_bounds(net, x0, eps, C))
    return np.asarray(np.where(valid, lb, np.inf).min(axis=1))


def verified_radius(
    net: ReluNetwork,
    x0: FloatArray,
    C: FloatArray,
    valid: NDArray[np.bool_],
    eps_max: float,
    steps: int = 8,
    method: BoundMethod = "best",
) -> FloatArray:
    """Per point, the largest radius in [0, eps_max] proven robust (bisection, `steps` halvings).

    Points misclassified at the centre get 0; points verified at eps_max get eps_max.
    The result is a certified lower bound on the true robust radius (within the resolution
    eps_max / 2**steps).
    """
    B = x0.shape[0]
    z = net.forward(x0)
    m0 = np.where(valid, np.einsum("bro,bo->br", C, z), np.inf).min(axis=1)
    lo = np.zeros(B)
    hi = np.full(B, float(eps_max))
    ok_max = margin_lower_bound(net, x0, hi, C, valid, method) > 0
    lo[ok_max] = eps_max
    todo = (~ok_max) & (m0 > 0)
    for _ in range(steps):
        if not todo.any():
            break
        idx = np.flatnonzero(todo)
        mid = (lo[idx] + hi[idx]) / 2
        sub = net.take(idx)
        ok = margin_lower_bound(sub, x0[idx], mid, C[idx], valid[idx], method) > 0
        lo[idx[ok]] = mid[ok]
        hi[idx[~ok]] = mid[~ok]
    return lo


def _cols(n_cols: int, parts: list[tuple[int, csr_matrix]]) -> csr_matrix:
    """Rows with the given blocks placed at the given column offsets (sorted, no overlap)."""
    n_rows = parts[0][1].shape[0]
    pieces = []
    pos = 0
    for off, blk in sorted(parts, key=lambda p: p[0]):
        if off > pos:
            pieces.append(csr_matrix((n_rows, off - pos)))
        pieces.append(blk)
        pos = off + blk.shape[1]
    if pos < n_cols:
        pieces.append(csr_matrix((n_rows, n_cols - pos)))
    return csr_matrix(hstack(pieces))


def _milp_grouped(
    net: ReluNetwork,
    x0: FloatArray,
    eps: float,
    C: FloatArray,
    ok_rows: NDArray[np.bool_],
    time_limit: float,
) -> MilpResult:
    """`milp_worst_margin` of a block-diagonal network: per margin row, only the blocks the
    row reads (e.g. "other", class y and class j of the per-object design) enter the MILP."""
    G = net.groups
    W_L, b_L = net.weights[-1], net.biases[-1][0]
    m = W_L.shape[1] // G
    crown_lb = crown_margin_bounds(net, x0[None], eps, C[None])[0]
    best = MilpResult(np.inf, x0.copy(), -1, True)
    optimal = True
    for j in np.argsort(crown_lb):
        if not ok_rows[j] or crown_lb[j] >= best.margin:
            continue
        coef = C[j] @ W_L
        used = [g for g in range(G) if np.any(coef[g * m : (g + 1) * m] != 0)]
        W, b = [], []
        for k in range(len(net.weights) - 1):
            n = net.weights[k].shape[0] // G
            rows = np.concatenate([np.arange(g * n, (g + 1) * n) for g in used])
            if k == 0:
                W.append(net.weights[0][rows])
            else:
                n_prev = net.weights[k].shape[1] // G
                cols = np.concatenate([np.arange(g * n_prev, (g + 1) * n_prev) for g in used])
                W.append(net.weights[k][np.ix_(rows, cols)])
            b.append(net.biases[k][:, rows])
        cols = np.concatenate([np.arange(g * m, (g + 1) * m) for g in used])
        W.append(coef[cols][None, :])
        b.append(np.array([[C[j] @ b_L]]))
        sub = ReluNetwork(tuple(W), tuple(b), 1)
        res = milp_worst_margin(sub, x0, eps, np.ones((1, 1)), None, time_limit)
        optimal = optimal and res.optimal
        if res.margin < best.margin:
            best = MilpResult(res.margin, res.x, int(j), True)
    return MilpResult(best.margin, best.x, best.row, optimal)


@dataclass(frozen=True)
class MilpResult:
    """The exact worst case of the margin over a ball.

    margin: min over valid rows of C z(x) (the true minimum when `optimal`); x: the point
    (n_in,) reaching it; row: which margin row; optimal: HiGHS proved optimality for all
    rows that could hold the minimum (else `margin` is only an upper bound on the minimum).
    """

    margin: float
    x: FloatArray
    row: int
    optimal: bool


def milp_worst_margin(
    net: ReluNetwork,
    x0: FloatArray,
    eps: float,
    C: FloatArray,
    valid: NDArray[np.bool_] | None = None,
    time_limit: float = 30.0,
) -> MilpResult:
    """Exact min of C z(x) over ||x - x0||_inf <= eps for ONE sample.

    net: batch 1 (biases (1, n)); x0 (n_in,); C (r, n_out). Big-M ReLU encoding: for an
    unstable neuron with bounds l < 0 < u, h >= z, h >= 0, h <= z - l (1 - d), h <= u d,
    d binary; stable neurons are fixed (h = z or h = 0). One MILP per margin row; rows
    whose CROWN lower bound exceeds the best value found are skipped (they cannot be the min).
    """
    if net.batch != 1:
        raise ProactError("milp_worst_margin works on one sample (network batch 1)")
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    C = np.asarray(C, dtype=float)
    r = C.shape[0]
    ok_rows = np.ones(r, dtype=bool) if valid is None else np.asarray(valid, bool).reshape(-1)
    if net.groups > 1:
        return _milp_grouped(net, x0, eps, C, ok_rows, time_limit)
    lo, hi = x0 - eps, x0 + eps
    bounds = preactivation_bounds(net, lo[None], hi[None], "best")
    crown_lb = crown_margin_bounds(net, x0[None], eps, C[None])[0]

    # variable layout: x, then per hidden layer (z_k, h_k, d_k)
    n_in = x0.size
    sizes = [W.shape[0] for W in net.weights[:-1]]
    offs = []
    pos = n_in
    for n in sizes:
        offs.append((pos, pos + n, pos + 2 * n))
        pos += 3 * n
    nv = pos
    lb_v = np.zeros(nv)
    ub_v = np.zeros(nv)
    integ = np.zeros(nv)
    lb_v[:n_in], ub_v[:n_in] = lo, hi
    rows: list[csr_matrix] = []
    rl: list[FloatArray] = []
    ru: list[FloatArray] = []
    for k, n in enumerate(sizes):
        oz, oh, od = offs[k]
        l, u = bounds[k][0][0], bounds[k][1][0]
        lb_v[oz : oz + n], ub_v[oz : oz + n] = l, u
        lb_v[oh : oh + n], ub_v[oh : oh + n] = 0.0, np.maximum(u, 0.0)
        integ[od : od + n] = 1
        ub_v[od : od + n] = 1.0
        active, inactive = l >= 0, u <= 0
        lb_v[od : od + n][active] = 1.0  # d fixed to 1 / 0 for stable neurons
        ub_v[od : od + n][inactive] = 0.0
        # z_k - W_k h_{k-1} = b_k
        p0 = 0 if k == 0 else offs[k - 1][1]
        rows.append(_cols(nv, [(oz, identity(n, format="csr")), (p0, csr_matrix(-net.weights[k]))]))
        b = net.biases[k][0]
        rl.append(b)
        ru.append(b)
        I = identity(n, format="csr")

        def block(
            cz: float,
            ch: float,
            cd: FloatArray | float,
            _oz: int = oz,
            _oh: int = oh,
            _od: int = od,
            _n: int = n,
            _I: csr_matrix = I,
        ) -> csr_matrix:
            dcol = csr_matrix(np.diag(np.broadcast_to(cd, (_n,)).astype(float)))
            return _cols(nv, [(_oz, cz * _I), (_oh, ch * _I), (_od, dcol)])

        # h - z >= 0
        rows.append(block(-1.0, 1.0, 0.0))
        rl.append(np.zeros(n))
        ru.append(np.full(n, np.inf))
        # h - z - l d <= -l   (h <= z - l (1 - d))
        lcoef = np.where(active | inactive, 0.0, l)
        rows.append(block(-1.0, 1.0, -lcoef))
        rl.append(np.full(n, -np.inf))
        ru.append(np.where(active, 0.0, np.where(inactive, np.inf, -l)))
        # h - u d <= 0
        rows.append(block(0.0, 1.0, -np.where(inactive, 0.0, u)))
        rl.append(np.full(n, -np.inf))
        ru.append(np.where(active, np.inf, 0.0))
    A = csr_matrix(vstack(rows)) if rows else csr_matrix((0, nv))
    cons = [LinearConstraint(A, np.concatenate(rl), np.concatenate(ru))] if rows else []
    W_L = net.weights[-1]
    h_last = (0, n_in) if not sizes else (offs[-1][1], sizes[-1])

    best = np.inf
    best_x = x0.copy()
    best_row = -1
    optimal = True
    for j in np.argsort(crown_lb):
        if not ok_rows[j] or crown_lb[j] >= best:
            continue
        cost = np.zeros(nv)
        cost[h_last[0] : h_last[0] + h_last[1]] = C[j] @ W_L
        res = milp(
            cost,
            constraints=cons,
            integrality=integ,
            bounds=Bounds(lb_v, ub_v),
            options={"time_limit": time_limit, "mip_rel_gap": 1e-9},
        )
        if res.x is None:
            optimal = False
            continue
        if res.status != 0:
            optimal = False
        x = np.clip(res.x[:n_in], lo, hi)
        val = float(C[j] @ net.forward(x[None])[0])
        if val < best:
            best, best_x, best_row = val, x, int(j)
    return MilpResult(best, best_x, best_row, optimal)

"""The QP of one CFS iteration, solved exactly over a screened subset of its rows.

The problem (x = [q_1; ...; q_n] step-major, N = n dof unknowns):

    min_x 1/2 x^T H x + f^T x   s.t.   G x <= h,     G = [G_lim; G_dist],  h = [h_lim; h_dist]

- H = 2 M^T M (+ regularisation) is given by its inverse Cholesky factor R_inv (H = R^T R,
  R_inv = R^-1, (N, N)), computed once per planner; f (N,) depends on the problem.
- G_lim (r_lim, N): the position, velocity and acceleration limit rows, constant for the
  horizon; at most 3 nonzeros a row (`SparseMatrix`). h_lim (r_lim,) depends on the start.
- G_dist: one row per chosen (step k, robot capsule i, obstacle j) pair, the linearised
  distance constraint -g_kij q_k <= h_kij (g (dof,) the distance gradient): a single block
  at step k, never formed densely (`QPRows`).

Screening: the planner passes only some distance rows (pairs near activity; it verifies the
others itself with a gradient bound and adds them when needed). Of the rows passed, only a
working set enters a solve:

1. `solve_on_active_set`: an active-set continuation from the previous QP's active rows
   (range-space equality solves with H^-1 = R_inv R_inv^T), dropping rows with negative
   multipliers and adding the most violated ones;
2. when that does not settle, `solve_screened`: quadprog over a subset of rows that grows
   by every violated row until none is violated.

KKT check: either result is the optimum of the QP over every row passed. The continuation
returns only a point that satisfies every row G x <= h to a relative 1e-9 (primal
feasibility) with multipliers >= 0 on its working rows, which hold with equality and on
which x minimises the Lagrangian (stationarity, dual feasibility): the KKT conditions. The
quadprog result is the optimum of a relaxation (a subset of the rows) that satisfies every
other row too, hence of the whole. A strictly convex QP has one optimum, so either answer
equals quadprog's over all rows (tests/planning/test_cfs_screening.py checks it).
`QPInfeasible` is raised when no solution exists (or quadprog's subset does not settle).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import quadprog
from numpy.typing import NDArray
from scipy.linalg.lapack import dposv as _dposv

__all__ = [
    "CostAndLimits",
    "QPInfeasible",
    "QPRows",
    "QPSolution",
    "SparseMatrix",
    "solve",
    "solve_on_active_set",
    "solve_screened",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


class QPInfeasible(Exception):
    """The QP has no solution (or the screened solve did not settle); the message says why."""


class SparseMatrix:
    """A matrix with few entries a row as (rows, width) column indices and weights (zero
    padded): ``A @ x`` is one gather and one row-wise dot product."""

    def __init__(self, A: FloatArray) -> None:
        nz = A != 0.0
        width = max(int(nz.sum(axis=1).max(initial=0)), 1)
        self.cols = np.zeros((A.shape[0], width), dtype=np.intp)
        self.w = np.zeros((A.shape[0], width))
        for i in range(A.shape[0]):
            (c,) = np.nonzero(nz[i])
            self.cols[i, : c.size] = c
            self.w[i, : c.size] = A[i, c]

    def matvec(self, x: FloatArray, out: FloatArray | None = None) -> FloatArray:
        """A @ x (rows,) for x (N,), into `out` when given."""
        return np.asarray(np.vecdot(self.w, x[self.cols], out=out))


class CostAndLimits:
    """The limit rows and the objective of one problem as sparse products: residual
    ``G_lim x - h_lim`` and J(x) = |M x - c|^2 (G_lim and M have at most 3 entries a row;
    sparse products avoid the dense matrices' memory traffic).
    """

    def __init__(
        self, G_sp: SparseMatrix, h_lim: FloatArray, M_sp: SparseMatrix, c: FloatArray
    ) -> None:
        self.G, self.h, self.M, self.c = G_sp, h_lim, M_sp, c
        self.size = h_lim.size

    def residual(self, x: FloatArray, out: FloatArray | None = None) -> FloatArray:
        """G_lim x - h_lim (r,) for x (n dof,)."""
        r = self.G.matvec(x, out)
        r -= self.h
        return r

    def objective(self, x: FloatArray) -> float:
        """J of x (n dof,)."""
        r = self.M.matvec(x)
        r -= self.c
        return float(r @ r)


class QPRows:
    """G x <= h with G = [G_lim; G_dist] over the limit rows and a chosen subset of the
    distance rows, without forming G_dist densely.

    Local row i < n_lim is limit row i; local row n_lim + r is distance pair `pair[r]`
    (flat index k * P + p over steps k and pairs p = i * m + j) with the single block
    -g[r] at step k[r] (see `proact.planning.cfs.distance_constraints`). `rows` forms only
    the requested rows, `residual` all of G x - h (the limit part by `CostAndLimits`).
    """

    def __init__(
        self,
        G_lim: FloatArray,
        h_lim: FloatArray,
        limits: CostAndLimits,
        pair: IntArray,
        step: IntArray,
        g: FloatArray,
        h_dist: FloatArray,
        GR_lim: FloatArray | None = None,
    ) -> None:
        self.G_lim, self.limits = G_lim, limits
        self.GR_lim = GR_lim  # G_lim @ R_inv, or None
        self.pair, self.step, self.g = pair, step, g  # (K,), (K,), (K, dof)
        self.n_lim = h_lim.size
        self.h = np.concatenate([h_lim, h_dist])
        self.h_dist = h_dist
        self.N = G_lim.shape[1]

    def residual(self, x: FloatArray) -> FloatArray:
        """G x - h over every row (n_lim + K,)."""
        out = np.empty(self.h.size)
        self.limits.residual(x, out[: self.n_lim])
        if self.pair.size:
            X = x.reshape(-1, self.g.shape[1])
            r_d = out[self.n_lim :]
            np.vecdot(self.g, X[self.step], out=r_d)
            np.negative(r_d, out=r_d)
            r_d -= self.h_dist
        return out

    def rows_times_r_inv(self, idx: IntArray, R_inv: FloatArray) -> FloatArray:
        """rows(idx) @ R_inv (|idx|, N); a distance row touches only its step's block."""
        out = np.empty((idx.size, self.N))
        lim = idx < self.n_lim
        if lim.any():
            out[lim] = (
                self.GR_lim[idx[lim]] if self.GR_lim is not None else self.G_lim[idx[lim]] @ R_inv
            )
        if not lim.all():
            dof = self.g.shape[1]
            r = idx[~lim] - self.n_lim
            blocks = R_inv.reshape(-1, dof, self.N)[self.step[r]]  # (kd, dof, N)
            out[~lim] = -(self.g[r][:, None, :] @ blocks)[:, 0, :]
        return out

    def rows(self, idx: IntArray) -> FloatArray:
        """The dense rows G[idx] (|idx|, N)."""
        out = np.zeros((idx.size, self.N))
        lim = idx < self.n_lim
        out[lim] = self.G_lim[idx[lim]]
        if (~lim).any():
            dof = self.g.shape[1]
            r = idx[~lim] - self.n_lim
            k = self.step[r]
            rows_d = np.flatnonzero(~lim)
            cols = k[:, None] * dof + np.arange(dof)[None, :]
            out[rows_d[:, None], cols] = -self.g[r]
        return out


class QPSolution(NamedTuple):
    """The optimum x (N,), its active rows (local numbering of `QPRows`) and the number of
    solves it took (one for the active-set continuation, one per quadprog call)."""

    x: FloatArray
    active: IntArray
    solves: int


def solve(
    R_inv: FloatArray,
    f: FloatArray,
    G: QPRows,
    active: IntArray,
    cold_start: Callable[[IntArray], NDArray[np.bool_]],
) -> QPSolution:
    """The QP optimum: `solve_on_active_set` from the guess `active` (local rows), else
    `solve_screened` from the rows ``cold_start(active)`` (a mask over the local rows).
    Raises `QPInfeasible`."""
    fast = solve_on_active_set(R_inv, f, G, active)
    if fast is not None:
        return QPSolution(fast[0], fast[1], 1)
    return QPSolution(*solve_screened(R_inv, f, G, cold_start(active)))


def solve_screened(
    R_inv: FloatArray,
    f: FloatArray,
    G: QPRows,
    start_rows: NDArray[np.bool_],
    *,
    max_rounds: int = 20,
    tol: float = 1e-9,
) -> tuple[FloatArray, IntArray, int]:
    """Solve the QP over a growing subset of rows until no other row is violated.

    `R_inv`: inverse Cholesky factor of H (H = R^T R). Returns (x, active row indices, number
    of quadprog calls). Raises `QPInfeasible`.
    """
    rows = start_rows.copy()
    calls = 0
    for _ in range(max_rounds):
        idx = np.flatnonzero(rows)
        calls += 1
        try:
            if idx.size:
                sol = quadprog.solve_qp(R_inv, -f, -G.rows(idx).T, -G.h[idx], 0, True)
            else:
                sol = quadprog.solve_qp(R_inv, -f, np.zeros((f.size, 1)), np.array([-1.0]), 0, True)
        except ValueError as exc:
            raise QPInfeasible(str(exc)) from None
        x = sol[0]
        viol = G.residual(x) > tol * (1.0 + np.abs(G.h))
        new = viol & ~rows
        if not new.any():
            active = idx[np.asarray(sol[5], dtype=np.intp) - 1] if idx.size else idx
            return x, active, calls
        rows |= new
    raise QPInfeasible("the screened QP did not settle (too many rounds)")


def solve_on_active_set(
    R_inv: FloatArray,
    f: FloatArray,
    G: QPRows,
    active: IntArray,
    *,
    max_changes: int = 25,
    max_add: int = 4,
    tol: float = 1e-9,
) -> tuple[FloatArray, IntArray] | None:
    """The QP optimum by an active-set continuation from the guess `active`, or None.

    Solves the equality-constrained problem on the working set W (range-space method with
    H^-1 = R_inv R_inv^T); drops the rows with negative multipliers or adds the (up to
    `max_add`) most violated rows, up to `max_changes` times. A result is returned only
    when it satisfies the KKT conditions of the full QP (every row G x <= h to `tol`, every
    multiplier >= 0), so it is exact; None sends the caller to quadprog. In late CFS
    iterations the active set changes by a row or two, and this costs a fraction of a cold
    quadprog solve; from an empty working set (the first iteration) it is still cheaper than
    quadprog over the screened rows when few rows end active.
    """
    y = R_inv.T @ f
    x_u = -(R_inv @ y)  # unconstrained minimiser; a_i x_u = -b_i y with b_i = a_i R_inv
    W = [int(i) for i in active]
    h = G.h
    B = G.rows_times_r_inv(np.asarray(W, dtype=np.intp), R_inv)  # (|W|, N) rows of G R_inv
    thresh = np.abs(h)
    thresh += 1.0
    thresh *= tol
    for _ in range(max_changes + 1):
        if W:
            # B B^T is positive definite while the working rows are independent; a failed
            # Cholesky (info != 0) means they are not: leave it to quadprog.
            _, mu, info = _dposv(B @ B.T, -(B @ y) - h[W], lower=1)
            if info != 0 or not np.isfinite(mu).all():
                return None
            neg = mu < -1e-10
            if neg.any():  # drop every row with a negative multiplier
                keep = ~neg
                W = [i for i, k in zip(W, keep.tolist(), strict=True) if k]
                B = B[keep]
                continue
            x = x_u - R_inv @ (B.T @ mu)
        else:
            x = x_u
        viol = G.residual(x)
        viol -= thresh
        bad = np.flatnonzero(viol > 0.0)
        if bad.size:
            if bad.size > max_add:  # the most violated first
                bad = bad[np.argpartition(-viol[bad], max_add - 1)[:max_add]]
            if any(int(j) in W for j in bad):
                return None
            W.extend(int(j) for j in bad)
            B = np.vstack([B, G.rows_times_r_inv(bad, R_inv)])
            continue
        return np.asarray(x), np.asarray(W, dtype=np.intp)
    return None

"""Task progress inference: the posterior P(S | s_1:i) over task states (paper Eq. 2).

The observations are a stream of detected operations ("block 5 inserted"). Detections can
be missed, and a detection can be false. The tracker is an exact forward filter (an HMM
whose steps are observations) on the expanded state graph of a `TaskGraph`:

Generative model between observation i-1 and observation i, from the true state s:
  repeat:
    with probability `p_false`: the observation is a false alarm, state unchanged;
    else, if s is terminal (no operation allowed), the stream ends (no more observations);
    else the worker performs an allowed operation a ~ pi(a | s) (uniform over the allowed
    ones), s <- s + a; with probability 1 - `p_miss` it is detected (the observation is a),
    otherwise it is missed and the loop goes on.
A false alarm names an operation uniformly among all operations of the graph.

With d = p_false, a_s = 1 - d for non-terminal states and 0 for terminal ones,
P[s, s'] = pi(s -> s'), the missed-step matrix M = diag(a) p_miss P and G = (I - M)^-1 (sum
over any number of missed operations), the observation kernel of operation o is

    T_o = G (d I / n_ops + diag(a) (1 - p_miss) P_o),

rows of sum_o T_o sum to one except for the chance that the stream ends, and the filter is
alpha_i = alpha_{i-1} T_{o_i} (normalised):
alpha_i(S) = P(S | s_1:i) where S is the state right after observation i. States are numbered
level by level, so M is strictly upper triangular and G is exact.

An observation the graph forbids in the most likely state (out of order, already done) is
flagged in the `UpdateResult`; the filter explains it as a false alarm or as missed operations,
so the posterior stays on valid states. With `p_false = 0` an observation no state explains has
zero likelihood: it is flagged `impossible` and the posterior is left unchanged.

`retract(event)` takes back the latest observation of an operation that other evidence shows
false (a block reported inserted is seen on the table afterwards): the filter is run again
from the prior over the remaining observations, so the posterior is exactly the one the
stream without that report would have given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from pydantic import Field

from proact.config import Config
from proact.errors import TaskGraphError
from proact.task.graph import TaskGraph, TaskState

__all__ = ["ProgressTracker", "TrackerConfig", "UpdateResult"]

FloatArray = NDArray[np.float64]
_DENSE_MAX = 3000  # states; above this the kernel is applied by a sparse triangular solve


class TrackerConfig(Config):
    """Observation model of the progress tracker."""

    p_miss: float = Field(0.05, ge=0.0, lt=1.0)  # an operation performed is not detected
    p_false: float = Field(0.02, ge=0.0, lt=1.0)  # an observation slot holds a false alarm


@dataclass(frozen=True)
class UpdateResult:
    """What one observation did to the tracker."""

    event: object  # as given
    op: str | None  # resolved operation id (None: unknown)
    prev_state: TaskState  # most likely state before the observation
    state: TaskState  # most likely state after it
    forbidden: bool  # the operation breaks the rules in `prev_state` (or is unknown)
    reason: str | None  # why it is forbidden (None when allowed)
    p_false_alarm: float  # posterior probability that the observation was false
    impossible: bool  # no state explains it (only when p_false == 0): posterior unchanged
    log_likelihood: float  # log P(o_i | o_1:i-1); -inf when impossible or unknown

    @property
    def flagged(self) -> bool:
        """The observation is suspicious: forbidden, unknown or impossible."""
        return self.forbidden or self.impossible or self.op is None

    @property
    def accepted(self) -> bool:
        """The filter believes the operation happened (false-alarm probability below 1/2)."""
        return self.op is not None and not self.impossible and self.p_false_alarm < 0.5


class ProgressTracker:
    """Forward filter of the task state from observed operations (see the module docstring).

    `update(event)` takes an operation id, an integer alias (block number) or an event with a
    `block` attribute (a `WorkerEvent` of kind "insert"; other kinds are ignored and flagged).
    """

    def __init__(self, graph: TaskGraph, config: TrackerConfig | None = None) -> None:
        self.graph = graph
        self.config = config if config is not None else TrackerConfig()
        n, n_ops = graph.n_states, graph.n_operations
        src, op, dst = (graph.transitions[:, k] for k in range(3))
        n_out = np.bincount(src, minlength=n).astype(np.float64)
        terminal = n_out == 0
        pf, pm = self.config.p_false, self.config.p_miss
        self._d = np.full(n, pf)  # false-alarm probability per state
        a = np.where(terminal, 0.0, 1.0 - pf)  # probability the worker acts next
        pi = 1.0 / np.maximum(n_out[src], 1.0)  # uniform choice among allowed operations
        self._u = 1.0 / n_ops  # label distribution of a false alarm
        # Per operation: source and target states and the weight a_s (1 - p_miss) pi(o | s).
        w = a[src] * (1.0 - pm) * pi
        order = np.argsort(op, kind="stable")
        bounds = np.searchsorted(op[order], np.arange(n_ops + 1))
        self._edges: list[tuple[NDArray[np.int64], NDArray[np.int64], FloatArray]] = []
        for k in range(n_ops):
            sel = order[bounds[k] : bounds[k + 1]]
            self._edges.append((src[sel], dst[sel], w[sel]))
        m_vals = a[src] * pm * pi
        self._dense = n <= _DENSE_MAX
        if self._dense:
            I_minus_M = np.eye(n)
            np.add.at(I_minus_M, (src, dst), -m_vals)
            # States are numbered level by level, so every edge goes from a lower to a higher
            # index: I - M is unit upper triangular and G = (I - M)^-1 is exact.
            self._G = scipy.linalg.solve_triangular(I_minus_M, np.eye(n), unit_diagonal=True)
        else:
            import scipy.sparse as sp

            eye = sp.identity(n, format="csr")
            M = sp.csr_matrix((m_vals, (src, dst)), shape=(n, n))
            self._ImMT = (eye - M).T.tocsr()
        self._masks = graph.done_matrix().astype(np.float64)  # (N, n_ops)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, prior: FloatArray | None = None) -> None:
        """Start over: all mass on the initial state, or on `prior` (N,) (normalised)."""
        n = self.graph.n_states
        if prior is None:
            alpha = np.zeros(n)
            alpha[self.graph.initial.index] = 1.0
        else:
            alpha = np.array(prior, dtype=np.float64).reshape(-1)
            if alpha.shape != (n,) or not np.all(np.isfinite(alpha)) or np.any(alpha < 0):
                raise TaskGraphError(
                    f"prior must be ({n},) finite and non-negative, got shape {alpha.shape}"
                )
            if alpha.sum() <= 0:
                raise TaskGraphError("prior must have positive mass")
            alpha = alpha / alpha.sum()
        self._alpha = alpha
        self._prior = alpha.copy()
        self._observed: list[tuple[object, str | None]] = []  # (event, resolved op) in order
        self.log_evidence = 0.0  # log P(s_1:i)
        self.path: list[TaskState] = [self.state]  # most likely state after each update

    @property
    def posterior(self) -> FloatArray:
        """(N,) P(S_k | s_1:i), indexed like `graph.states` (a read-only view)."""
        view = self._alpha.view()
        view.flags.writeable = False
        return view

    @property
    def state(self) -> TaskState:
        """The most likely task state (ties: the lowest index, i.e. the least progress)."""
        return self.graph.states[int(np.argmax(self._alpha))]

    @property
    def confidence(self) -> float:
        """Posterior probability of `state`."""
        return float(self._alpha.max())

    def allowed_next(self) -> tuple[str, ...]:
        """Operations allowed next in the most likely state."""
        return self.graph.allowed_operations(self.state)

    def p_done(self) -> dict[str, float]:
        """Marginal posterior probability that each operation is done."""
        p = self._alpha @ self._masks
        return {op: float(v) for op, v in zip(self.graph.op_ids, p, strict=True)}

    # ------------------------------------------------------------------ filtering
    def _beta(self) -> FloatArray:
        if self._dense:
            return np.asarray(self._alpha @ self._G)
        import scipy.sparse.linalg as spl

        return np.asarray(spl.spsolve_triangular(self._ImMT, self._alpha, lower=True))

    def likelihoods(self, op: str) -> tuple[FloatArray, FloatArray]:
        """Unnormalised next posterior split into (true detection, false alarm) parts, each (N,)."""
        j = self.graph.op_number(op)
        beta = self._beta()
        false_part = beta * self._d * self._u
        true_part = np.zeros_like(beta)
        src, dst, w = self._edges[j]
        np.add.at(true_part, dst, beta[src] * w)
        return true_part, false_part

    def retract(self, event: object) -> bool:
        """Take back the latest observation of `event`'s operation (an operation id, block
        number or insert event); the filter is rerun from the prior over the others. Returns
        whether there was one to take back (else nothing changes)."""
        kind = getattr(event, "kind", None)
        op = self.graph.resolve(event) if kind in (None, "insert") else None
        if op is None:
            return False
        hits = [i for i, (_, o) in enumerate(self._observed) if o == op]
        if not hits:
            return False
        keep = [e for i, (e, _) in enumerate(self._observed) if i != hits[-1]]
        self.reset(self._prior)
        for e in keep:
            self.update(e)
        return True

    def update(self, event: object) -> UpdateResult:
        """Take one observed operation; never raises for bad observations (they are flagged)."""
        prev = self.state
        kind = getattr(event, "kind", None)
        op = self.graph.resolve(event) if kind in (None, "insert") else None
        self._observed.append((event, op))
        if op is None:
            why = (
                f"event kind {kind!r} is not an operation"
                if kind not in (None, "insert")
                else f"unknown operation {event!r}"
            )
            res = UpdateResult(event, None, prev, prev, True, why, 1.0, False, -math.inf)
            self.path.append(prev)
            return res
        reason = self.graph.violation(prev, op)
        true_part, false_part = self.likelihoods(op)
        t_sum, f_sum = float(true_part.sum()), float(false_part.sum())
        total = t_sum + f_sum
        if not total > 1e-300 or not math.isfinite(total):
            self.path.append(prev)
            return UpdateResult(
                event, op, prev, prev, True, reason or "no state explains it", 1.0, True, -math.inf
            )
        self._alpha = (true_part + false_part) / total
        self.log_evidence += math.log(total)
        new = self.state
        self.path.append(new)
        return UpdateResult(
            event, op, prev, new, reason is not None, reason, f_sum / total, False, math.log(total)
        )

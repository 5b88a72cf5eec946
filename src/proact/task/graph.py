"""AND/OR task graphs of assembly plans and their expansion to task states S_1..S_N.

An assembly plan (Homem de Mello and Sanderson's AND/OR graphs, in the compact form of
`proact.task.schema`) is a set of operations with constraints: precedence, "finish the
started group before starting another of the set" (`one_at_a_time`), and free order
otherwise. A task state is the set of operations done so far; `TaskGraph` enumerates every
state reachable from the empty one under the constraints (breadth first, so states are
numbered level by level) and the transitions between them.

Validation (at construction, `TaskGraphError` naming the file and the node): unknown parts,
operations or groups; duplicate ids; precedence cycles; operations that can never be
performed (unreachable nodes); states from which the goal cannot be reached; an unreachable
goal; plans larger than `max_states`.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from proact.config import config_from_mapping, read_yaml
from proact.errors import ConfigError, TaskGraphError
from proact.task.schema import GoalSpec, TaskSpec

__all__ = [
    "Group",
    "Operation",
    "TaskGraph",
    "TaskState",
    "container_task",
    "engine_task",
    "task_path",
]

OpRef = str | int


@dataclass(frozen=True)
class Operation:
    """One assembly operation (a leaf of the AND/OR graph)."""

    id: str
    label: str
    parts: tuple[str, ...]
    index: int | None = None  # integer alias (block number)
    intention: int | None = None  # intention class of reaching for this operation's part
    goal: GoalSpec | None = None  # robot goal helping with it (own or its group's)


@dataclass(frozen=True)
class Group:
    """An AND node: all its operations, in any order."""

    id: str
    label: str
    operations: tuple[str, ...]
    goal: GoalSpec | None = None


@dataclass(frozen=True)
class TaskState:
    """A task state S_k: the operations done. States compare by `index` within one graph."""

    index: int
    done: frozenset[str]

    def __str__(self) -> str:
        inner = ", ".join(sorted(self.done)) if self.done else "-"
        return f"S{self.index}{{{inner}}}"


StateRef = TaskState | int


class TaskGraph:
    """The expanded graph of task states of one assembly plan.

    Attributes: `name`, `source` (file or "<memory>"), `operations`, `groups`, `states`
    (S_1..S_N as `TaskState`, breadth-first: `states[0]` is the initial state), `initial`,
    `goal`, `transitions` ((n_edges, 3) int array of source state, operation number, target).
    """

    def __init__(self, spec: TaskSpec, *, source: str = "<memory>") -> None:
        self.name = spec.name
        self.description = spec.description
        self.source = source
        self._check_ids(spec)
        self.operations: tuple[Operation, ...] = self._build_operations(spec)
        self.groups: tuple[Group, ...] = tuple(
            Group(g.id, g.label or g.id, tuple(g.operations), g.goal) for g in spec.groups
        )
        self.op_ids: tuple[str, ...] = tuple(op.id for op in self.operations)
        self._op_num = {op_id: k for k, op_id in enumerate(self.op_ids)}
        self._group = {g.id: g for g in self.groups}
        self._by_index = {op.index: op.id for op in self.operations if op.index is not None}
        self._by_intention = {
            op.intention: op.id for op in self.operations if op.intention is not None
        }
        self._pred = self._build_precedence(spec)
        self._exclusive = self._build_exclusive(spec)
        self._expand(spec.max_states)
        self._check_reachability()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_yaml(cls, path: str | Path) -> TaskGraph:
        """Load and validate a plan file; any fault raises `TaskGraphError` naming the file."""
        try:
            data = read_yaml(path)
        except ConfigError as exc:
            raise TaskGraphError(str(exc)) from None
        return cls.from_mapping(data, source=str(path))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, source: str = "<memory>") -> TaskGraph:
        """Build from a parsed YAML mapping (see `proact.task.schema`)."""
        try:
            spec = config_from_mapping(data, TaskSpec, source=source)
        except ConfigError as exc:
            raise TaskGraphError(str(exc)) from None
        return cls(spec, source=source)

    def _fail(self, what: str) -> TaskGraphError:
        return TaskGraphError(f"{self.source}: task '{self.name}': {what}")

    def _check_ids(self, spec: TaskSpec) -> None:
        for kind, ids in (
            ("part", spec.parts),
            ("operation", [o.id for o in spec.operations]),
            ("group", [g.id for g in spec.groups]),
        ):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                raise self._fail(f"duplicate {kind} id '{dup[0]}'")
        clash = sorted({o.id for o in spec.operations} & {g.id for g in spec.groups})
        if clash:
            raise self._fail(f"id '{clash[0]}' names both an operation and a group")
        parts = set(spec.parts)
        for op in spec.operations:
            for p in op.parts:
                if p not in parts:
                    raise self._fail(f"operation '{op.id}' uses unknown part '{p}'")
        op_ids = {o.id for o in spec.operations}
        for g in spec.groups:
            for o in g.operations:
                if o not in op_ids:
                    raise self._fail(f"group '{g.id}' lists unknown operation '{o}'")
            if len(set(g.operations)) != len(g.operations):
                raise self._fail(f"group '{g.id}' lists an operation twice")
        for attr in ("index", "intention"):
            values = [getattr(o, attr) for o in spec.operations if getattr(o, attr) is not None]
            repeated = sorted({v for v in values if values.count(v) > 1})
            if repeated:
                raise self._fail(f"two operations share the {attr} {repeated[0]}")

    def _build_operations(self, spec: TaskSpec) -> tuple[Operation, ...]:
        group_goal: dict[str, GoalSpec] = {}
        for g in spec.groups:
            for o in g.operations:
                if g.goal is not None:
                    group_goal.setdefault(o, g.goal)
        return tuple(
            Operation(
                o.id,
                o.label or o.id,
                tuple(o.parts),
                o.index,
                o.intention,
                o.goal if o.goal is not None else group_goal.get(o.id),
            )
            for o in spec.operations
        )

    def _refs(self, refs: Iterable[str], where: str) -> list[int]:
        """Operation numbers of a list of operation or group ids."""
        out: list[int] = []
        for r in refs:
            if r in self._op_num:
                out.append(self._op_num[r])
            elif r in self._group:
                out.extend(self._op_num[o] for o in self._group[r].operations)
            else:
                raise self._fail(f"{where} refers to unknown operation or group '{r}'")
        return out

    def _build_precedence(self, spec: TaskSpec) -> list[int]:
        """Bit mask of the operations that must precede each operation."""
        n = len(self.op_ids)
        succ: list[set[int]] = [set() for _ in range(n)]
        for k, c in enumerate(spec.constraints.precedence):
            where = f"constraints.precedence[{k}]"
            for a in self._refs(c.before, where):
                for b in self._refs(c.after, where):
                    if a == b:
                        raise self._fail(
                            f"{where}: precedence cycle: operation '{self.op_ids[a]}' "
                            "must come before itself"
                        )
                    succ[a].add(b)
        cycle = _find_cycle(succ)
        if cycle:
            chain = " -> ".join(self.op_ids[c] for c in cycle)
            raise self._fail(f"precedence cycle: {chain}")
        # Transitive predecessors, so a state test is one mask comparison.
        pred = [0] * n
        for a in _topological_order(succ):
            for b in succ[a]:
                pred[b] |= pred[a] | (1 << a)
        return pred

    def _build_exclusive(self, spec: TaskSpec) -> list[list[tuple[int, str]]]:
        """For each operation: (mask, id) of the other groups of its one-at-a-time sets."""
        n = len(self.op_ids)
        out: list[list[tuple[int, str]]] = [[] for _ in range(n)]
        self._exclusive_sets: list[tuple[str, ...]] = []
        for k, group_ids in enumerate(spec.constraints.one_at_a_time):
            where = f"constraints.one_at_a_time[{k}]"
            if len(set(group_ids)) != len(group_ids):
                raise self._fail(f"{where} lists a group twice")
            masks: dict[str, int] = {}
            owner: dict[int, str] = {}
            for gid in group_ids:
                if gid not in self._group:
                    raise self._fail(f"{where} refers to unknown group '{gid}'")
                mask = 0
                for o in self._group[gid].operations:
                    j = self._op_num[o]
                    if j in owner:
                        raise self._fail(
                            f"{where}: operation '{o}' is in both group '{owner[j]}' and '{gid}'"
                        )
                    owner[j] = gid
                    mask |= 1 << j
                masks[gid] = mask
            for gid in masks:
                others = [(m, g) for g, m in masks.items() if g != gid]
                for o in self._group[gid].operations:
                    out[self._op_num[o]].extend(others)
            self._exclusive_sets.append(tuple(group_ids))
        return out

    def _allowed_mask(self, mask: int, j: int) -> bool:
        if mask >> j & 1 or mask & self._pred[j] != self._pred[j]:
            return False
        for other, _ in self._exclusive[j]:
            started = mask & other
            if started and started != other:
                return False
        return True

    def _expand(self, max_states: int) -> None:
        n = len(self.op_ids)
        index: dict[int, int] = {0: 0}
        masks: list[int] = [0]
        edges: list[tuple[int, int, int]] = []
        queue: deque[int] = deque([0])
        while queue:
            mask = queue.popleft()
            s = index[mask]
            for j in range(n):
                if self._allowed_mask(mask, j):
                    nxt = mask | (1 << j)
                    if nxt not in index:
                        if len(masks) >= max_states:
                            raise self._fail(
                                f"more than max_states={max_states} task states; "
                                "add constraints or raise max_states"
                            )
                        index[nxt] = len(masks)
                        masks.append(nxt)
                        queue.append(nxt)
                    edges.append((s, j, index[nxt]))
        self._index = index
        self._masks = masks
        self.transitions: NDArray[np.int64] = np.array(edges, dtype=np.int64).reshape(-1, 3)
        self._succ: list[dict[int, int]] = [{} for _ in masks]
        for s, j, t in edges:
            self._succ[s][j] = t
        self.states: tuple[TaskState, ...] = tuple(
            TaskState(k, frozenset(self.op_ids[j] for j in range(n) if m >> j & 1))
            for k, m in enumerate(masks)
        )
        self.initial: TaskState = self.states[0]
        full = (1 << n) - 1
        self._goal_index = index.get(full, -1)

    def _check_reachability(self) -> None:
        performed = set(int(j) for j in self.transitions[:, 1])
        for j, op_id in enumerate(self.op_ids):
            if j not in performed:
                raise self._fail(
                    f"operation '{op_id}' can never be performed (unreachable): "
                    "its constraints exclude it from every reachable state"
                )
        if self._goal_index < 0:
            raise self._fail("the goal state (all operations done) cannot be reached")
        # Every state must lead to the goal: walk back from it.
        pred: list[list[int]] = [[] for _ in self.states]
        for s, _, t in self.transitions:
            pred[int(t)].append(int(s))
        seen = {self._goal_index}
        stack = [self._goal_index]
        while stack:
            for p in pred[stack.pop()]:
                if p not in seen:
                    seen.add(p)
                    stack.append(p)
        if len(seen) != len(self.states):
            bad = min(k for k in range(len(self.states)) if k not in seen)
            raise self._fail(
                f"the goal cannot be reached from state {self.states[bad]} (a dead end)"
            )
        self.goal: TaskState = self.states[self._goal_index]

    # ------------------------------------------------------------------ queries
    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_operations(self) -> int:
        return len(self.op_ids)

    def operation(self, op: OpRef) -> Operation:
        """The operation with id `op` (or integer alias); `TaskGraphError` if unknown."""
        op_id = self.resolve(op)
        if op_id is None:
            raise self._fail(f"unknown operation {op!r}")
        return self.operations[self._op_num[op_id]]

    def op_number(self, op: OpRef) -> int:
        """Position of an operation in `op_ids`."""
        return self._op_num[self.operation(op).id]

    def resolve(self, op: object) -> str | None:
        """Operation id of an id, an integer alias (block number) or an event; None if unknown.

        Accepts a `str` id (or the decimal text of an alias), an `int` alias, or any object with
        a `block` attribute (e.g. `proact.human.scene.WorkerEvent`).
        """
        block = getattr(op, "block", None)
        if block is not None and not isinstance(op, (str, int)):
            op = block
        if isinstance(op, bool):
            return None
        if isinstance(op, (int, np.integer)):
            return self._by_index.get(int(op))
        if isinstance(op, str):
            if op in self._op_num:
                return op
            if op.strip().lstrip("-").isdigit():
                return self._by_index.get(int(op))
        return None

    def operation_of_intention(self, intention: int) -> str | None:
        """The operation whose part a human with intention class `intention` reaches for."""
        return self._by_intention.get(int(intention))

    def group(self, group_id: str) -> Group:
        try:
            return self._group[group_id]
        except KeyError:
            raise self._fail(f"unknown group '{group_id}'") from None

    def state(self, ref: StateRef | Iterable[OpRef]) -> TaskState:
        """A state by index, itself, or by the set of operations done."""
        if isinstance(ref, TaskState):
            if not (0 <= ref.index < self.n_states) or self.states[ref.index] != ref:
                raise self._fail(f"{ref} is not a state of this graph")
            return ref
        if isinstance(ref, (int, np.integer)):
            if not 0 <= int(ref) < self.n_states:
                raise self._fail(f"state index {ref} out of range 0..{self.n_states - 1}")
            return self.states[int(ref)]
        mask = 0
        for op in ref:
            mask |= 1 << self.op_number(op)
        if mask not in self._index:
            done = sorted(self.op_ids[j] for j in range(self.n_operations) if mask >> j & 1)
            raise self._fail(f"no task state has exactly the operations {done} done")
        return self.states[self._index[mask]]

    def mask(self, state: StateRef) -> int:
        """Bit mask of the operations done in `state` (bit k: `op_ids[k]`)."""
        return self._masks[self.state(state).index]

    def done_matrix(self) -> NDArray[np.bool_]:
        """(N, n_ops) indicator: entry [k, j] is True when `op_ids[j]` is done in state k."""
        masks = np.array(self._masks, dtype=object)[:, None]
        bits = np.array([1 << j for j in range(self.n_operations)], dtype=object)[None, :]
        return np.asarray((masks & bits) != 0, dtype=bool)

    def allowed_operations(self, state: StateRef) -> tuple[str, ...]:
        """Operations that may be performed next in `state` (ids, in `op_ids` order)."""
        s = self.state(state).index
        return tuple(self.op_ids[j] for j in sorted(self._succ[s]))

    def is_allowed(self, state: StateRef, op: object) -> bool:
        op_id = self.resolve(op)
        return op_id is not None and self._op_num[op_id] in self._succ[self.state(state).index]

    def violation(self, state: StateRef, op: object) -> str | None:
        """Why performing `op` in `state` breaks the task rules, or None if it is allowed."""
        st = self.state(state)
        op_id = self.resolve(op)
        if op_id is None:
            return f"unknown operation {op!r}"
        j = self._op_num[op_id]
        if j in self._succ[st.index]:
            return None
        mask = self._masks[st.index]
        if mask >> j & 1:
            return f"'{op_id}' is already done"
        missing = self._pred[j] & ~mask
        if missing:
            names = [self.op_ids[k] for k in range(self.n_operations) if missing >> k & 1]
            return f"'{op_id}' requires {', '.join(names)} first"
        for other, gid in self._exclusive[j]:
            started = mask & other
            if started and started != other:
                left = [
                    self.op_ids[k] for k in range(self.n_operations) if (other & ~mask) >> k & 1
                ]
                mine = self.group_of(op_id)
                return (
                    f"group '{gid}' is unfinished ({', '.join(left)} left) and "
                    f"'{op_id}' belongs to group '{mine}'"
                )
        return f"'{op_id}' is not allowed in {st}"  # not reached for plans of this schema

    def next_state(self, state: StateRef, op: object) -> TaskState:
        """The state after performing `op` in `state`; `TaskGraphError` if not allowed."""
        st = self.state(state)
        why = self.violation(st, op)
        if why is not None:
            raise self._fail(f"in {st}: {why}")
        op_id = self.resolve(op)
        assert op_id is not None
        return self.states[self._succ[st.index][self._op_num[op_id]]]

    def successors(self, state: StateRef) -> dict[str, TaskState]:
        """Allowed operation id -> the state it leads to."""
        s = self.state(state).index
        return {self.op_ids[j]: self.states[t] for j, t in sorted(self._succ[s].items())}

    def run(self, ops: Iterable[object], start: StateRef | None = None) -> list[TaskState]:
        """The path of states of performing `ops` in order from `start` (default: initial)."""
        st = self.initial if start is None else self.state(start)
        path = [st]
        for op in ops:
            st = self.next_state(st, op)
            path.append(st)
        return path

    def level(self, state: StateRef) -> int:
        """Number of operations done in `state`."""
        return len(self.state(state).done)

    def group_of(self, op: OpRef, *, exclusive_only: bool = False) -> str | None:
        """The (first) group containing `op`, or None; with `exclusive_only`, only groups in a
        one-at-a-time set count."""
        op_id = self.operation(op).id
        for g in self.groups:
            if op_id in g.operations and (not exclusive_only or self._is_exclusive(g.id)):
                return g.id
        return None

    def _is_exclusive(self, gid: str) -> bool:
        return any(gid in s for s in self._exclusive_sets)

    @property
    def exclusive_sets(self) -> tuple[tuple[str, ...], ...]:
        """The one-at-a-time sets of group ids."""
        return tuple(self._exclusive_sets)

    def group_in_progress(self, state: StateRef) -> str | None:
        """The one-at-a-time group started but unfinished in `state`, or None."""
        done = self.state(state).done
        for gids in self._exclusive_sets:
            for gid in gids:
                ops = self._group[gid].operations
                n = sum(o in done for o in ops)
                if 0 < n < len(ops):
                    return gid
        return None

    def groups_done(self, state: StateRef) -> tuple[str, ...]:
        """Groups all of whose operations are done in `state`."""
        done = self.state(state).done
        return tuple(g.id for g in self.groups if all(o in done for o in g.operations))

    def groups_open(self, state: StateRef) -> tuple[str, ...]:
        """Groups of one-at-a-time sets not started in `state` (candidates for what comes next)."""
        done = self.state(state).done
        out = []
        for gids in self._exclusive_sets:
            for gid in gids:
                if not any(o in done for o in self._group[gid].operations):
                    out.append(gid)
        return tuple(out)

    def goal_of(self, op: OpRef) -> GoalSpec | None:
        """The robot goal that helps with `op` (from the operation or its group)."""
        return self.operation(op).goal

    def levels(self) -> list[list[TaskState]]:
        """States grouped by the number of operations done."""
        out: list[list[TaskState]] = [[] for _ in range(self.n_operations + 1)]
        for st in self.states:
            out[len(st.done)].append(st)
        return out

    def __repr__(self) -> str:
        return (
            f"TaskGraph({self.name!r}, {self.n_operations} operations, "
            f"{self.n_states} states, {len(self.transitions)} transitions)"
        )


def _find_cycle(succ: Sequence[set[int]]) -> list[int]:
    """A cycle (first node repeated at the end) of the digraph `succ`, or []."""
    color = [0] * len(succ)  # 0 new, 1 on stack, 2 done
    parent = [-1] * len(succ)
    for root in range(len(succ)):
        if color[root]:
            continue
        stack = [(root, iter(sorted(succ[root])))]
        color[root] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                color[node] = 2
                stack.pop()
            elif color[nxt] == 1:
                cycle = [nxt]
                cur = node
                while cur != nxt:
                    cycle.append(cur)
                    cur = parent[cur]
                cycle.append(nxt)
                return cycle[::-1]
            elif color[nxt] == 0:
                color[nxt] = 1
                parent[nxt] = node
                stack.append((nxt, iter(sorted(succ[nxt]))))
    return []


def _topological_order(succ: Sequence[set[int]]) -> list[int]:
    indeg = [0] * len(succ)
    for s in succ:
        for b in s:
            indeg[b] += 1
    queue = deque(k for k, d in enumerate(indeg) if d == 0)
    out = []
    while queue:
        a = queue.popleft()
        out.append(a)
        for b in sorted(succ[a]):
            indeg[b] -= 1
            if indeg[b] == 0:
                queue.append(b)
    return out


def task_path(name: str) -> Path:
    """Path of a plan shipped with proact (`proact/task/tasks/<name>.yaml`)."""
    path = Path(str(resources.files("proact.task") / "tasks" / f"{name}.yaml"))
    if not path.is_file():
        raise TaskGraphError(f"{path}: no shipped task named '{name}'")
    return path


@functools.cache
def container_task() -> TaskGraph:
    """The paper's co-assembly task: 12 blocks, 4 surfaces (block i on surface ceil(i/3)),
    one surface at a time, any surface order, any block order within a surface.

    Built once and shared (a `TaskGraph` is not changed by any of its methods)."""
    return TaskGraph.from_yaml(task_path("container"))


@functools.cache
def engine_task() -> TaskGraph:
    """An engine-style plan: two independent sub-assemblies, then a cover before four screws
    that go in any order."""
    return TaskGraph.from_yaml(task_path("engine"))

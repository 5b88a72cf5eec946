"""Small plans shared by the task tests, and an independent statement of their rules."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Rules:
    """A plan stated as plain rules (precedence pairs, one-at-a-time groups), checked directly."""

    ops: list[str]
    precedence: list[tuple[str, str]] = field(default_factory=list)  # (before, after)
    exclusive: list[list[str]] = field(default_factory=list)  # groups of one one-at-a-time set

    def allowed(self, done: frozenset[str], op: str) -> bool:
        if op in done:
            return False
        if any(b == op and a not in done for a, b in self.precedence):
            return False
        for group in self.exclusive:
            if op in group:
                continue
            started = [o for o in group if o in done]
            if started and len(started) < len(group) and any(op in g for g in self.exclusive):
                return False
        return True

    def to_mapping(self, name: str = "mini") -> dict[str, Any]:
        return {
            "name": name,
            "parts": ["base", *[f"p_{o}" for o in self.ops]],
            "operations": [
                {"id": o, "parts": ["base", f"p_{o}"], "index": k + 1, "intention": k + 1}
                for k, o in enumerate(self.ops)
            ],
            "groups": [
                {"id": f"g{k}", "operations": list(g), "goal": {"display": k + 1}}
                for k, g in enumerate(self.exclusive)
            ],
            "constraints": {
                "precedence": [{"before": a, "after": b} for a, b in self.precedence],
                "one_at_a_time": [[f"g{k}" for k in range(len(self.exclusive))]]
                if self.exclusive
                else [],
            },
        }


def reachable_states(rules: Rules) -> set[frozenset[str]]:
    """Every set of operations reachable from nothing by allowed steps (depth-first)."""
    seen = {frozenset()}
    stack: list[frozenset[str]] = [frozenset()]
    while stack:
        s = stack.pop()
        for op in rules.ops:
            if rules.allowed(s, op):
                t = s | {op}
                if t not in seen:
                    seen.add(t)
                    stack.append(t)
    return seen


def mini_container(surfaces: Sequence[Sequence[str]] = (("a1", "a2"), ("b1", "b2"))) -> Rules:
    """Two surfaces of two blocks, one surface at a time."""
    return Rules(ops=[o for s in surfaces for o in s], exclusive=[list(s) for s in surfaces])

"""The YAML schema of an assembly plan (an AND/OR task graph in compact form).

A plan lists the parts, the operations (each acts on some parts) and the constraints
between them; `proact.task.graph.TaskGraph` expands it to the graph of task states.

```yaml
name: container
parts: [container, block1, block2, ...]
operations:                      # the leaves of the AND/OR graph
  - {id: b1, label: "1", parts: [container, block1], index: 1, intention: 1}
groups:                          # AND nodes: every operation of a group, in any order
  - {id: surface1, operations: [b1, b2, b3], goal: {display: 1}}
constraints:
  precedence:                    # every `before` item is done before any `after` item
    - {before: [cover], after: [screws]}
  one_at_a_time:                 # OR over the groups of a set: finish the started one first
    - [surface1, surface2, surface3, surface4]
```

Items in `precedence` are operation or group ids (a group stands for all its operations).
Operations not constrained are free: any order, interleaved with anything. `index` is an
integer alias of an operation (the block number of "block 5 inserted"); `intention` is the
intention class of the human reaching for the operation's part (0 is reserved for "other");
`goal` is the robot goal that helps with the operation (e.g. display surface 1), given on the
operation or on its group.
"""

from __future__ import annotations

from pydantic import Field, field_validator

from proact.config import Config

__all__ = [
    "ConstraintsSpec",
    "GoalSpec",
    "GroupSpec",
    "OperationSpec",
    "PrecedenceSpec",
    "TaskSpec",
]

_ID = r"^[A-Za-z_][A-Za-z0-9_.\-]*$"


def _as_list(value: object) -> object:
    """Allow a single id where a list of ids is expected."""
    return [value] if isinstance(value, str) else value


class GoalSpec(Config):
    """A robot goal helping with an operation: display a surface (int or a named side)."""

    display: int | str


class OperationSpec(Config):
    id: str = Field(pattern=_ID)
    label: str | None = None  # short text for pictures; defaults to the id
    parts: list[str] = Field(min_length=1)
    index: int | None = None  # integer alias (e.g. the block number)
    intention: int | None = Field(None, ge=1)  # class of "reaching for this operation's part"
    goal: GoalSpec | None = None


class GroupSpec(Config):
    id: str = Field(pattern=_ID)
    label: str | None = None
    operations: list[str] = Field(min_length=1)
    goal: GoalSpec | None = None  # the goal of each of its operations that gives none


class PrecedenceSpec(Config):
    before: list[str] = Field(min_length=1)
    after: list[str] = Field(min_length=1)

    _lists = field_validator("before", "after", mode="before")(_as_list)


class ConstraintsSpec(Config):
    precedence: list[PrecedenceSpec] = Field(default_factory=list)
    one_at_a_time: list[list[str]] = Field(default_factory=list)


class TaskSpec(Config):
    name: str
    description: str = ""
    parts: list[str] = Field(min_length=1)
    operations: list[OperationSpec] = Field(min_length=1)
    groups: list[GroupSpec] = Field(default_factory=list)
    constraints: ConstraintsSpec = Field(default_factory=ConstraintsSpec)
    max_states: int = Field(200_000, gt=0)  # expansion limit (a plan larger than this is an error)

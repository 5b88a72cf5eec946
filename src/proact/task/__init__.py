"""Task understanding: AND/OR task graphs, progress inference and their pictures.

- `TaskGraph.from_yaml(path)`, `container_task()`, `engine_task()`: plans expanded to task
  states S_1..S_N (`proact.task.graph`, schema in `proact.task.schema`).
- `ProgressTracker(graph, config)`: the posterior P(S | s_1:i) from observed operations that
  may be missed or false (paper Eq. 2; `proact.task.progress`).
- `render_task_graph(graph, path=None, out=...)`: a PNG of the state graph (`proact.task.render`).
"""

from proact.task.graph import (
    Group,
    Operation,
    TaskGraph,
    TaskState,
    container_task,
    engine_task,
    task_path,
)
from proact.task.progress import ProgressTracker, TrackerConfig, UpdateResult
from proact.task.render import render_task_graph

__all__ = [
    "Group",
    "Operation",
    "ProgressTracker",
    "TaskGraph",
    "TaskState",
    "TrackerConfig",
    "UpdateResult",
    "container_task",
    "engine_task",
    "render_task_graph",
    "task_path",
]

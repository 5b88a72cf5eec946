# Safety (paper Fig. safe_collab, second row): the worker starts early, while the robot moves.
name: safety_early
system: proactive
safety: {controller: ssa}
worker: {model: default, early_start: true}

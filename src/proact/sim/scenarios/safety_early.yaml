# Safety (paper Fig. safe_collab, second row): the worker starts early, while the robot moves
# (with probability 0.5 per block).
name: safety_early
system: proactive
safety: {controller: ssa}
worker: {model: default, params: {p_early_start: 0.5}}

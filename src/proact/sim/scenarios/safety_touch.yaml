# Safety (paper Fig. safe_collab, first row): the worker reaches toward the robot with the
# free hand (with probability 0.3 per block).
name: safety_touch
system: proactive
safety: {controller: ssa}
worker: {model: default, params: {p_touch: 0.3}}

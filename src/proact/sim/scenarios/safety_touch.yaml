# Safety (paper Fig. safe_collab, first row): the worker reaches toward the robot with the
# free hand once.
name: safety_touch
system: proactive
safety: {controller: ssa}
worker: {model: default, touch: true}

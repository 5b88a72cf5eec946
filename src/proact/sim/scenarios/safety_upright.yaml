# Safety (paper Fig. small_dist, top): the conservative, upright worker.
name: safety_upright
system: proactive
safety: {controller: ssa}
worker: {model: default, params: {posture: conservative}}

# Safety (paper Fig. small_dist, bottom): a worker who leans in toward the robot.
name: safety_lean
system: proactive
safety: {controller: ssa}
worker: {model: default, params: {posture: proactive}}

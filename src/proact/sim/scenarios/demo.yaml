# The demo: one proactive episode, the default (upright, right-handed) worker, 12 blocks, SSA.
name: demo
system: proactive
safety: {controller: ssa}
worker: {model: default}

# A short episode for tests: one surface (blocks 1-3), proactive, SSA.
name: short
system: proactive
safety: {controller: ssa}
blocks: [1, 2, 3]
time_limit: 60

# Table I (baseline vs proactive vs oracle): the study varies `system`, the worker
# (`worker.index` in the population) and the layout (`layout.seed`).
name: table1
system: proactive
safety: {controller: ssa}
worker: {model: population, population_size: 50, population_seed: 0}

# Robustness (paper Fig. robust_collab): the study varies surface orders, layouts and workers.
name: robustness
system: proactive
safety: {controller: ssa}
worker: {model: population, population_size: 50}
layout: {seed: 0}

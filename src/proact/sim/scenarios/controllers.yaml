# Controller comparison: the study varies safety.controller over
# none / stop_in_zone / iso_ssm / ssa / robust_ssa and system over baseline / proactive.
name: controllers
system: proactive
safety: {controller: ssa}
worker: {model: default, params: {posture: proactive}}

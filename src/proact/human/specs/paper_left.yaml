# Mirror image of paper_right.yaml for a left-handed worker.
handedness: left
default_rule: {avoid: true, d_min: 0.35}
rules:
  l_forearm: {avoid: false, d_min: 0.35, max_approach_speed: 1.1}
  l_hand: {avoid: false, d_min: 0.35, max_approach_speed: 1.3}

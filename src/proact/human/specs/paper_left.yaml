# Mirror image of paper_right.yaml for a left-handed worker.
handedness: left
default_rule: {avoid: true, d_min: 0.35}
rules:
  head: {avoid: true, d_min: 0.35, speed: 1.0}
  torso: {avoid: true, d_min: 0.35, speed: 1.0}
  l_upper_arm: {avoid: true, d_min: 0.35, speed: 1.0}
  l_forearm: {avoid: false, d_min: 0.35, max_approach_speed: 1.1, speed: 2.0}
  l_hand: {avoid: false, d_min: 0.35, max_approach_speed: 1.3, speed: 2.0}
  r_upper_arm: {avoid: true, d_min: 0.35, speed: 1.0}
  r_forearm: {avoid: true, d_min: 0.35, speed: 2.0}
  r_hand: {avoid: true, d_min: 0.35, speed: 2.0}

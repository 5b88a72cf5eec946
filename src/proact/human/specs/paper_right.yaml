# The paper's safety specification (Fig. safety_specification): a right-handed worker inserts
# with the right hand, so the right forearm and hand may come close; everything else is avoided
# with d_min = 0.35 m. Approach-speed caps: ISO/TS 15066 transient contact (see safety_spec.py).
# speed: each part's speed envelope [m/s] (body 1.0, forearms and hands 2.0; safety_spec.py).
handedness: right
default_rule: {avoid: true, d_min: 0.35}
rules:
  head: {avoid: true, d_min: 0.35, speed: 1.0}
  torso: {avoid: true, d_min: 0.35, speed: 1.0}
  r_upper_arm: {avoid: true, d_min: 0.35, speed: 1.0}
  r_forearm: {avoid: false, d_min: 0.35, max_approach_speed: 1.1, speed: 2.0}
  r_hand: {avoid: false, d_min: 0.35, max_approach_speed: 1.3, speed: 2.0}
  l_upper_arm: {avoid: true, d_min: 0.35, speed: 1.0}
  l_forearm: {avoid: true, d_min: 0.35, speed: 2.0}
  l_hand: {avoid: true, d_min: 0.35, speed: 2.0}

# The paper's safety specification (Fig. safety_specification): a right-handed worker inserts
# with the right hand, so the right forearm and hand may come close; everything else is avoided
# with d_min = 0.35 m. Approach-speed caps: ISO/TS 15066 transient contact (see safety_spec.py).
handedness: right
default_rule: {avoid: true, d_min: 0.35}
rules:
  r_forearm: {avoid: false, d_min: 0.35, max_approach_speed: 1.1}
  r_hand: {avoid: false, d_min: 0.35, max_approach_speed: 1.3}

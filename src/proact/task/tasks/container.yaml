# The paper's co-assembly task (Liu et al., CCTA 2023, Sec. III-A and Fig. taskgraph).
# 12 blocks go into holes on the 4 side surfaces of a container the robot holds; block i
# belongs to surface ceil(i/3). Rules: one surface at a time, any surface order, any block
# order within a surface. Intention class i = reaching block i (0 = other).
name: container
description: 12 blocks into 4 surfaces, one surface at a time, any order
parts: [container, block1, block2, block3, block4, block5, block6, block7, block8, block9, block10, block11, block12]
operations:
  - {id: b1, label: "1", parts: [container, block1], index: 1, intention: 1}
  - {id: b2, label: "2", parts: [container, block2], index: 2, intention: 2}
  - {id: b3, label: "3", parts: [container, block3], index: 3, intention: 3}
  - {id: b4, label: "4", parts: [container, block4], index: 4, intention: 4}
  - {id: b5, label: "5", parts: [container, block5], index: 5, intention: 5}
  - {id: b6, label: "6", parts: [container, block6], index: 6, intention: 6}
  - {id: b7, label: "7", parts: [container, block7], index: 7, intention: 7}
  - {id: b8, label: "8", parts: [container, block8], index: 8, intention: 8}
  - {id: b9, label: "9", parts: [container, block9], index: 9, intention: 9}
  - {id: b10, label: "10", parts: [container, block10], index: 10, intention: 10}
  - {id: b11, label: "11", parts: [container, block11], index: 11, intention: 11}
  - {id: b12, label: "12", parts: [container, block12], index: 12, intention: 12}
groups:
  - {id: surface1, label: "S1", operations: [b1, b2, b3], goal: {display: 1}}
  - {id: surface2, label: "S2", operations: [b4, b5, b6], goal: {display: 2}}
  - {id: surface3, label: "S3", operations: [b7, b8, b9], goal: {display: 3}}
  - {id: surface4, label: "S4", operations: [b10, b11, b12], goal: {display: 4}}
constraints:
  one_at_a_time:
    - [surface1, surface2, surface3, surface4]

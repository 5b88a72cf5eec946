# An engine-style plan, to show the format is not specific to the container.
# Two independent sub-assemblies (the intake: gasket, then manifold; the pump: pump body and
# its belt, in any order) can be interleaved freely. The cylinder-head cover goes on after the
# gasket, and its four screws go in after the cover, in any order. Goals: the robot turns the
# engine block so that the side being worked on faces the worker.
name: engine
description: two independent sub-assemblies; a cover before four screws in any order
parts: [block, gasket, manifold, pump, belt, cover, screw1, screw2, screw3, screw4]
operations:
  - {id: gasket, parts: [block, gasket], index: 1, intention: 1}
  - {id: manifold, parts: [block, gasket, manifold], index: 2, intention: 2}
  - {id: pump, parts: [block, pump], index: 3, intention: 3}
  - {id: belt, parts: [block, pump, belt], index: 4, intention: 4}
  - {id: cover, parts: [block, cover], index: 5, intention: 5}
  - {id: screw1, label: s1, parts: [cover, screw1], index: 6, intention: 6}
  - {id: screw2, label: s2, parts: [cover, screw2], index: 7, intention: 7}
  - {id: screw3, label: s3, parts: [cover, screw3], index: 8, intention: 8}
  - {id: screw4, label: s4, parts: [cover, screw4], index: 9, intention: 9}
groups:
  - {id: intake, operations: [gasket, manifold], goal: {display: left}}
  - {id: pump_unit, operations: [pump, belt], goal: {display: front}}
  - {id: head, operations: [cover, screw1, screw2, screw3, screw4], goal: {display: top}}
constraints:
  precedence:
    - {before: gasket, after: manifold}
    - {before: gasket, after: cover}
    - {before: cover, after: [screw1, screw2, screw3, screw4]}

# The paper's cabinet scenario (section VI), in our planar world: the target stands inside a
# cabinet whose sides and back are fixed objects (wood), its opening towards home (0.40, 0) closed
# by a movable and an elastic object (vegetation, foam), and another movable object inside beside
# the target. Every gap between neighbours is 5-16 mm, less than the tool's 40 mm diameter, and
# the reach limit (0.80 m from the base axis) closes the back corners: no collision-free path
# reaches the target. Pushing the movable (or the elastic) door inwards opens a 24 cm wide
# interior; the free motion space then grows (the paper: +37.5 %). As in the paper, the world is
# the cabinet: the table is its floor (its sides and back stand on the edges) and the strip in
# front of its opening, so that the free space is measured where the task is, not over a wide
# table that no interaction changes (on the 1.2 × 0.9 m table of the random layouts the same run
# grows it by 2 %).
# World frame: origin at the robot base, x forward, z up (REP 103); lengths in m, mass in kg,
# K in N/m, D in N*s/m, time in s. Schema: docs/scenarios.md.
name: cabinet
description: Target inside a cabinet of fixed objects (sides and back) whose opening is closed by a movable and an elastic object; a movable one inside beside the target.
table:                # the cabinet's floor and the space in front of it, where home is
  center: [0.63, 0.0]
  size: [0.56, 0.45]
  height: 0.0
objects:
  # the cabinet's left and right sides, 5 mm apart, and its back
  - {name: side_l1, kind: fixed, x: 0.560, y: 0.17, radius: 0.05, height: 0.10}
  - {name: side_l2, kind: fixed, x: 0.665, y: 0.17, radius: 0.05, height: 0.10}
  - {name: side_l3, kind: fixed, x: 0.770, y: 0.17, radius: 0.05, height: 0.10}
  - {name: side_r1, kind: fixed, x: 0.560, y: -0.17, radius: 0.05, height: 0.10}
  - {name: side_r2, kind: fixed, x: 0.665, y: -0.17, radius: 0.05, height: 0.10}
  - {name: side_r3, kind: fixed, x: 0.770, y: -0.17, radius: 0.05, height: 0.10}
  - {name: back, kind: fixed, x: 0.850, y: 0.0, radius: 0.05, height: 0.10}
  # the opening, between side_l1 and side_r1: two objects 1 cm apart, 5 mm from the sides
  - {name: door_movable, kind: movable, x: 0.56, y: 0.06, radius: 0.055, height: 0.10, mass: 0.4, friction: 0.4}
  - {name: door_elastic, kind: elastic, x: 0.56, y: -0.06, radius: 0.055, height: 0.10, mass: 0.4, friction: 0.1,
     stiffness: 300, damping: 8}
  # inside, beside the target
  - {name: inner, kind: movable, x: 0.68, y: 0.06, radius: 0.045, height: 0.10, mass: 0.3, friction: 0.4}
targets:
  - [0.70, -0.04]
target_tolerance: 0.005
time_limit: 180

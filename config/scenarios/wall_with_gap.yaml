# A wall across the way from home (0.40, 0) to the target: two wide fixed columns and, between
# them, a movable cylinder that fills the gap. The columns reach the table's side edges (with the
# tool's radius, 2 cm, no path runs round them) and stand 1 cm from the movable cylinder (less than
# the tool's 4 cm diameter), so there is no collision-free path: the tool must push the movable
# cylinder through the gap (it then passes in an 8 cm wide corridor for the tool's centre).
# World frame: origin at the robot base, x forward, z up (REP 103); SI units. Schema: docs/scenarios.md.
name: wall_with_gap
description: Two fixed columns (radius 18 cm) across the table and a movable cylinder (radius 5 cm) in the gap between them, 1 cm from each; the target behind.
table:
  center: [0.6, 0.0]
  size: [1.2, 0.9]
  height: 0.0
objects:
  - name: column_left
    kind: fixed           # never moves
    x: 0.60
    y: 0.24               # m: its side at y = 0.42, 3 cm from the table's edge (< the tool's 4 cm)
    radius: 0.18          # m
    height: 0.10          # m: below the wrist (15 cm above the table), so the probe alone meets it
  - name: door
    kind: movable         # free rigid cylinder, slides when pushed
    x: 0.60
    y: 0.0
    radius: 0.05          # m: 1 cm from each column
    height: 0.10
    mass: 0.4             # kg
    friction: 0.4         # Coulomb coefficient
  - name: column_right
    kind: fixed
    x: 0.60
    y: -0.24
    radius: 0.18
    height: 0.10
targets:
  - [0.74, 0.05]
target_tolerance: 0.005
time_limit: 150

# A wall of three across the way from home (0.40, 0) to the target: two fixed columns and, between
# them, a movable cylinder that fills the gap, 1 cm from each (less than the tool's 4 cm diameter).
# The straight way is through the gap: push the movable cylinder through it (the tool's centre then
# passes in an 8 cm wide corridor), or go round the end of the wall, about 1.4 times longer. Every object
# is a tabletop cylinder of the sizes the skin's circle fit expects (radius 2-15 cm).
# World frame: origin at the robot base, x forward, z up (REP 103); SI units. Schema: docs/scenarios.md.
name: wall_with_gap
description: A wall of three across the way, two fixed columns (radius 6 cm) and a movable cylinder (radius 5 cm) in the gap between them, 1 cm from each; the target behind.
table:
  center: [0.6, 0.0]
  size: [1.2, 0.9]
  height: 0.0
objects:
  - name: column_left
    kind: fixed           # never moves
    x: 0.60
    y: 0.12               # m: its side 1 cm from the movable cylinder's
    radius: 0.06          # m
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
    y: -0.12
    radius: 0.06
    height: 0.10
targets:
  - [0.74, 0.05]
target_tolerance: 0.005
time_limit: 150

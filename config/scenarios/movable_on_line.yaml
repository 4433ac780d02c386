# One movable cylinder on the straight line from home (0.40, 0) to the target: the tool pushes it ahead.
# The cylinder slides when pushed (0.4 kg, friction 0.4: about 1.6 N to move it); the target is
# behind it, so the tool pushes it along or aside before it reaches the target. There is no
# collision-free straight path, but going round it is possible too.
# World frame: origin at the robot base, x forward, z up (REP 103); SI units. Schema: docs/scenarios.md.
name: movable_on_line
description: A movable cylinder (radius 4 cm, 10 cm tall) on the line from home to the target, 0.30 m ahead.
table:
  center: [0.6, 0.0]
  size: [1.2, 0.9]
  height: 0.0
objects:
  - name: box
    kind: movable         # free rigid cylinder, slides when pushed
    x: 0.54
    y: 0.0
    radius: 0.04          # m
    height: 0.10          # m: below the wrist (15 cm above the table), so the probe alone meets it
    mass: 0.4             # kg
    friction: 0.4         # Coulomb coefficient
targets:
  - [0.70, 0.0]
target_tolerance: 0.005
time_limit: 120

# One elastic cylinder (foam or a balloon) on the straight line from home (0.40, 0) to the target.
# A spring-damper holds it to its start (K 300 N/m, D 8 N*s/m): it yields 1 cm per 3 N and comes
# back, so the tool pushes it aside rather than away, or goes round it.
# World frame: origin at the robot base, x forward, z up (REP 103); SI units. Schema: docs/scenarios.md.
name: elastic_on_line
description: An elastic cylinder (radius 4 cm, 10 cm tall, K 300 N/m, D 8 N*s/m) on the line from home to the target.
table:
  center: [0.6, 0.0]
  size: [1.2, 0.9]
  height: 0.0
objects:
  - name: foam
    kind: elastic         # held to its start position by a planar spring-damper
    x: 0.54
    y: 0.0
    radius: 0.04          # m
    height: 0.10          # m: below the wrist (15 cm above the table), so the probe alone meets it
    mass: 0.4             # kg
    friction: 0.1         # Coulomb coefficient: low, foam on a smooth table top
    stiffness: 300        # N/m, K
    damping: 8            # N*s/m, D
targets:
  - [0.70, 0.0]
target_tolerance: 0.005
time_limit: 120

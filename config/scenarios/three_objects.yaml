# Schema example: one object of each kind (movable, elastic, fixed) and two targets. The objects are
# 0.20 m tall, above the flange: the wrist meets them first, and the planner widens their discs by
# the wrist's radius once the skin sees them that high (docs/scenarios.md). World frame: origin at the robot base, x forward,
# z up (REP 103); lengths in m, mass in kg, K in N/m, D in N*s/m, time in s. Schema: docs/scenarios.md.
name: three_objects
description: A movable cylinder, an elastic one and a fixed one between the tool and its targets.
table:
  center: [0.6, 0.0]
  size: [1.2, 0.9]
  height: 0.0
objects:
  - name: c1
    kind: movable         # free rigid cylinder, slides when pushed
    x: 0.55
    y: 0.10
    radius: 0.05          # m (default 0.05)
    height: 0.20          # m (default 0.20)
    mass: 0.5             # kg (default 0.5)
    friction: 0.5         # Coulomb coefficient (default 0.5)
  - name: e1
    kind: elastic         # held to its start position by a planar spring-damper
    x: 0.50
    y: -0.15
    stiffness: 400        # N/m, required for elastic
    damping: 8            # N*s/m, required for elastic
  - name: f1
    kind: fixed           # never moves
    x: 0.65
    y: -0.05
    radius: 0.06
targets:
  - [0.70, 0.20]
  - [0.45, -0.25]
target_tolerance: 0.005
time_limit: 90

# One fixed post on the straight line from home (0.40, 0) to the target: the planner must go round it.
# Unlike fixed_post.yaml (a short check of the skin and of the safety limits head-on), the target is
# 0.14 m behind the post and the time is generous: a path exists round either side of the post.
# World frame: origin at the robot base, x forward, z up (REP 103); SI units. Schema: docs/scenarios.md.
name: fixed_on_line
description: A fixed post (radius 4 cm, 10 cm tall) on the line from home to the target, 0.30 m ahead.
table:
  center: [0.6, 0.0]
  size: [1.2, 0.9]
  height: 0.0
objects:
  - name: post
    kind: fixed           # never moves
    x: 0.54
    y: 0.0
    radius: 0.04          # m
    height: 0.10          # m: below the wrist (15 cm above the table), so the probe alone meets it
targets:
  - [0.70, 0.0]
target_tolerance: 0.005
time_limit: 120

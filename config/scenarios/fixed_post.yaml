# One fixed post between the home pose (0.40, 0) and the target: the tool meets it head-on.
# A check of the skin (proximity falls as the tool nears the post, force on the taxels facing it
# at contact): the planner slows onto the post, probes it, finds it fixed and goes round (in-process
# the target is reached at ~15.5 s).
# World frame: origin at the robot base, x forward, z up (REP 103); SI units. Schema: docs/scenarios.md.
name: fixed_post
description: A fixed post (radius 4 cm, 10 cm tall) on the straight path from home to the target.
table:
  center: [0.6, 0.0]
  size: [1.2, 0.9]
  height: 0.0
objects:
  - name: post
    kind: fixed
    x: 0.52
    y: 0.0
    radius: 0.04
    height: 0.10          # m: below the wrist (15 cm above the table), so the probe alone meets it
targets:
  - [0.62, 0.0]
target_tolerance: 0.005
time_limit: 30

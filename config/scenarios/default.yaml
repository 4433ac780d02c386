# Default scenario: an empty table and three targets visited in order, free-space motion only.
# World frame: origin at the robot base, x forward, z up (REP 103); lengths in m, time in s.
# Schema: docs/scenarios.md. The tool starts at (0.40, 0.0) (config/robot.yaml, home.tool_xy).
name: default
description: Empty table, three targets 0.21-0.28 m apart inside the reach annulus.
table:
  center: [0.6, 0.0]      # m, centre of the table-top rectangle
  size: [1.2, 0.9]        # m, along x, along y
  height: 0.0             # m, table top
objects: []
targets:                  # m, [x, y], visited in this order
  - [0.60, 0.15]
  - [0.60, -0.13]
  - [0.40, -0.05]
target_tolerance: 0.005   # m, radius of each target domain
time_limit: 90            # s

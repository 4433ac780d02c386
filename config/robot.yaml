# The arm and its probe tool, shared by the fake hardware, the controller and the planner.
# World frame: origin at the robot base, x forward, z up (REP 103). SI units.
robot:
  tool:
    length: 0.12          # m, flange (tool0) to tool tip
    radius: 0.02          # m
    mass: 0.2             # kg
  tool_height: 0.03       # m, height of the tool-tip plane above the table top
  reach:                  # m, horizontal distance from the base axis where the tool works pointing down
    min_radius: 0.25
    max_radius: 0.80
  home:
    tool_xy: [0.40, 0.0]  # m, tool tip over the table at start
    tool_yaw: 0.0         # rad
    joint_guess: [0.0, -1.4, 2.2, -2.35, -1.571, -1.6]   # rad, picks the elbow-up IK branch

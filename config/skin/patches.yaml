# TacSuit e-skin patches: the input of tools/generate_skin_layout.py, which writes config/skin/layout.yaml.
# Every vector is in the patch link's URDF frame; lengths in m, forces in N, angles in degrees.
# Surfaces were read off the UR5 collision meshes (example-robot-data); `hull` patches snap onto them.
# Shapes and parameters are documented in tools/generate_skin_layout.py. Taxel ids are 1000·block + k:
# never reuse or renumber a block, the calibration file is keyed by these ids.
defaults:
  proximity_range: 0.10   # m, the planner's energy radius is 0.08 m
  force_range: 20.0       # N
patches:
  - name: forearm         # the tube between the elbow and wrist-1 housings
    block: 1
    link: forearm_link
    shape: hull
    center: [0.0, 0.0, 0.21]
    axis: [0.0, 0.0, 1.0]
    length: 0.24
    rings: 6
    per_ring: 12
  - name: wrist_1         # the wrist-2 motor housing, about wrist_1_link's z axis
    block: 2
    link: wrist_1_link
    shape: hull
    center: [0.0, 0.093, -0.0025]
    axis: [0.0, 0.0, 1.0]
    length: 0.085
    rings: 3
    per_ring: 8
    angle_deg: 90         # centred on +y: the -y face sits against the forearm's wrist-1 housing
    arc_deg: 240
  - name: wrist_2         # the wrist-3 motor housing, about wrist_2_link's y axis
    block: 3
    link: wrist_2_link
    shape: hull
    center: [0.0, -0.005, 0.09465]
    axis: [0.0, 1.0, 0.0]
    length: 0.09
    rings: 3
    per_ring: 8
    angle_deg: 270        # centred on +z (e2 = y × x = -z): the -z face sits against wrist_1_link
    arc_deg: 240
  - name: wrist_3         # the flange housing, about wrist_3_link's y axis
    block: 4
    link: wrist_3_link
    shape: hull
    center: [0.0, 0.0645, 0.0]
    axis: [0.0, 1.0, 0.0]
    length: 0.03
    rings: 2
    per_ring: 12
  - name: tool_side       # the probe's side: it meets the upright objects facing horizontally
    block: 5
    link: tool
    shape: cylinder
    center: [0.0, 0.0, 0.06]
    axis: [0.0, 0.0, 1.0]
    radius: 0.02          # = robot.yaml tool.radius
    length: 0.12          # = robot.yaml tool.length
    rings: 4
    per_ring: 16
  - name: tool_tip        # the probe's end disc, facing the table
    block: 6
    link: tool
    shape: disc
    center: [0.0, 0.0, 0.12]
    axis: [0.0, 0.0, 1.0]
    radius: 0.012
    rings: 1
    per_ring: 6

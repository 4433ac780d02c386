# Calibrated e-skin taxels in the world frame: one frame sensed by the skin controller.
# Published by the driver bridge on /skin/taxels (every taxel of the layout) and /skin/contacts
# (the taxels in contact, CONTACT bit, and those with an object near along a level ray, NEAR bit).
# Per-taxel values are flat arrays in the same taxel order (arrays of nested messages are slow to
# fill in Python); taxel i's position is positions[3i:3i+3].
std_msgs/Header header   # stamp: when the frame was SENSED (device clock mapped to ROS time); frame_id: world

uint8 VALID = 1          # status bit: the reading is usable (in range, no sensor fault)
uint8 NEAR = 2           # status bit: an object within the taxel's proximity range
uint8 CONTACT = 4        # status bit: contact force above the bridge's contact threshold

uint32 sequence          # the device's frame sequence number
bool stale               # true: no frame for longer than the bridge's stale_timeout; these are the last
                         # values sensed (header.stamp says when), flagged invalid, not current readings
uint32[] ids             # taxel ids of the layout (config/skin/layout.yaml)
float32[] positions      # m, world frame, 3 per taxel (x, y, z)
float32[] normals        # unit outward normals, world frame, 3 per taxel
float32[] proximity      # m, distance along the normal to the nearest surface; +inf: nothing within range;
                         # NaN: invalid taxel
float32[] force          # N, contact force on the taxel (>= 0); NaN: invalid taxel
uint8[] status           # VALID | NEAR | CONTACT bits

# The robot's joint state at header.stamp (interpolated from /joint_states) that placed the taxels:
# what a consumer of contacts needs at the sensing instant without a joint-state history of its own.
string[] joint_names
float64[] joint_positions   # rad
float64[] joint_velocities  # rad/s; empty when the joint states had no velocities

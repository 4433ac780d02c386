# Ground truth of the objects on the table, published by the fake hardware.
# Evaluation code only: no node of the method may subscribe to it.
std_msgs/Header header
string[] names
string[] kinds          # fixed | movable | elastic
float64[] x             # m, world frame
float64[] y             # m, world frame
float64[] z             # m, world frame
float64[] yaw           # rad, about world z
float64[] radius        # m
float64[] contact_force # N, largest normal force between robot and object since the previous message

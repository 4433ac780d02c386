# Objects found from the skin's proximity hits, in the table plane (environment understanding node).
# Per-object values are flat arrays in the same order.
std_msgs/Header header   # stamp: the skin reading of the latest update; frame_id: world

uint8 UNKNOWN = 0        # class: not probed yet, or not confidently
uint8 OPERABLE = 1       # class: it moves when pushed (movable or elastic)
uint8 INOPERABLE = 2     # class: fixed

uint32[] ids             # stable track ids
float64[] x              # m, circle centre, world frame
float64[] y              # m
float64[] radius         # m
uint8[] classes          # UNKNOWN | OPERABLE | INOPERABLE
float64[] last_seen      # s, ROS time of the newest proximity hit on it
uint32[] hits            # proximity hits kept for its circle fit

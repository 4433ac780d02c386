# Progress of the reactive planner through the scenario's targets.
std_msgs/Header header
uint32 active_target       # index of the target being approached; equals target_count once all are reached
uint32 target_count
float64[] reached_time     # s of sim time at which each target was reached; NaN while not reached

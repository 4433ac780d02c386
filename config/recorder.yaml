# Parameters of the recorder node (imp_ros/nodes/recorder.py, console script imp_recorder).
# Usage: imp_recorder --ros-args --params-file config/recorder.yaml -p output:=bags/<run>
recorder:
  ros__parameters:
    # output (string): bag folder to create (rosbag2, MCAP). Required, per run, so it is
    # not set here: the node refuses to start when it is empty or the folder exists.
    # Receive timestamps come from the node clock: the bringup sets use_sim_time: true.

    # Steady-clock period of the checkpoints [s], range 0.1..5.0: the most a SIGKILL loses.
    checkpoint_period: 1.0
    # Also record /rosout and /parameter_events.
    include_rosout: false

# The default node set of a run on the fake hardware. Each node: its Python module and parameter files
# (relative to the repository root). The bringup adds the run's own overrides (scenario, mode, bag path).
# Scheduling (optional): realtime_priority (SCHED_FIFO 1..99) for the hardware-to-planner loop, so
# that a busy recorder cannot delay it; nice (-20..19) for best-effort nodes. Where the OS refuses a
# real-time priority the bringup says so and the node runs with normal scheduling. joint_states
# (default true): whether the node subscribes to /joint_states, which the fake hardware waits for.
# lockstep_realtime_priority: the node's priority with --fast instead.
# Real-time priorities, highest first, by rate: the fake hardware (it stands in for the arm: starved,
# its 1 kHz steps overrun), the controller (500 Hz: starved, the arm runs on stale torques), the
# planner (100 Hz), the driver bridge (200 Hz, but a tick waits for the frame of its own instant: the
# bridge must come before the planner's other work, not before the loop's).
# Start order is list order: the recorder first (it subscribes to each topic as it appears), the fake
# hardware last and with start_when_ready: once every node before it has logged "ready" (it is
# constructed and spinning), so the clock starts when nobody is still importing and building models.
nodes:
  - name: recorder
    module: imp_ros.nodes.recorder
    params: [config/recorder.yaml]
    nice: 5
    lockstep_realtime_priority: 12  # lock-step: the loop answers as fast as it can and would starve it (the bag, not
                                    # the run, would miss messages)
  - name: controller
    module: imp_ros.nodes.controller
    params: [config/controller.yaml]
    realtime_priority: 38
  - name: planner
    module: imp_ros.nodes.planner
    params: [config/planner.yaml]
    realtime_priority: 35
  - name: driver_bridge
    module: imp_ros.nodes.driver_bridge
    params: [config/driver_bridge.yaml]
    realtime_priority: 36
  - name: understanding
    module: imp_ros.nodes.understanding
    params: [config/understanding.yaml]
    nice: 10
    lockstep_realtime_priority: 11  # lock-step: the planner waits for its outputs; this keeps the wait short (a run's
                                    # result does not depend on it: imp_ros/core/lockstep.py)
    joint_states: false           # it takes each reading's joint state from the driver bridge
  - name: fake_hardware
    module: imp_ros.nodes.fake_hardware
    params: [config/fake_hardware.yaml]
    realtime_priority: 40
    start_when_ready: true

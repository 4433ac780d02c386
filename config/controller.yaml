# Low-level controller: parameters of the node `controller`. SI units.
controller:
  ros__parameters:
    use_sim_time: false         # runs on the joint states' stamps (robot time, sim or real): no /clock needed
    mode: impedance             # impedance (τ = Jᵀ F* + compensation) | admittance (q̇* from Δv)
    table_height: 0.0           # m, the tool works tool_height (config/robot.yaml) above it
    max_force: 30.0             # N, bound on the planner's F*
    watchdog_timeout: 0.05      # s, hold when no fresh planner command
    hold_frequency: 30.0        # rad/s, impedance height/tilt hold
    posture_frequency: 4.0      # rad/s, impedance null-space posture
    hold_stop_frequency: 60.0   # rad/s, impedance joint hold when the watchdog holds
    hold_rate: 20.0             # 1/s, admittance height/tilt hold
    posture_rate: 2.0           # 1/s, admittance null-space posture
    pinv_damping: 0.01          # m, damped pseudo-inverse λ
    max_tool_speed: 0.25        # m/s, admittance planar speed bound
    lockstep: false             # wait for the planner at each of its ticks (set with fake_hardware realtime: false)
    planner_period: 0.01        # s
    lockstep_timeout: 0.5       # s wall
    realtime_factor: 1.0        # robot s per wall s of the joint states (1 on a robot; the fake hardware's, for the latency)
    react_on_command: true      # real time: a fresh planner command runs the cycle at once on the latest state
    react_max_state_age: 0.003  # s wall, ... if that state came at most this long ago

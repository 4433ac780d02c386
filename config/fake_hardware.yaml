# Fake hardware (PyBullet): parameters of the node `fake_hardware`. SI units.
fake_hardware:
  ros__parameters:
    scenario: default           # file, or name under config/scenarios
    physics_rate: 1000.0        # Hz
    state_rate: 500.0           # Hz, /joint_states and /clock; divides physics_rate
    realtime: true              # pace to the wall clock; false: lock-step, as fast as the graph goes
    realtime_factor: 1.0        # real time: sim s per wall s, 0.05..1 (the bringup's --realtime-factor sets it here
                                # and on the controller)
    lockstep_timeout: 0.5       # s wall, re-publish the state if no command answers it
    lockstep_speed_limit: 0.0   # lock-step: at most this × real time (0: none; correctness does not need it, see docs/BENCHMARKS.md)
    command_timeout: 0.05       # s sim, brakes engage without a fresh command
    clock_rate: 100.0           # Hz, /clock (divides state_rate)
    ground_truth_rate: 100.0    # Hz, /ground_truth/objects
    gui: false
    wait_for_subscribers: 0     # hold time at 0 until /joint_states has this many subscribers (the bringup sets it)
    wait_for_recorder: ""       # hold time at 0 until this node subscribes to every published topic (the bringup sets it)
    # Simulated TacSuit skin (imp_ros/sim/skin.py): frames of docs/tacsuit_protocol.md over UDP
    skin: true
    skin_rate: 200.0            # Hz, divides physics_rate
    skin_host: 127.0.0.1        # the driver bridge's address
    skin_port: 47000            # the driver bridge's udp_port
    skin_layout: ""             # empty: config/skin/layout.yaml
    skin_calibration: ""        # the device's true gains/offsets; empty: config/skin/calibration.yaml
    skin_proximity_noise: 0.0005  # m, standard deviation
    skin_force_noise: 0.01      # N, standard deviation
    skin_clock_offset: 1000.0   # s, device clock at sim time 0
    skin_clock_drift: 20.0      # ppm, device clock rate error
    skin_seed: 0

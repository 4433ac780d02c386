# Fake hardware (PyBullet): parameters of the node `fake_hardware`. SI units.
fake_hardware:
  ros__parameters:
    scenario: default           # file, or name under config/scenarios
    physics_rate: 1000.0        # Hz
    state_rate: 500.0           # Hz, /joint_states and /clock; divides physics_rate
    realtime: true              # pace to the wall clock; false: lock-step, as fast as the graph goes
    lockstep_timeout: 0.5       # s wall, re-publish the state if no command answers it
    command_timeout: 0.05       # s sim, brakes engage without a fresh command
    ground_truth_rate: 100.0    # Hz, /ground_truth/objects
    gui: false

# Reactive planner: parameters of the node `planner`. SI units.
planner:
  ros__parameters:
    use_sim_time: false         # runs on the joint states' stamps (robot time, sim or real): no /clock needed
    scenario: default           # file, or name under config/scenarios
    rate: 100.0                 # Hz
    energy_radius: 0.08         # m, r_p of the local energy domain ε
    attraction_gain: 100.0      # N/m, k_g
    viscous_gain: 200.0         # N·s/m, k_d  (cruise speed k_g r_p / k_d = 0.04 m/s)
    max_force: 30.0             # N
    virtual_mass: 4.0           # kg, m_a for Δv = F* T / m_a
    status_rate: 10.0           # Hz, /planner/status

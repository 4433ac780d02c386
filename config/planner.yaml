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
    mode: impedance             # the controller's: impedance → F* on /planner/force, admittance → Δv on
                                # /planner/delta_v; only that one is published (the bringup sets both)
    status_rate: 10.0           # Hz, /planner/status and /planner/planned_pose (x* of every tick: /planner/intent)
    # Contact fields and intents (paper III-B, III-C; imp_ros/core/planning/). SI units.
    safe_speed: 0.001           # m/s, V_safe onto an unknown object
    approach_deceleration: 0.05 # m/s², slowing towards an unknown object
    creep_gap: 0.003            # m, the last stretch at the creep (the outline's uncertainty)
    max_damping: 250.0          # N·s/m, D_max of the viscous fields (stability at 100 Hz)
    touch_force: 0.35           # N, least push at the creep, so that the skin sees the touch
    clearance: 0.02             # m, kept from inoperable objects (their circles are known to ~1 cm)
    repulsion_gain: 300.0       # N/m, k_0
    push_force: 15.0            # N, most push on an operable object; pressed this hard, it is gone round
    push_speed: 0.02            # m/s, pushing faster is damped
    contact_force: 0.2          # N, least skin force that is a contact
    release_time: 0.5           # s, a probe ends when the contact has been lost this long
    push_stall_time: 3.0        # s, a push that gains less than 5 mm in this long is blocked: gone round
    push_ramp_delay: 1.0        # s, a push that gains less than 5 mm in this long is raised ...
    push_ramp_rate: 3.0         # N/s, ... by this much per second, up to push_force
    wedge_time: 1.0             # s, an approach that keeps the tool within 2 mm this long with a contact ...
    wedge_rate: 0.3             # N/s, ... raises the unknown objects' touch_force by this much per second ...
    wedge_touch_force: 1.0      # N, ... up to this
    squeeze_force: 3.0          # N, a blocked elastic object is gone round pressed with about this much
    reaction_hold: 0.05         # s, the contact's measured reaction is held at its peak this long (the
                                # skin's force dips for a frame as the contact moves between taxels)
    wrist_radius: 0.04          # m, the wrist's housings about the probe's axis: an object the skin sees rise
                                # above the flange (robot.yaml) is gone round on its disc widened by 2 cm
    probe_mean_force: 4.0       # N, F₀ (F₀ + F₁ = F_safe)
    probe_force_amplitude: 3.0  # N, F₁ < F₀
    probe_frequency: 0.5        # Hz
    probe_damping: 60.0         # N·s/m
    probe_lateral_stiffness: 300.0  # N/m
    probe_ramp: 1.0             # s
    probe_max_time: 8.0         # s, still unknown after this: inoperable
    probe_max_speed: 0.03       # m/s along its line; above it the probe is damped with max_damping
    assign_distance: 0.02       # m
    contact_timeout: 0.05       # s
    frame_period: 0.005         # s, skin frames are sensed every 1 / skin_rate (0: no skin; the bringup sets it);
                                # real time with a skin, the planner ticks on the frames, not on /joint_states
    # Lock-step (the bringup's --fast sets lockstep and the two periods; imp_ros/core/lockstep.py)
    lockstep: false             # each tick waits for the skin contacts and understanding outputs its sim time calls for
    lockstep_understanding_period: 0.1  # s, 1 / the understanding's publish_rate (0: no understanding node)
    lockstep_understanding_lag: 0.01    # s, a tick on state t takes the understanding's output of the period of t - lag
    lockstep_timeout: 0.3       # s wall, then the tick goes on without what is missing (below the controller's; --fast sets 8 s)

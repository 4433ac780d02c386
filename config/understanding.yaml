# Environment understanding: parameters of the node `understanding`. SI units.
understanding:
  ros__parameters:
    use_sim_time: false         # runs on the readings' and joint states' stamps (robot time)
    table_height: 0.0           # m, table top (the bringup sets the scenario's)
    layout: ""                  # skin layout file; empty: config/skin/layout.yaml
    assign_distance: 0.02       # m, a contact this close to an object's outline is on it
    forgetting: 1.0             # λ of the recursive least squares (1: no forgetting)
    confidence_threshold: 0.8   # σ an object's model needs before it is classified
    publish_rate: 10.0          # Hz, /understanding/objects, /contact_models, /markers
    object_period: 0.05         # s of surface points the tracker takes at a time (in its own thread)
    lockstep: false             # lock-step (the bringup's --fast): one thread, published on the readings' stamps
    lockstep_subscribers: 0     # lock-step: the first output waits (<= 5 s) for this many matched subscribers (--fast counts them)

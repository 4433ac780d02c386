# TacSuit driver bridge: parameters of the node `driver_bridge`. SI units.
driver_bridge:
  ros__parameters:
    use_sim_time: true          # arrivals on the ROS clock, like the joint-state stamps (sim time in the graph)
    transport: udp              # udp | serial
    udp_host: 127.0.0.1         # udp: address to bind (0.0.0.0: every interface)
    udp_port: 47000             # udp: port to bind (the fake hardware's skin_port); the skin controller sends one frame per datagram to it
    serial_device: /dev/ttyUSB0 # serial: device path
    serial_baudrate: 921600     # serial: baud, 8N1
    layout: ""                  # skin layout file, "" = config/skin/layout.yaml
    calibration: ""             # calibration file, "" = config/skin/calibration.yaml (must match the layout)
    stale_timeout: 0.1          # s of steady time without a reading: taxels published stale
    contact_force_threshold: 0.1  # N, CONTACT bit above it (10 σ of the simulated force noise)
    transport_latency: 0.0002   # s, least sensing-to-arrival delay; serial: add the wire time,
                                # 10 bits/byte x (22 + 5 N) bytes / baud (11.9 ms for 215 taxels at 921600)
    max_extrapolation: 0.005    # s, longest hold of the newest joint state past its stamp
    max_clock_age: 0.004        # s, sim time only: frames arriving when the newest joint state is older
                                # are stamped but not used for the clock alignment
    tare_window: 0.5            # s of recent frames the ~/tare service averages
    lockstep_frame_period: 0.0  # s, lock-step with the fake hardware (the bringup's --fast: 1 / skin_rate):
                                # frame s is stamped at its sensing instant (s + 1) x this; 0: off
    lockstep_timeout: 0.3       # s wall, a lock-step frame waits this long for the joint state at its instant (--fast: 2 s)
    lockstep_taxel_subscribers: 0    # lock-step: the first frame waits (<= 5 s) for this many matched /skin/taxels subscribers
    lockstep_contact_subscribers: 0  # ... and /skin/contacts ones (the bringup's --fast counts them)

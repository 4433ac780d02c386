"""The history depth of the graph's streaming publishers: what a subscriber that fell behind can still get.

A reliable publisher keeps its last ``depth`` messages to resend to a subscriber that has not
acknowledged them; older ones are gone for it. The recorder runs below the real-time nodes
(``bringup/graph.yaml``) and on two full cores is starved now and then for a few hundred
milliseconds: at the default depth of 10 (20 ms of joint states) a real-time run's bag had a 0.55 s
hole in every 500 Hz and 200 Hz topic, and a recorder stopped for 1.5 s lost 0.76 s of joint states
(``test_graph_safety``; none now). At a depth of 1000 (2 s of joint states), a recorder 4.5 s
behind in a loaded real-time run lost 554 ms of them. ``STREAM_DEPTH`` covers 10 s of joint states
and more of everything slower, at a few MB of memory per publisher (a node's whole RSS is
130–200 MB); the subscribers that keep up never use it.
"""

STREAM_DEPTH = 5000  # messages kept per streaming publisher (10 s of /joint_states at 500 Hz)

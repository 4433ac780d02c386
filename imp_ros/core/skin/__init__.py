"""TacSuit e-skin: taxel layout, wire protocol codec, calibration and time alignment (no rclpy)."""

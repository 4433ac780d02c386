"""Device links of real hardware (no rclpy): byte transports of the TacSuit skin controller."""

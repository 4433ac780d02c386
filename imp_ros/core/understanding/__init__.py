"""Environment understanding (paper III-A, III-B), no rclpy: objects from proximity, contact pairs, contact-model estimation, classification."""

"""Thin rclpy nodes, one per pipeline stage. Model code lives in :mod:`ego2hands_ros.core`."""

"""Guidance API (ROS-free) and the guidance participant node."""

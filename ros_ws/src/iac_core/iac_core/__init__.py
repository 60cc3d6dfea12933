"""iac_core: the ROS-free physics of the in-air-capturing simulation.

All quantities are SI; identifiers carry their frame and unit (``r_ecef_m``, ``v_ned_mps``).
No module here does I/O beyond reading the package's own data files, and none imports rclpy.
"""
__version__ = '0.1.0'

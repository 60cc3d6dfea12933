"""Vehicle participants of the in-air-capturing simulation (README.md: parameters and topics).

ROS-free step logic in :mod:`iac_runtime.participants.vehicle`; the rclpy participant in
:mod:`iac_vehicle_nodes.vehicle_node`;
one executable per vehicle type (``lv_node``, ``ac_node``, ``cd_node``, ``prescribed_node``) and the distance sensor.
"""

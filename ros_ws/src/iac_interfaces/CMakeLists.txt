cmake_minimum_required(VERSION 3.8)
project(iac_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/VehicleState.msg"
  "msg/VehicleCommand.msg"
  "msg/EnvRequest.msg"
  "msg/EnvSample.msg"
  "msg/CableState.msg"
  "msg/InterfaceForce.msg"
  "msg/StepTick.msg"
  "msg/StepAck.msg"
  "msg/Register.msg"
  "msg/RegisterAck.msg"
  "msg/RunStatus.msg"
  "msg/RelativeDistance.msg"
  "srv/GetEnvironment.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

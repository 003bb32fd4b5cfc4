# Generated from the stack's message descriptions: do not edit.
cmake_minimum_required(VERSION 3.8)
project(pushstack_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/RobotState.msg"
  "msg/TwistCommand.msg"
  "msg/ActionCommand.msg"
  "msg/ActionStatus.msg"
  "msg/ObjectPoses.msg"
  "msg/LinkDiagnostics.msg"
  "msg/ProtectiveStop.msg"
  "msg/ActionParams.msg"
  DEPENDENCIES geometry_msgs std_msgs
)

ament_package()

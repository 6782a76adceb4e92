cmake_minimum_required(VERSION 3.8)
project(swarm_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/SwarmState.msg"
  "msg/FormationGoal.msg"
  "msg/RadioPacket.msg"
  "msg/AgentEstimate.msg"
  "msg/RadioStats.msg"
  "msg/SimCommand.msg"
  "msg/RadioConfig.msg"
  "msg/TargetMeasurements.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

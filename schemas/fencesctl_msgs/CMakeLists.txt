cmake_minimum_required(VERSION 3.8)
project(fencesctl_msgs)

# The message definitions fencesctl writes into MCAP files and reads from logs. Build this
# package with colcon in a ROS 2 workspace and `ros2 topic echo` / `ros2 bag` know the types.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Fences.msg"
  "msg/GroundTruth.msg"
  "msg/MultiEchoRange.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

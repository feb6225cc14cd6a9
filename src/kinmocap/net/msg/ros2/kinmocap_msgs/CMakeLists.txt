# A ROS 2 package (ament) of kinmocap's DDS messages; not part of kinmocap's own build. Copy this folder into a
# ROS 2 workspace's src/ and `colcon build` (docs/live.md "ROS 2"). Kept field for field equal to
# ../../kinmocap_msgs.idl (tests/net/ros2_msgs_test.sh checks).
cmake_minimum_required(VERSION 3.8)
project(kinmocap_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME}
  msg/Joint.msg msg/Body.msg msg/BodyFrame.msg msg/ImuSample.msg msg/ImuBatch.msg msg/NodeDevice.msg
  msg/NodeState.msg msg/DeviceHealth.msg msg/NodeHealth.msg msg/Clock.msg msg/ChainDevice.msg msg/Control.msg
  msg/FusedJoint.msg msg/FusedBody.msg msg/FusedFrame.msg)
ament_package()

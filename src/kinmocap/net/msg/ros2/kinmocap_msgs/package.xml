<?xml version="1.0"?>
<package format="3">
  <name>kinmocap_msgs</name>
  <version>1.0.0</version>
  <description>The DDS messages of kinmocap's capture nodes and fusion server (src/kinmocap/net/msg/kinmocap_msgs.idl), as ROS 2 messages: a ROS 2 node on rmw_cyclonedds_cpp subscribes to /kinmocap/RIG/fused with kinmocap_msgs/msg/FusedFrame.</description>
  <maintainer email="kinmocap@example.invalid">kinmocap</maintainer>
  <license>MIT</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>

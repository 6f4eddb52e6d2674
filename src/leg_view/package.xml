<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>leg_view</name>
  <version>0.1.0</version>
  <description>Live view of the leg buffer node set: leg_foxglove (a Foxglove WebSocket server with the
    contract topics, the robot model and TF), leg_state_publisher (robot_description and TF), and the
    leg_echo / leg_hz topic tools.</description>
  <maintainer email="maintainers@leg-buffer.invalid">Leg buffer maintainers</maintainer>
  <license file="LICENSE">Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>leg_common</exec_depend>
  <exec_depend>leg_sim_bridge</exec_depend>
  <exec_depend>leg_drop_trials</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- Optional: with tf2_msgs (a full Jazzy install) leg_state_publisher also publishes /tf. -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- foxglove-sdk and rosbags are pip pins (requirements.txt): no rosdep keys exist for them. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>leg_buffer_control</test_depend>
  <test_depend>python3-numpy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>leg_buffer_stack</name>
  <version>0.1.0</version>
  <description>The landing-buffer loop as one real-time process: force_sensor_driver, buffer_controller and
    (on the robot) can_motor_driver composed, each sample handled in its own callback without a DDS hop,
    with SCHED_FIFO, mlockall, CPU affinity and garbage-collector control as options.</description>
  <maintainer email="maintainers@leg-buffer.invalid">Leg buffer maintainers</maintainer>
  <license file="LICENSE">Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>leg_common</exec_depend>
  <exec_depend>force_sensor_driver</exec_depend>
  <exec_depend>leg_buffer_control</exec_depend>
  <exec_depend>can_motor_driver</exec_depend>
  <!-- sim_bridge:=true / trial_recorder:=true (simulation only) compose these: -->
  <exec_depend>leg_sim_bridge</exec_depend>
  <exec_depend>leg_drop_trials</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

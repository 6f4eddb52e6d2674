<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>can_motor_driver</name>
  <version>0.1.0</version>
  <description>CAN motor driver for the leg (MIT mini-cheetah protocol: T-Motor AK, CubeMars, Damiao; ODrive
    CANSimple): velocity/effort commands in, /joint_states out, with a watchdog, and a motor emulator for
    tests and bench bring-up without hardware.</description>
  <maintainer email="maintainers@leg-buffer.invalid">Leg buffer maintainers</maintainer>
  <license file="LICENSE">Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>leg_common</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-msgpack</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

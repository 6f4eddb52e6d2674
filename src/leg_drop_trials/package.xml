<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>leg_drop_trials</name>
  <version>0.1.0</version>
  <description>Drop trials of the leg buffer node set: the trial_recorder node (rosbag2/MCAP), the drop_trial
    main job, trial_report (analysis and the paper's figures), the in-process fast path and launch files.</description>
  <maintainer email="maintainers@leg-buffer.invalid">Leg buffer maintainers</maintainer>
  <license file="LICENSE">Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>leg_common</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>leg_sim_bridge</exec_depend>
  <exec_depend>force_sensor_driver</exec_depend>
  <exec_depend>leg_buffer_control</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>can_motor_driver</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- dask and distributed (scenario sweeps on a cluster) have no rosdep key: pip pins. -->
  <!-- rosbags (writer/reader) and mcap-ros2-support (recovery, independent reader; pulls mcap) are
       rosdep pip keys; requirements.txt pins their versions. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>python3-psutil</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

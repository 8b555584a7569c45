<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>adp_tracker</name>
  <version>0.1.0</version>
  <description>
    Robust path tracking for Ackermann-steering agricultural robots with an online-learning
    critic (adaptive dynamic programming, H-infinity / HJI): kinematic simulator with wheel
    slip, vineyard reference, critic controller and baselines, MCAP recorder and offline
    bag analysis.
  </description>
  <maintainer email="dev@adp-tracker.invalid">adp_tracker developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS packages imported by adp_tracker/, sim_node/ and launch/ (checked by
       test/test_package_xml.py) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- optional at runtime (imported where available; not on PyPI), part of any ROS install -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>ackermann_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Python libraries (rosdep keys) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- pip only (no rosdep key; pinned in requirements.txt): the bag writer/reader and the
       offline analysis need rosbags and mcap; distributed sweeps (batch executor dask://)
       need dask; the mpc controller needs OSQP -
         pip install rosbags==0.11.9 mcap==1.6.0 dask==2026.8.0 osqp==1.1.3 -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

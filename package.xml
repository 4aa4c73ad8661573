<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_ros</name>
  <version>0.1.0</version>
  <description>
    Planar wheeled snake robot simulated from the multibody dynamics of a snake-like
    robotic system with lateral static-kinetic Coulomb friction: serpenoid gait,
    simulator, ground-adaptive gait and a parameter sweep of the point of separation.
  </description>
  <maintainer email="snake_ros@example.com">snake_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- The standard simulation services and /tf: the simulator runs without them (it says so
       in one warning). interfaces/ builds both where no prefix has them. -->
  <exec_depend>simulation_interfaces</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <!-- launch/snake.launch.py (ros2 launch) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- the ROS engine of snake-adapt reserves a ROS domain through it (else ROS_DOMAIN_ID) -->
  <exec_depend>domain_coordinator</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- Optional: bag recovery (python -m snake_ros.nodes.bag recover) reads the MCAP file with it -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <!-- Optional: the Dask modes of snake-study (a local cluster, a scheduler) -->
  <exec_depend>python3-distributed</exec_depend>

  <!-- Optional: building interfaces/ (simulation_interfaces, tf2_msgs) needs the rosidl chain
       (ament_cmake, rosidl_default_generators); requirements-test.txt installs it. -->
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-yourdfpy-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

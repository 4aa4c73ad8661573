<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>simulation_interfaces</name>
  <version>1.5.1</version>
  <description>
    The part of the standard simulation interfaces (ros-simulation/simulation_interfaces,
    Jazzy release 1.5.1) that snake_ros implements, built in the workspace when the real
    package is not installed. The definitions are verbatim copies of that release, so the
    type hashes (RIHS01) are the released ones.
  </description>
  <maintainer email="snake_ros@example.com">snake_ros maintainers</maintainer>
  <license>Apache License 2.0</license>
  <author email="adam.dabrowski@robotec.ai">Adam Dabrowski</author>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>
  <depend>action_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>

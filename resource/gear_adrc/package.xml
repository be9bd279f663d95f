<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gear_adrc</name>
  <version>0.1.0</version>
  <description>Active disturbance rejection control of the gear pair: Han's fal function, the
    extended state observer, the active compensation law and the controller node.
    Built and installed by the gear_sim setup.py (one source tree, two ROS package names).</description>
  <maintainer email="maintainers@gear-adrc.invalid">gear_adrc maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>gear_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

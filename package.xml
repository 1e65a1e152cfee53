<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>visual_cartpole</name>
  <version>0.1.0</version>
  <description>
    A ROS 2 node graph reproducing "How Are Learned Perception-Based Controllers Impacted by the
    Limits of Robust Control?" (Xu et al., L4DC 2021): a PyBullet cartpole seen by a head-on
    camera, perception of the fixation depth, and swappable controllers.
  </description>
  <maintainer email="dev@example.com">visual_cartpole developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS packages the nodes import or load at run time -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rmw_fastrtps_cpp</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <!-- Python libraries, by rosdep key: every key below is in ros/rosdistro's rosdep/base.yaml or
       rosdep/python.yaml (checked against rosdistro 8468e88, 2026-08-22). The rosdep key of
       python-control is spelled without the 3. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-pybullet-pip</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python-control-pip</exec_depend>
  <exec_depend>python3-gymnasium-pip</exec_depend>
  <!-- No rosdep key exists for slycot, osqp, mcap, mcap-ros2-support or foxglove-sdk (the Python
       libraries; mcap_vendor and foxglove_bridge are other, C++ packages). They come from pip:
       pip install -r requirements.txt, which pins the whole set. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>compactor_ros</name>
  <version>0.1.0</version>
  <description>Driver's-seat ride comfort of a vibratory soil compactor: 1-D/2-D/3-D plant, passive, NSS and
    Fuzzy-PID semi-active seats, ISO 2631-1 evaluation, rclpy nodes on simulated time, MCAP bags.</description>
  <maintainer email="dev@compactor-ros.invalid">compactor_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every run, launch and test dependency by its rosdep key; setup.py has the same set for pip
       (test/graph/test_install.py checks both against the imports). ROS packages: jazzy/distribution.yaml
       of rosdistro; python3-*: rosdistro's rosdep/python.yaml; the python3-*-pip keys that rosdistro lacks
       are defined in rosdep.yaml beside this file (README, "Install": add it as a rosdep source). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>  <!-- the managed nodes' services, the lifecycle manager -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-setuptools</exec_depend>  <!-- numba.pycc: python -m compactor_ros._native build -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-zstandard-pip</exec_depend>
  <exec_depend>python3-lz4-pip</exec_depend>
  <!-- dask[distributed] is optional: only the dask option uses it (a scheduler you run; without it that
       option is refused in one line). pip install .[dask], or the python3-dask-pip key (test_depend). -->

  <!-- launch/compactor.launch.py and `ros2 launch` -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>ros2launch</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-mcap-pip</test_depend>
  <test_depend>python3-scikit-fuzzy-pip</test_depend>
  <test_depend>python3-networkx</test_depend>  <!-- skfuzzy.control imports it undeclared -->
  <test_depend>python3-pil</test_depend>
  <test_depend>python3-dask-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

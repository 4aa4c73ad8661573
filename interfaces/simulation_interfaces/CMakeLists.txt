# The messages, services and action of simulation_interfaces 1.5.1 (Jazzy) that snake_ros uses;
# the .msg/.srv/.action files are verbatim copies of that release.
cmake_minimum_required(VERSION 3.16)
project(simulation_interfaces)

include("${CMAKE_CURRENT_LIST_DIR}/../cmake/wheel_python_includes.cmake")

find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/EntityState.msg"
  "msg/Result.msg"
  "msg/SimulationState.msg"
  "msg/SimulatorFeatures.msg"
  "srv/GetEntityState.srv"
  "srv/GetSimulationState.srv"
  "srv/GetSimulatorFeatures.srv"
  "srv/ResetSimulation.srv"
  "srv/SetEntityState.srv"
  "srv/SetSimulationState.srv"
  "srv/StepSimulation.srv"
  "action/SimulateSteps.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)

ament_package()

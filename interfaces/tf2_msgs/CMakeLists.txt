# TFMessage of tf2_msgs 0.36.4 (Jazzy); msg/TFMessage.msg is a verbatim copy of that release.
cmake_minimum_required(VERSION 3.5)
project(tf2_msgs)

include("${CMAKE_CURRENT_LIST_DIR}/../cmake/wheel_python_includes.cmake")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_package()

# The ROS 2 wheels from PyPI export CMake targets (<pkg>::<pkg>__rosidl_generator_py) whose
# INTERFACE_INCLUDE_DIRECTORIES name the wheel build machine's Python and numpy headers
# (/opt/python/cp311-cp311/include/python3.11 and .../site-packages/numpy/_core/include).
# CMake refuses an imported target with a missing include directory. This file, included
# before the first find_package, defers a pass over every imported target of the project to the
# end of its top-level CMakeLists.txt (after all find_package calls, before generation) and
# replaces such a missing directory with this interpreter's Python or numpy include
# directory; a missing directory that is neither is dropped. Nothing outside the build tree is
# written, and a target whose directories all exist is left as it is (a ROS from apt).
cmake_minimum_required(VERSION 3.21)

function(snake_ros_fix_wheel_python_includes)
  get_property(targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  set(python_include "")
  set(numpy_include "")
  foreach(target IN LISTS targets)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT dirs)
      continue()
    endif()
    set(fixed "")
    set(changed FALSE)
    foreach(dir IN LISTS dirs)
      if(dir MATCHES "^\\$<" OR EXISTS "${dir}")
        list(APPEND fixed "${dir}")
        continue()
      endif()
      set(changed TRUE)
      if(NOT python_include)
        find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
        set(python_include "${Python3_INCLUDE_DIRS}")
        set(numpy_include "${Python3_NumPy_INCLUDE_DIRS}")
      endif()
      if(dir MATCHES "numpy/(_core|core)/include$")
        list(APPEND fixed "${numpy_include}")
      elseif(dir MATCHES "/include/python3\\.[0-9]+$")
        list(APPEND fixed "${python_include}")
      endif()
    endforeach()
    if(changed)
      list(REMOVE_DUPLICATES fixed)
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${fixed}")
      message(STATUS "wheel include directories of ${target} -> ${fixed}")
    endif()
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL snake_ros_fix_wheel_python_includes)

# hiergame_msgs: the rosidl interface package of DESIGN.md 11.
#
# Builds from the ROS 2 Jazzy PyPI wheels (DESIGN.md 3: AMENT_PREFIX_PATH=$VIRTUAL_ENV, then
# `colcon build`) as well as on a real Jazzy install. The wheels' exported
# *__rosidl_generator_pyExport.cmake files carry the wheel builder's include paths
# (/opt/python/cp311-cp311/...); they are reset below to this machine's Python and NumPy
# headers, here and not by editing the venv.
cmake_minimum_required(VERSION 3.16)
project(hiergame_msgs)

find_package(ament_cmake REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

# Wheel defect 2: replace the foreign include directories of every imported Python
# generator target (std_msgs::std_msgs__rosidl_generator_py, builtin_interfaces::..., ...).
get_property(_hiergame_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _hiergame_imported)
  if(_target MATCHES "__rosidl_generator_py$")
    set_target_properties(${_target} PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

# Only the C type supports rclpy needs (the Makefile's wheel build turns this on: it halves the
# build time). Off by default, so a real Jazzy install also gets the C++ type supports that C++
# tools such as `ros2 bag` load.
option(HIERGAME_MSGS_PYTHON_ONLY "generate only the type supports rclpy uses" OFF)
if(HIERGAME_MSGS_PYTHON_ONLY)
  list(FILTER AMENT_EXTENSIONS_rosidl_generate_idl_interfaces EXCLUDE
    REGEX "^rosidl_(generator_cpp|typesupport_(fastrtps_|introspection_)?cpp):")
endif()

# Every .msg file of msg/, sorted so the generated code does not depend on the file system.
file(GLOB _hiergame_msg_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}"
  CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg")
list(SORT _hiergame_msg_files)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_hiergame_msg_files}
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

cmake_minimum_required(VERSION 3.16)
project(imp_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# Every .msg file in msg/ (new ones are picked up at the next configure).
file(GLOB _imp_msg_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}"
  CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg")
list(SORT _imp_msg_files)
if(NOT _imp_msg_files)
  message(FATAL_ERROR "imp_msgs: no .msg file in ${CMAKE_CURRENT_SOURCE_DIR}/msg")
endif()

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_imp_msg_files}
  DEPENDENCIES std_msgs
)

# The ROS wheels' exported CMake targets carry the include paths of the machine
# they were built on (/opt/python/cp311-cp311/...). Point them at this
# interpreter's Python and NumPy headers.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
get_directory_property(_imp_imported_targets IMPORTED_TARGETS)
foreach(_tgt IN LISTS _imp_imported_targets)
  get_target_property(_dirs ${_tgt} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs OR NOT _dirs MATCHES "/opt/python/cp311-cp311/")
    continue()
  endif()
  list(TRANSFORM _dirs REPLACE
    "^/opt/python/cp311-cp311/lib/python3\\.11/site-packages/numpy/.*$"
    "${Python3_NumPy_INCLUDE_DIRS}")
  list(TRANSFORM _dirs REPLACE
    "^/opt/python/cp311-cp311/include/.*$"
    "${Python3_INCLUDE_DIRS}")
  list(REMOVE_DUPLICATES _dirs)
  set_target_properties(${_tgt} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_dirs}")
  message(STATUS "imp_msgs: fixed include dirs of ${_tgt}")
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()

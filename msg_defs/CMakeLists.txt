cmake_minimum_required(VERSION 3.16)
project(ego2hands_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# Pip-installed ROS wheels export CMake targets (<pkg>::<pkg>__rosidl_generator_py) that still name
# their build container's Python and numpy include directories. When E2H_PYTHON_INCLUDE_DIRS is given
# (setup.py does), re-point those imported targets at the real directories; a normal ROS install never
# sets it and is left untouched.
if(DEFINED E2H_PYTHON_INCLUDE_DIRS)
  get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _imported)
    if(_target MATCHES "__rosidl_generator_py$")
      get_target_property(_incs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
      if(_incs AND "${_incs}" MATCHES "/opt/python/")
        set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${E2H_PYTHON_INCLUDE_DIRS}")
      endif()
    endif()
  endforeach()
endif()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/HandDetection.msg"
  "msg/HandSegmentation.msg"
  "msg/HandKeypoints2D.msg"
  "msg/HandPoses2D.msg"
  "msg/HandKeypoints3D.msg"
  "msg/HandPoses3DCanonical.msg"
  "msg/HandTrack.msg"
  "msg/HandTracks.msg"
  DEPENDENCIES std_msgs sensor_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

# ROS 2 wire types: idl/ros2/ros2_msgs.idl -> Fast DDS (fastddsgen) and Cyclone DDS (idlc)
# code, each in its own folder (both tools write ros2_msgs.h), by the functions of
# cmake/frame_idl.cmake, as idl/CMakeLists.txt does for frame.idl.
#
# fastddsgen (2.3) refuses a member whose name equals a type of the same module but for its
# case (IDL's rule: PoseStamped_'s member pose_ against geometry_msgs' type Pose_), which the
# ROS 2 definitions have; idlc accepts them. Member names do not travel in plain CDR, so
# fastddsgen gets a copy in which the members pose_, twist_ and transform_ are named pose_m_,
# twist_m_ and transform_m_ (transport/ros2/fastdds_node.cpp uses those accessors). The type
# names, which are what ROS 2 matches, are unchanged.
set(FRAME_ROS2_IDL ${CMAKE_CURRENT_SOURCE_DIR}/ros2_msgs.idl)
set(FRAME_ROS2_FASTDDS_DIR ${CMAKE_BINARY_DIR}/idl/ros2/fastdds)
set(FRAME_ROS2_CYCLONE_DIR ${CMAKE_BINARY_DIR}/idl/ros2/cyclone)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${FRAME_ROS2_IDL})

if(FASTDDSGEN_EXECUTABLE)
  file(READ ${FRAME_ROS2_IDL} _idl)
  string(REGEX REPLACE " (pose|twist|transform)_;" " \\1_m_;" _idl "${_idl}")
  set(_fastdds_idl ${CMAKE_BINARY_DIR}/idl/ros2/fastddsgen_input/ros2_msgs.idl)
  file(WRITE ${_fastdds_idl} "${_idl}")
  frame_fastdds_idl_library(frame_ros2_idl_fastdds ${_fastdds_idl} ${FRAME_ROS2_FASTDDS_DIR} DEPENDS ${FRAME_ROS2_IDL})
endif()

if(CYCLONE_IDLC_EXECUTABLE)
  frame_cyclone_idl_library(frame_ros2_idl_cyclone ${FRAME_ROS2_IDL} ${FRAME_ROS2_CYCLONE_DIR})
endif()

# Wire types: idl/frame.idl -> Fast DDS (fastddsgen) and Cyclone DDS (idlc) code, generated at
# build time into separate folders (both tools write frame.h).
find_program(FASTDDSGEN_EXECUTABLE fastddsgen)
find_program(CYCLONE_IDLC_EXECUTABLE idlc)
include(${PROJECT_SOURCE_DIR}/cmake/frame_idl.cmake)

set(FRAME_IDL ${CMAKE_CURRENT_SOURCE_DIR}/frame.idl)
set(FRAME_IDL_FASTDDS_DIR ${CMAKE_BINARY_DIR}/idl/fastdds)
set(FRAME_IDL_CYCLONE_DIR ${CMAKE_BINARY_DIR}/idl/cyclone)

if(FASTDDSGEN_EXECUTABLE)
  # -typeobject: the writers announce XTypes type information, as Cyclone's do, and the
  # participants' type lookup servers answer with the TypeObjects (transport/README.md).
  frame_fastdds_idl_library(frame_idl_fastdds ${FRAME_IDL} ${FRAME_IDL_FASTDDS_DIR} TYPEOBJECT)
else()
  message(WARNING "fastddsgen not found: the Fast DDS transport backend is not built")
endif()

if(CYCLONE_IDLC_EXECUTABLE)
  frame_cyclone_idl_library(frame_idl_cyclone ${FRAME_IDL} ${FRAME_IDL_CYCLONE_DIR})
else()
  message(WARNING "idlc not found: the Cyclone DDS transport backend is not built")
endif()

# ROS 2 wire types (idl/ros2/ros2_msgs.idl)
add_subdirectory(ros2)

# Wire types: idl/frame.idl -> Fast DDS (fastddsgen) and Cyclone DDS (idlc) code, generated at
# build time into separate folders (both tools write frame.h).
find_program(FASTDDSGEN_EXECUTABLE fastddsgen)
find_program(CYCLONE_IDLC_EXECUTABLE idlc)

set(FRAME_IDL ${CMAKE_CURRENT_SOURCE_DIR}/frame.idl)
set(FRAME_IDL_FASTDDS_DIR ${CMAKE_BINARY_DIR}/idl/fastdds)
set(FRAME_IDL_CYCLONE_DIR ${CMAKE_BINARY_DIR}/idl/cyclone)

if(FASTDDSGEN_EXECUTABLE)
  set(_fastdds_out
    ${FRAME_IDL_FASTDDS_DIR}/frame.h
    ${FRAME_IDL_FASTDDS_DIR}/frame.cxx
    ${FRAME_IDL_FASTDDS_DIR}/framePubSubTypes.h
    ${FRAME_IDL_FASTDDS_DIR}/framePubSubTypes.cxx
    ${FRAME_IDL_FASTDDS_DIR}/frameTypeObject.h
    ${FRAME_IDL_FASTDDS_DIR}/frameTypeObject.cxx)
  # -typeobject: the writers announce XTypes type information, as Cyclone's do, and the
  # participants' type lookup servers answer with the TypeObjects (transport/README.md).
  add_custom_command(
    OUTPUT ${_fastdds_out}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${FRAME_IDL_FASTDDS_DIR}
    COMMAND ${FASTDDSGEN_EXECUTABLE} -replace -typeobject -d ${FRAME_IDL_FASTDDS_DIR} ${FRAME_IDL}
    DEPENDS ${FRAME_IDL}
    COMMENT "fastddsgen: frame.idl -> ${FRAME_IDL_FASTDDS_DIR}"
    VERBATIM)
  add_library(frame_idl_fastdds STATIC
    ${FRAME_IDL_FASTDDS_DIR}/frame.cxx
    ${FRAME_IDL_FASTDDS_DIR}/framePubSubTypes.cxx
    ${FRAME_IDL_FASTDDS_DIR}/frameTypeObject.cxx)
  target_include_directories(frame_idl_fastdds SYSTEM PUBLIC ${FRAME_IDL_FASTDDS_DIR})
  target_link_libraries(frame_idl_fastdds PUBLIC fastrtps fastcdr)
else()
  message(WARNING "fastddsgen not found: the Fast DDS transport backend is not built")
endif()

if(CYCLONE_IDLC_EXECUTABLE)
  add_custom_command(
    OUTPUT ${FRAME_IDL_CYCLONE_DIR}/frame.h ${FRAME_IDL_CYCLONE_DIR}/frame.c
    COMMAND ${CMAKE_COMMAND} -E make_directory ${FRAME_IDL_CYCLONE_DIR}
    COMMAND ${CYCLONE_IDLC_EXECUTABLE} -o ${FRAME_IDL_CYCLONE_DIR} ${FRAME_IDL}
    DEPENDS ${FRAME_IDL}
    COMMENT "idlc: frame.idl -> ${FRAME_IDL_CYCLONE_DIR}"
    VERBATIM)
  add_library(frame_idl_cyclone STATIC ${FRAME_IDL_CYCLONE_DIR}/frame.c)
  target_include_directories(frame_idl_cyclone SYSTEM PUBLIC ${FRAME_IDL_CYCLONE_DIR})
  target_link_libraries(frame_idl_cyclone PUBLIC CycloneDDS::ddsc)
else()
  message(WARNING "idlc not found: the Cyclone DDS transport backend is not built")
endif()

# ROS 2 wire types (idl/ros2/ros2_msgs.idl)
add_subdirectory(ros2)

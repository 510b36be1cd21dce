# frame_transport: the Transport seam (transport.hpp), wire validation (validate.hpp), the
# submap codec and three backends.
# Each DDS backend is its own object library so that it sees only its own generated
# frame.h (Fast DDS: build/idl/fastdds, Cyclone: build/idl/cyclone).
add_library(frame_transport STATIC
  transport.cpp
  submap_codec.cpp
  descriptor_wire.cpp
  validate.cpp
  net_util.cpp
  security.cpp
  inproc/inproc_transport.cpp)
target_include_directories(frame_transport PUBLIC ${PROJECT_SOURCE_DIR})
# spdlog: the delivery thread logs the handler faults and drops it absorbs (dispatcher.hpp).
# frame_core: the descriptor quantiser (core/descriptor/quantize.hpp) packs q and w for the wire.
target_link_libraries(frame_transport PUBLIC frame_core Eigen3::Eigen Threads::Threads spdlog::spdlog PRIVATE PkgConfig::ZSTD)
target_compile_options(frame_transport PRIVATE ${FRAME_WARNINGS})

if(TARGET frame_idl_fastdds AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fastdds/fastdds_transport.cpp)
  # fastdds_participant.cpp: the participant settings the ROS 2 node (ros2/) shares.
  add_library(frame_transport_fastdds OBJECT fastdds/fastdds_transport.cpp fastdds_participant.cpp)
  target_include_directories(frame_transport_fastdds PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(frame_transport_fastdds PRIVATE frame_idl_fastdds Eigen3::Eigen spdlog::spdlog)
  target_compile_options(frame_transport_fastdds PRIVATE ${FRAME_WARNINGS})
  target_sources(frame_transport PRIVATE $<TARGET_OBJECTS:frame_transport_fastdds>)
  target_link_libraries(frame_transport PRIVATE frame_idl_fastdds)
  target_compile_definitions(frame_transport PRIVATE FRAME_HAVE_FASTDDS=1)
endif()

if(TARGET frame_idl_cyclone AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/cyclone/cyclone_transport.cpp)
  add_library(frame_transport_cyclone OBJECT cyclone/cyclone_transport.cpp)
  target_include_directories(frame_transport_cyclone PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(frame_transport_cyclone PRIVATE frame_idl_cyclone Eigen3::Eigen spdlog::spdlog)
  target_compile_options(frame_transport_cyclone PRIVATE ${FRAME_WARNINGS})
  target_sources(frame_transport PRIVATE $<TARGET_OBJECTS:frame_transport_cyclone>)
  target_link_libraries(frame_transport PRIVATE frame_idl_cyclone)
  target_compile_definitions(frame_transport PRIVATE FRAME_HAVE_CYCLONEDDS=1)
endif()

# ROS 2 without ROS (transport/ros2)
add_subdirectory(ros2)

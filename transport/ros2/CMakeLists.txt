# frame_ros2: a ROS 2 system on DDS without ROS. The pure part (PointCloud2 decoding,
# pairing, keyframe choice) and one Node a vendor, each vendor's an object library that sees
# only its own generated ros2_msgs.h.
add_library(frame_ros2 STATIC pointcloud2.cpp keyframes.cpp node.cpp)
target_include_directories(frame_ros2 PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(frame_ros2 PUBLIC Eigen3::Eigen frame_transport)
target_compile_options(frame_ros2 PRIVATE ${FRAME_WARNINGS})

if(TARGET frame_ros2_idl_fastdds)
  add_library(frame_ros2_fastdds OBJECT fastdds_node.cpp)
  target_include_directories(frame_ros2_fastdds PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(frame_ros2_fastdds PRIVATE frame_ros2_idl_fastdds Eigen3::Eigen)
  target_compile_options(frame_ros2_fastdds PRIVATE ${FRAME_WARNINGS})
  target_sources(frame_ros2 PRIVATE $<TARGET_OBJECTS:frame_ros2_fastdds>)
  target_link_libraries(frame_ros2 PRIVATE frame_ros2_idl_fastdds)
  target_compile_definitions(frame_ros2 PRIVATE FRAME_ROS2_HAVE_FASTDDS=1)
endif()

if(TARGET frame_ros2_idl_cyclone AND TARGET frame_transport_cyclone)
  add_library(frame_ros2_cyclone OBJECT cyclone_node.cpp)
  target_include_directories(frame_ros2_cyclone PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(frame_ros2_cyclone PRIVATE frame_ros2_idl_cyclone Eigen3::Eigen)
  target_compile_options(frame_ros2_cyclone PRIVATE ${FRAME_WARNINGS})
  target_sources(frame_ros2 PRIVATE $<TARGET_OBJECTS:frame_ros2_cyclone>)
  target_link_libraries(frame_ros2 PRIVATE frame_ros2_idl_cyclone)
  target_compile_definitions(frame_ros2 PRIVATE FRAME_ROS2_HAVE_CYCLONEDDS=1)
endif()

# The merge engine: no DDS, no threads of its own (OpenMP inside a call only).
# One object library a stage, so that the layout is the data flow:
# scan -> descriptor -> index -> candidates -> submap -> registration -> verify -> pipeline.
set(FRAME_CORE_STAGES common io scan descriptor index candidates submap registration verify pipeline)

add_library(frame_core_deps INTERFACE)
target_include_directories(frame_core_deps INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(frame_core_deps INTERFACE Eigen3::Eigen OpenMP::OpenMP_CXX nanoflann::nanoflann spdlog::spdlog yaml-cpp)

set(_objs)
foreach(stage ${FRAME_CORE_STAGES})
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*.cpp)
  list(FILTER _src EXCLUDE REGEX "pcl_[a-z_]*\\.cpp$")
  if(_src)
    add_library(frame_${stage} OBJECT ${_src})
    target_link_libraries(frame_${stage} PUBLIC frame_core_deps)
    target_compile_options(frame_${stage} PRIVATE ${FRAME_WARNINGS})
    list(APPEND _objs $<TARGET_OBJECTS:frame_${stage}>)
  endif()
endforeach()

# PCL's headers are heavy: only core/io/pcl_io.cpp sees them.
add_library(frame_pcl_io OBJECT io/pcl_io.cpp)
target_link_libraries(frame_pcl_io PUBLIC frame_core_deps)
target_include_directories(frame_pcl_io SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
list(APPEND _objs $<TARGET_OBJECTS:frame_pcl_io>)

add_library(frame_core STATIC ${_objs})
target_link_libraries(frame_core PUBLIC frame_core_deps PRIVATE ${PCL_IO_LIBRARIES} ${PCL_COMMON_LIBRARIES})

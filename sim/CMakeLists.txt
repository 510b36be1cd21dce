# frame simulate: procedural tunnel worlds, robots and LiDARs with exact ground truth.
add_library(frame_sim STATIC world.cpp lidar.cpp paths.cpp simulate.cpp output.cpp simulate_cli.cpp)
target_link_libraries(frame_sim PUBLIC frame_core CLI11::CLI11 PRIVATE yaml-cpp)
target_compile_options(frame_sim PRIVATE ${FRAME_WARNINGS})

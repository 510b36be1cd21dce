# frame simulate: procedural tunnel worlds, robots and LiDARs with exact ground truth.
add_library(frame_sim STATIC simulate_cli_stub.cpp)
target_link_libraries(frame_sim PUBLIC frame_core CLI11::CLI11)

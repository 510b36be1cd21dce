# `frame` (the CLI) and `framed` (the daemon).
add_executable(frame frame_cli.cpp commands.cpp cmd_merge.cpp cmd_swarm.cpp)
target_link_libraries(frame PRIVATE frame_core CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
foreach(lib frame_sim frame_config frame_transport frame_daemon_lib)
  if(TARGET ${lib})
    target_link_libraries(frame PRIVATE ${lib})
  endif()
endforeach()
target_compile_options(frame PRIVATE ${FRAME_WARNINGS})

# frame_daemon_lib: the daemon (Daemon, peers, sphere client, replay, swarm view, PNG),
# `framed` (the service) and `frame` (the CLI).
add_library(frame_daemon_lib STATIC
  daemon.cpp peers.cpp identity.cpp sphere_queue.cpp sphere_server.cpp state_store.cpp submap_client.cpp replay.cpp swarm_view.cpp
  topdown_png.cpp transform_json.cpp ros2_bridge.cpp preflight.cpp decision_json.cpp)
target_link_libraries(frame_daemon_lib PUBLIC frame_core frame_config frame_transport frame_ros2
  spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads PRIVATE PNG::PNG)
target_compile_options(frame_daemon_lib PRIVATE ${FRAME_WARNINGS})

add_executable(frame frame_cli.cpp commands.cpp cmd_merge.cpp cmd_swarm.cpp cmd_echo.cpp cmd_security.cpp)
target_link_libraries(frame PRIVATE frame_core CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
foreach(lib frame_sim frame_config frame_transport frame_daemon_lib)
  if(TARGET ${lib})
    target_link_libraries(frame PRIVATE ${lib})
  endif()
endforeach()
target_compile_options(frame PRIVATE ${FRAME_WARNINGS})

add_executable(framed framed_main.cpp)
target_link_libraries(framed PRIVATE frame_daemon_lib CLI11::CLI11 PkgConfig::SYSTEMD)
target_compile_options(framed PRIVATE ${FRAME_WARNINGS})


# framed is a system daemon started by systemd (framed(8)): sbin, as systemd/framed@.service
# says; frame is the user's command: bin.
include(GNUInstallDirs)
install(TARGETS framed RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
install(TARGETS frame RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

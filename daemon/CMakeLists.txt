# frame_daemon_lib: the daemon (Daemon, peers, sphere client, replay, swarm view, PNG),
# `framed` (the service) and `frame` (the CLI).
add_library(frame_daemon_lib STATIC
  daemon.cpp peers.cpp identity.cpp silent_participants.cpp sphere_queue.cpp sphere_server.cpp state_store.cpp submap_client.cpp replay.cpp swarm_view.cpp
  topdown_png.cpp transform_json.cpp ros2_bridge.cpp preflight.cpp decision_json.cpp)
target_link_libraries(frame_daemon_lib PUBLIC frame_core frame_config frame_transport frame_ros2
  spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads PRIVATE PNG::PNG)
target_compile_options(frame_daemon_lib PRIVATE ${FRAME_WARNINGS})

include(GNUInstallDirs)
# frame-net's directory relative to frame's, installed: frame finds it from /proc/self/exe
# (daemon/network_program.hpp), wherever the package's prefix is.
file(RELATIVE_PATH FRAME_NET_FROM_BINDIR ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_LIBEXECDIR}/frame)

# frame: the commands that run offline (merge, describe, simulate, security) and forwarders
# of the swarm commands to frame-net. It links no DDS vendor: frame_transport's codec and
# the daemon library's JSON and sphere helpers without make_transport() need none, and
# --as-needed drops the libraries nothing references (the cli_merge test checks readelf).
add_executable(frame frame_cli.cpp commands.cpp network_program.cpp cmd_merge.cpp cmd_security.cpp)
target_link_libraries(frame PRIVATE frame_core CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
# frame-net: the swarm commands (peers, results, export, echo), over DDS.
add_executable(frame-net frame_net_main.cpp commands.cpp network_program.cpp cmd_swarm.cpp cmd_echo.cpp)
target_link_libraries(frame-net PRIVATE frame_core CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
foreach(lib frame_sim frame_config frame_transport frame_daemon_lib)
  if(TARGET ${lib})
    target_link_libraries(frame PRIVATE ${lib})
    target_link_libraries(frame-net PRIVATE ${lib})
  endif()
endforeach()
foreach(prog frame frame-net)
  target_compile_options(${prog} PRIVATE ${FRAME_WARNINGS})
  target_compile_definitions(${prog} PRIVATE FRAME_NET_FROM_BINDIR="${FRAME_NET_FROM_BINDIR}")
endforeach()
# Whatever runs frame (the tests, frame(1)'s generation from every subcommand's --help) runs
# frame-net through it.
add_dependencies(frame frame-net)

add_executable(framed framed_main.cpp)
target_link_libraries(framed PRIVATE frame_daemon_lib CLI11::CLI11 PkgConfig::SYSTEMD)
target_compile_options(framed PRIVATE ${FRAME_WARNINGS})


# framed is a system daemon started by systemd (framed(8)): sbin, as systemd/framed@.service
# says; frame is the user's command: bin; frame-net is run by frame only: libexec/frame.
install(TARGETS framed RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
install(TARGETS frame RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS frame-net RUNTIME DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/frame)

# Each tests/test_*.cpp is one GoogleTest executable. Tests that use ../shared/data skip
# with a clear message when it is absent (FRAME_DATA_DIR).
find_package(GTest REQUIRED)
include(GoogleTest)

set(FRAME_TEST_LIBS frame_core GTest::gtest GTest::gtest_main Threads::Threads)
foreach(lib frame_sim frame_config frame_transport frame_daemon_lib)
  if(TARGET ${lib})
    list(APPEND FRAME_TEST_LIBS ${lib})
  endif()
endforeach()

file(GLOB FRAME_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${FRAME_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} test_util.hpp)
  target_link_libraries(${name} PRIVATE ${FRAME_TEST_LIBS})
  target_compile_options(${name} PRIVATE ${FRAME_WARNINGS})
  target_compile_definitions(${name} PRIVATE
    FRAME_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
    FRAME_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    FRAME_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endforeach()

# test_registration_kitti compares against PCL's GICP: only it sees PCL's registration headers.
if(TARGET test_registration_kitti)
  target_include_directories(test_registration_kitti SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_libraries(test_registration_kitti PRIVATE ${PCL_REGISTRATION_LIBRARIES}
    ${PCL_KDTREE_LIBRARIES} ${PCL_SEARCH_LIBRARIES} ${PCL_COMMON_LIBRARIES})
  # GCC 12 warns on Eigen's SSE loads inlined into PCL's Umeyama: third-party code.
  target_compile_options(test_registration_kitti PRIVATE -Wno-array-bounds)
endif()

# test_fastdds_payload reads payloads written by the fastddsgen-generated types.
if(TARGET test_fastdds_payload)
  if(TARGET frame_idl_fastdds)
    target_link_libraries(test_fastdds_payload PRIVATE frame_idl_fastdds)
  else()
    set_target_properties(test_fastdds_payload PROPERTIES EXCLUDE_FROM_ALL TRUE)
  endif()
endif()

# Multi-process and script tests register themselves here (swarm, systemd unit, CLI).
file(GLOB FRAME_SCRIPT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${FRAME_SCRIPT_TESTS})
  include(${f})
endforeach()

# files, exit codes, fuzzing
# fuzz_short: each libFuzzer target of the FRAME_FUZZ=ON tree for its share of 30 s, from
# the seed corpus alone (scripts/test.sh builds that tree before ctest). It fails, naming
# what is missing, when the targets were not built, and when a target ran nothing.
set(FRAME_FUZZ_BUILD_DIR "${PROJECT_SOURCE_DIR}/build-fuzz" CACHE PATH
  "The FRAME_FUZZ=ON build tree (clang) whose targets the fuzz_short test runs")
add_test(NAME fuzz_short COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh --no-build --fresh --total 30
  --build-dir ${FRAME_FUZZ_BUILD_DIR})
set_tests_properties(fuzz_short PROPERTIES TIMEOUT 180 LABELS fuzz)

# install and package: cmake --install, cpack -G DEB, dpkg -x, systemd-analyze verify --root
# with the man page, the extracted binaries (tests/install_package.sh).
add_test(NAME install_package
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_package.sh ${PROJECT_BINARY_DIR} ${PROJECT_VERSION})
set_tests_properties(install_package PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
# framed under the unit's sandbox, through systemd-run to a private user manager in its own
# namespaces (tests/systemd_sandbox.sh; skipped where no user manager can run).
add_test(NAME systemd_sandbox
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/systemd_sandbox.sh ${PROJECT_SOURCE_DIR}/systemd/framed@.service
          $<TARGET_FILE:framed> ${PROJECT_SOURCE_DIR}/config/defaults.yaml)
set_tests_properties(systemd_sandbox PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)


# mixed vendors and faults
# test_mixed_vendors (picked up by the test_*.cpp glob above) starts framed daemons and
# tests/transport_peer processes of both vendors.
if(TARGET test_mixed_vendors)
  if(TARGET framed)
    add_dependencies(test_mixed_vendors framed)
  endif()
  # The passive Cyclone listener uses Cyclone's generated C types directly.
  if(TARGET frame_idl_cyclone)
    target_link_libraries(test_mixed_vendors PRIVATE frame_idl_cyclone)
  endif()
  if(TARGET transport_peer AND TARGET frame_idl_cyclone)
    add_dependencies(test_mixed_vendors transport_peer)
    target_compile_definitions(test_mixed_vendors PRIVATE FRAME_TRANSPORT_PEER="$<TARGET_FILE:transport_peer>")
  endif()
endif()
# The fault suite (issue #9 part 8): loss, kill -9 and six mixed daemons in network
# namespaces it creates; skipped (77) with the reason when the machine does not allow them
# (not root, no `ip netns add`, no nft). Serial: its timings are part of its report.
if(TARGET framed AND TARGET frame)
  add_test(NAME fault_suite COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fault/fault_suite.sh
           ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/fault_report.txt)
  set_tests_properties(fault_suite PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 1800 RUN_SERIAL TRUE
                       LABELS fault)
endif()

# wire validation: tests/test_wire_validate.cpp (built by the glob above) checks
# transport/validate.hpp, the reassembler and SubmapClient (frame_daemon_lib) and the
# delivery threads of all three backends.
if(TARGET test_wire_validate)
  target_link_libraries(test_wire_validate PRIVATE frame_transport frame_daemon_lib)
endif()

# restart without loss: kill -9 at random points of ingest, merge and persist of two real
# framed processes on loopback Cyclone DDS; after each restart the state files parse and
# nothing persisted is lost, and the run ends with the results of a run without kills.
# RUN_SERIAL: it times kills against the daemons' phases, which a loaded CPU stretches.
if(TARGET frame AND TARGET framed AND TARGET frame_idl_cyclone)
  add_test(NAME restart_kill9
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/restart_kill9.sh $<TARGET_FILE:frame> $<TARGET_FILE:framed> cyclonedds)
  set_tests_properties(restart_kill9 PROPERTIES TIMEOUT 400 RUN_SERIAL TRUE)
endif()

# DDS security: tests/test_security.cpp runs `frame security` and starts
# tests/security_peer.cpp for the other participants (one a process, as robots are).
if(TARGET test_security AND TARGET frame_idl_fastdds AND TARGET frame AND TARGET frame_sim)
  add_executable(security_peer ${CMAKE_CURRENT_SOURCE_DIR}/security_peer.cpp)
  target_link_libraries(security_peer PRIVATE frame_daemon_lib frame_sim frame_config frame_transport
    frame_idl_fastdds Threads::Threads)
  target_compile_options(security_peer PRIVATE ${FRAME_WARNINGS})
  add_dependencies(test_security security_peer frame)
  target_compile_definitions(test_security PRIVATE FRAME_SECURITY_PEER="$<TARGET_FILE:security_peer>")
endif()

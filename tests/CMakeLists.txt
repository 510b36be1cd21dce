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

# Multi-process and script tests register themselves here (swarm, systemd unit, CLI).
file(GLOB FRAME_SCRIPT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${FRAME_SCRIPT_TESTS})
  include(${f})
endforeach()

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

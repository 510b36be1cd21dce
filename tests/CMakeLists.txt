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

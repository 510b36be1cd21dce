cmake_minimum_required(VERSION 3.22)
# C as well as C++: PCL's CMake config probes the C compiler.
project(frame VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(FRAME_BUILD_TESTS "Build the tests" ON)
option(FRAME_BUILD_BENCH "Build the benchmarks" ON)
option(FRAME_NATIVE "Optimise for this CPU (-march=native)" OFF)

set(FRAME_WARNINGS -Wall -Wextra -Wpedantic -Wno-unused-parameter)
if(FRAME_NATIVE)
  add_compile_options(-march=native)
endif()

# Fuzzing: a separate build tree (scripts/fuzz.sh: ./build-fuzz, CC=clang CXX=clang++)
# configured with FRAME_FUZZ=ON builds only the libFuzzer targets of tests/fuzz and the
# sources they parse with, instrumented; nothing else (no tests, bench, DDS or PCL).
option(FRAME_FUZZ "Build only the libFuzzer targets (clang; see scripts/fuzz.sh)" OFF)
if(FRAME_FUZZ)
  add_subdirectory(tests/fuzz)
  return()
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(nanoflann REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
# zstd: the entropy coder of sphere replies (transport/submap_codec.hpp).
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
find_package(PNG REQUIRED)
# PCL: point-cloud I/O (core/io/pcl_io.cpp) and the baseline GICP (bench/). Nowhere else.
find_package(PCL 1.13 REQUIRED COMPONENTS common io registration kdtree search)
find_package(fastrtps REQUIRED)
find_package(fastcdr REQUIRED)
find_package(CycloneDDS REQUIRED)

# Version string shown by --version and sent in the status heartbeat.
add_compile_definitions(FRAME_VERSION="${PROJECT_VERSION}")

add_subdirectory(core)
add_subdirectory(sim)
add_subdirectory(config)
add_subdirectory(idl)
add_subdirectory(transport)
add_subdirectory(daemon)

if(FRAME_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FRAME_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# ---- install and package -----------------------------------------------------------------
# `cmake --install build --prefix P`: framed (sbin), frame (bin), the unit
# (lib/systemd/system), defaults and examples (share/frame), SCHEMA.md (share/doc/frame),
# framed(8) and frame(1). `cpack -G DEB` in build: the Debian package of the same files.
include(GNUInstallDirs)
add_subdirectory(man)
add_subdirectory(systemd)

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME frame)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "FRAME: merges the 3D LiDAR maps of a robot swarm (framed daemon, frame CLI)")
set(CPACK_PACKAGE_CONTACT "FRAME maintainers <frame@localhost>")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
# cpack installs with CMAKE_INSTALL_PREFIX /usr and DESTDIR its staging directory, so the unit
# rewritten at install time (systemd/CMakeLists.txt) names /usr/sbin/framed.
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# Depends: from the shared libraries framed and frame link (dpkg-shlibdeps, dpkg-dev).
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# No maintainer scripts: the unit runs with DynamicUser=yes and StateDirectory=, so systemd
# creates the user and /var/lib/frame/NAME when an instance starts; installing creates
# nothing. (No automatic daemon-reload or enable either: the operator enables an instance
# for a config, see README "Install on a robot".)
include(CPack)

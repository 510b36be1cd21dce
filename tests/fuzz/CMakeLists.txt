# libFuzzer targets (FRAME_FUZZ=ON, clang only; scripts/fuzz.sh builds ./build-fuzz and runs
# them). Each target links only the sources it exercises, compiled with
# -fsanitize=fuzzer-no-link,address,undefined; a UBSan finding aborts like a crash.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "FRAME_FUZZ needs clang (libFuzzer): configure with CC=clang CXX=clang++ (scripts/fuzz.sh does)")
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)
add_compile_definitions(FRAME_VERSION="${PROJECT_VERSION}")

set(FRAME_FUZZ_SANITIZE -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer -g)
set(FRAME_FUZZ_ROOT ${PROJECT_SOURCE_DIR})

# fuzz_lib(NAME SOURCES...): an instrumented static library of project sources.
function(fuzz_lib name)
  add_library(${name} STATIC ${ARGN})
  target_include_directories(${name} PUBLIC ${FRAME_FUZZ_ROOT})
  target_compile_options(${name} PRIVATE ${FRAME_FUZZ_SANITIZE} ${FRAME_WARNINGS})
  target_link_libraries(${name} PUBLIC Eigen3::Eigen yaml-cpp Threads::Threads)
endfunction()

# fuzz_target(NAME LIBS...): tests/fuzz/NAME.cpp, linked with libFuzzer's main.
function(fuzz_target name)
  add_executable(${name} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp)
  target_compile_options(${name} PRIVATE ${FRAME_FUZZ_SANITIZE} ${FRAME_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  set_property(GLOBAL APPEND PROPERTY FRAME_FUZZ_TARGETS ${name})
endfunction()

# The sequence readers, from memory (core/io/point_file.hpp, core/io/text_readers.hpp).
fuzz_lib(frame_fuzz_io ${FRAME_FUZZ_ROOT}/core/io/point_file.cpp ${FRAME_FUZZ_ROOT}/core/io/text_readers.cpp)
fuzz_target(fuzz_poses frame_fuzz_io)
fuzz_target(fuzz_scan_bin frame_fuzz_io)
fuzz_target(fuzz_pcd frame_fuzz_io)
fuzz_target(fuzz_ply frame_fuzz_io)
fuzz_target(fuzz_sensor_yaml frame_fuzz_io)

# The robot config parser (frame::parse_config).
fuzz_lib(frame_fuzz_config ${FRAME_FUZZ_ROOT}/config/config.cpp)
fuzz_target(fuzz_config frame_fuzz_config)

# Wire messages and the submap reassembler (tests/fuzz/fuzz_wire.cpp, another owner): the
# transport sources that decode and validate what comes from the network.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_wire.cpp)
  set(_wire)
  foreach(src submap_codec.cpp validate.cpp descriptor_wire.cpp)
    if(EXISTS ${FRAME_FUZZ_ROOT}/transport/${src})
      list(APPEND _wire ${FRAME_FUZZ_ROOT}/transport/${src})
    endif()
  endforeach()
  # The descriptor quantiser the wire decoders unpack q and w with.
  list(APPEND _wire ${FRAME_FUZZ_ROOT}/core/descriptor/quantize.cpp)
  fuzz_lib(frame_fuzz_transport ${_wire})
  # The dispatcher (transport/dispatcher.hpp) logs the faults it absorbs.
  find_package(spdlog REQUIRED)
  target_link_libraries(frame_fuzz_transport PUBLIC spdlog::spdlog)
  # The codec's entropy coder (transport/submap_codec.hpp); libzstd itself is not instrumented.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
  target_link_libraries(frame_fuzz_transport PUBLIC PkgConfig::ZSTD)
  fuzz_target(fuzz_wire frame_fuzz_transport)
endif()

# Fast DDS's CDR decoders of the wire types (tests/fuzz/fuzz_cdr.cpp): the fastddsgen code
# of idl/frame.idl, instrumented, against Debian's libfastrtps/libfastcdr.
find_program(FASTDDSGEN_EXECUTABLE fastddsgen)
find_package(fastrtps QUIET)
find_package(fastcdr QUIET)
if(FASTDDSGEN_EXECUTABLE AND fastrtps_FOUND AND fastcdr_FOUND AND TARGET frame_fuzz_transport)
  set(_gen ${CMAKE_BINARY_DIR}/idl/fastdds)
  add_custom_command(
    OUTPUT ${_gen}/frame.h ${_gen}/frame.cxx ${_gen}/framePubSubTypes.h ${_gen}/framePubSubTypes.cxx
    COMMAND ${CMAKE_COMMAND} -E make_directory ${_gen}
    COMMAND ${FASTDDSGEN_EXECUTABLE} -replace -d ${_gen} ${FRAME_FUZZ_ROOT}/idl/frame.idl
    DEPENDS ${FRAME_FUZZ_ROOT}/idl/frame.idl
    COMMENT "fastddsgen: frame.idl -> ${_gen}"
    VERBATIM)
  fuzz_lib(frame_fuzz_cdr ${_gen}/frame.cxx ${_gen}/framePubSubTypes.cxx)
  # The generated code is third-party style: no project warnings on it.
  target_compile_options(frame_fuzz_cdr PRIVATE -w)
  target_include_directories(frame_fuzz_cdr SYSTEM PUBLIC ${_gen})
  target_link_libraries(frame_fuzz_cdr PUBLIC fastrtps fastcdr frame_fuzz_transport)
  fuzz_target(fuzz_cdr frame_fuzz_cdr)
endif()

# Cyclone DDS's CDR decoders of the wire types (tests/fuzz/fuzz_cyclone_cdr.cpp): the idlc
# code of idl/frame.idl against Debian's libddsc.
find_program(CYCLONE_IDLC_EXECUTABLE idlc)
find_package(CycloneDDS QUIET)
if(CYCLONE_IDLC_EXECUTABLE AND CycloneDDS_FOUND)
  set(_cgen ${CMAKE_BINARY_DIR}/idl/cyclone)
  add_custom_command(
    OUTPUT ${_cgen}/frame.h ${_cgen}/frame.c
    COMMAND ${CMAKE_COMMAND} -E make_directory ${_cgen}
    COMMAND ${CYCLONE_IDLC_EXECUTABLE} -o ${_cgen} ${FRAME_FUZZ_ROOT}/idl/frame.idl
    DEPENDS ${FRAME_FUZZ_ROOT}/idl/frame.idl
    COMMENT "idlc: frame.idl -> ${_cgen}"
    VERBATIM)
  add_library(frame_fuzz_cyclone_idl STATIC ${_cgen}/frame.c)
  target_compile_options(frame_fuzz_cyclone_idl PRIVATE ${FRAME_FUZZ_SANITIZE} -w)
  target_include_directories(frame_fuzz_cyclone_idl SYSTEM PUBLIC ${_cgen})
  target_link_libraries(frame_fuzz_cyclone_idl PUBLIC CycloneDDS::ddsc)
  fuzz_target(fuzz_cyclone_cdr frame_fuzz_cyclone_idl)
endif()

# `cmake --build build-fuzz` builds exactly these; scripts/fuzz.sh runs what is listed here.
get_property(_targets GLOBAL PROPERTY FRAME_FUZZ_TARGETS)
string(REPLACE ";" "\n" _list "${_targets}")
file(WRITE ${CMAKE_BINARY_DIR}/fuzz_targets.txt "${_list}\n")

# Google Benchmark binaries: baseline and candidate in the same run, figures as ratios.
find_package(benchmark REQUIRED)
set(FRAME_BENCH_LIBS frame_core benchmark::benchmark Threads::Threads)
foreach(lib frame_sim frame_config frame_transport frame_daemon_lib)
  if(TARGET ${lib})
    list(APPEND FRAME_BENCH_LIBS ${lib})
  endif()
endforeach()
file(GLOB FRAME_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${FRAME_BENCHES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ${FRAME_BENCH_LIBS})
  target_compile_definitions(${name} PRIVATE
    FRAME_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data" FRAME_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
# The PCL baseline: only bench_gicp and bench_reference (an independent second opinion on
# balm's reference poses) see PCL's registration headers.
foreach(name bench_gicp bench_reference)
  if(TARGET ${name})
    target_include_directories(${name} SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
    target_link_libraries(${name} PRIVATE ${PCL_REGISTRATION_LIBRARIES} ${PCL_KDTREE_LIBRARIES}
      ${PCL_SEARCH_LIBRARIES} ${PCL_COMMON_LIBRARIES})
  endif()
endforeach()

# Monitoring (transport/README.md "Monitoring"): type discovery through the type lookup
# service by a participant with no FRAME types, samples on UDP with shared memory off, and
# `frame echo`. tests/monitoring_peer publishes every FRAME topic from another process.
if(TARGET frame_transport)
  add_executable(monitoring_peer ${CMAKE_CURRENT_SOURCE_DIR}/monitoring_peer.cpp)
  target_link_libraries(monitoring_peer PRIVATE frame_transport Threads::Threads)
  target_compile_options(monitoring_peer PRIVATE ${FRAME_WARNINGS})
endif()

# test_monitoring links the two vendors' libraries and nothing of FRAME: no generated type
# can be in the process, so what it finds it found on the wire.
if(TARGET test_monitoring)
  if(TARGET monitoring_peer AND TARGET frame_idl_fastdds AND TARGET frame_idl_cyclone)
    set_property(TARGET test_monitoring PROPERTY LINK_LIBRARIES
      GTest::gtest GTest::gtest_main Threads::Threads fastrtps fastcdr CycloneDDS::ddsc)
    add_dependencies(test_monitoring monitoring_peer)
    target_compile_definitions(test_monitoring PRIVATE FRAME_MONITORING_PEER="$<TARGET_FILE:monitoring_peer>")
  else()
    set_property(TARGET test_monitoring PROPERTY LINK_LIBRARIES GTest::gtest GTest::gtest_main)
    target_compile_definitions(test_monitoring PRIVATE FRAME_MONITORING_NOT_BUILT=1)
  endif()
endif()

# The shell tests' DDS domains, claimed by the C++ tests' lock files (test_domain.hpp).
add_executable(claim_domains ${CMAKE_CURRENT_SOURCE_DIR}/claim_domains.cpp)
target_compile_options(claim_domains PRIVATE ${FRAME_WARNINGS})
add_test(NAME claim_domains
  COMMAND claim_domains 2 -- bash ${CMAKE_CURRENT_SOURCE_DIR}/claim_domains_test.sh $<TARGET_FILE:claim_domains>)
set_tests_properties(claim_domains PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 30)

# Samples between two Fast DDS participants on one host: over shared memory by default,
# over UDP on lo with network.shared_memory false (tcpdump; skipped without capture rights).
if(TARGET monitoring_peer AND TARGET frame)
  add_test(NAME monitoring_udp
    COMMAND claim_domains 2 -- bash ${CMAKE_CURRENT_SOURCE_DIR}/monitoring_udp.sh $<TARGET_FILE:monitoring_peer> $<TARGET_FILE:frame>)
  set_tests_properties(monitoring_udp PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180)
endif()

# The swarm commands of `frame` against live participants: echo, export --json, partial
# exports, unknown robots, config errors that name the file and the key, exit codes.
if(TARGET monitoring_peer AND TARGET frame AND TARGET framed)
  add_test(NAME cli_swarm
    COMMAND claim_domains 3 -- bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_swarm.sh $<TARGET_FILE:frame> $<TARGET_FILE:framed>
            $<TARGET_FILE:monitoring_peer> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_swarm PROPERTIES TIMEOUT 600)
endif()

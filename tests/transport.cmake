# Transport tests: they need only frame_transport and GoogleTest, not the rest of the
# project (so that they build, and fail, on their own).
foreach(t test_transport_codec test_transport_inproc test_transport_dds)
  if(TARGET ${t})
    set_property(TARGET ${t} PROPERTY LINK_LIBRARIES
      frame_transport GTest::gtest GTest::gtest_main Threads::Threads)
  endif()
endforeach()

# The other process of the two-process DDS tests (test_transport_dds starts it).
if(TARGET frame_transport AND TARGET test_transport_dds)
  add_executable(transport_peer ${CMAKE_CURRENT_SOURCE_DIR}/transport_peer.cpp)
  target_link_libraries(transport_peer PRIVATE frame_transport Threads::Threads)
  target_compile_options(transport_peer PRIVATE ${FRAME_WARNINGS})
  add_dependencies(test_transport_dds transport_peer)
  # AnnouncedLocatorsAreLoopbackOnly observes the wire with a raw Fast DDS participant.
  set_property(TARGET test_transport_dds APPEND PROPERTY LINK_LIBRARIES fastrtps fastcdr)
  target_compile_definitions(test_transport_dds PRIVATE
    FRAME_TRANSPORT_PEER="$<TARGET_FILE:transport_peer>")
endif()

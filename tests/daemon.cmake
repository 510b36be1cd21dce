# Script tests of the daemon (included by tests/CMakeLists.txt).

# systemd unit: systemd-analyze verify (skipped when systemd-analyze is missing).
if(TARGET framed)
  add_test(NAME systemd_unit_verify
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/systemd_verify.sh
            ${PROJECT_SOURCE_DIR}/systemd/framed@.service $<TARGET_FILE:framed>)
  set_tests_properties(systemd_unit_verify PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60)
endif()

# Script tests of the daemon (included by tests/CMakeLists.txt).

# systemd unit: systemd-analyze verify (skipped when systemd-analyze is missing).
if(TARGET framed)
  add_test(NAME systemd_unit_verify
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/systemd_verify.sh
            ${PROJECT_SOURCE_DIR}/systemd/framed@.service $<TARGET_FILE:framed>)
  set_tests_properties(systemd_unit_verify PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60)
endif()

# A stop that cannot finish exits 4 (forced stop), a clean one 0.
if(TARGET framed)
  add_test(NAME framed_forced_stop COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/framed_forced_stop.sh $<TARGET_FILE:framed>)
  set_tests_properties(framed_forced_stop PROPERTIES TIMEOUT 60)
endif()

# framed's config handling: the shipped defaults and examples check; a missing file is an
# error (exit 2) that names it.
if(TARGET framed)
  add_test(NAME framed_check_defaults
    COMMAND $<TARGET_FILE:framed> --check-config --config ${PROJECT_SOURCE_DIR}/config/defaults.yaml)
  add_test(NAME framed_check_example
    COMMAND $<TARGET_FILE:framed> --check-config --config ${PROJECT_SOURCE_DIR}/config/examples/robot3.yaml)
  add_test(NAME framed_missing_config
    COMMAND $<TARGET_FILE:framed> --check-config --config ${CMAKE_CURRENT_BINARY_DIR}/no_such_robot.yaml)
  set_tests_properties(framed_missing_config PROPERTIES WILL_FAIL TRUE)
  add_test(NAME omp_passive_wait_framed COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/omp_passive.sh $<TARGET_FILE:framed>)
  set_tests_properties(framed_check_defaults framed_check_example framed_missing_config omp_passive_wait_framed
    PROPERTIES TIMEOUT 30)
endif()

# frame merge end to end on a small simulation (exit codes, JSON fields, --out, bad input).
if(TARGET frame)
  add_test(NAME cli_frame_merge COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_merge.sh $<TARGET_FILE:frame>)
  add_test(NAME omp_passive_wait COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/omp_passive.sh $<TARGET_FILE:frame>)
  set_tests_properties(cli_frame_merge PROPERTIES TIMEOUT 300)
endif()

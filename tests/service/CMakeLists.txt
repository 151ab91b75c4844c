# The service: its hardening score, and the daemon under a real systemd (a systemd-nspawn
# boot of this machine's /usr with the installed files, as root).
add_test(NAME service.unit_security
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/unit-security-test.sh ${PROJECT_SOURCE_DIR})
add_test(NAME service.systemd_boot
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd-boot-test.sh ${CMAKE_BINARY_DIR})
set_tests_properties(service.systemd_boot PROPERTIES TIMEOUT 400 SKIP_RETURN_CODE 77)

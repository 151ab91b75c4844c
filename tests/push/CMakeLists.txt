# `ostd push` through a real OpenSSH server on a loopback port (as root).
add_test(NAME push.over_ssh
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/push-ssh-test.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(push.over_ssh PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)

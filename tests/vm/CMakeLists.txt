# The device tests that need the kernel's virtual devices (vivid, vimc, gpio-sim, i2c-stub):
# built with everything else, run inside the QEMU guest by `make vm-test` (see
# tests/vm/README.md), not by `make test`. On a machine without the devices they skip.
add_library(ostd_vm_support STATIC vivid.cpp guest_support.cpp gpio_sim.cpp)
target_link_libraries(ostd_vm_support PUBLIC ostd_capture ostd_opencv Eigen3::Eigen ostd_e2e_process)

add_executable(test_vm_devices
  test_vm_v4l2.cpp test_vm_recovery.cpp test_vm_exposure.cpp test_vm_buttons.cpp
  test_vm_display.cpp test_vm_pwm.cpp test_vm_libcamera.cpp test_vm_recalibration.cpp
  test_vm_alarm.cpp)
target_link_libraries(test_vm_devices PRIVATE
  ostd_vm_support ostd_capture ostd_overlay ostd_tracking ostd_calibration ostd_exposure ostd_controls
  ostd_sessions ostd_e2e_process ostd_wearer_model nlohmann_json::nlohmann_json PkgConfig::LIBCAMERA GTest::gtest_main)
add_dependencies(test_vm_devices ostd)

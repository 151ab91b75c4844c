# The box's buttons and brightness: GPIO lines through libgpiod 2 (bookworm-backports),
# presses told apart by how long they are held, and the brightness in steps through the
# kernel's backlight class or the overlay's intensity, kept across restarts.
# The nerve alarm's buzzer on a GPIO output (alarm_output).
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod>=2)
add_library(ostd_controls STATIC
  press_detector.cpp
  gpio_buttons.cpp
  alarm_output.cpp
  brightness.cpp
  device_controls.cpp)
target_link_libraries(ostd_controls
  PUBLIC ostd_config ostd_common
  PRIVATE PkgConfig::GPIOD)

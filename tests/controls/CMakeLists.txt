# Buttons and brightness on the host: the press logic and the brightness's files. The
# GPIO lines themselves (gpio-sim: buttons and the alarm's buzzer) and a real backlight
# device are tested in the guest.
add_executable(test_controls test_press_detector.cpp test_brightness.cpp test_alarm_output.cpp)
target_link_libraries(test_controls PRIVATE ostd_controls GTest::gtest_main)
gtest_discover_tests(test_controls TEST_PREFIX "controls.")

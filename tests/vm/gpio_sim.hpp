#pragma once
// The gpio-sim chip guest-tests.sh makes for the buttons ("ostd-buttons": lines
// BRIGHTNESS_UP, BRIGHTNESS_DOWN, RECALIBRATE at offsets 0, 1, 2, and the buzzer's BUZZER
// at 3), pressing the buttons the way a finger does: by pulling the line, which the chip
// reports as edge events; and reading back what an output line drives.
#include <string>

namespace ostd::vm {

// The simulated chip's /dev node, e.g. /dev/gpiochip0, or "" without gpio-sim.
std::string gpio_sim_chip();

// A button pressed (pulled to ground: the lines are active low) or released.
void set_button_pressed(int line, bool pressed);

// Pressed and released after 150 ms: a short press with the buttons' default timings.
void short_press(int line);

// The line's value as gpio-sim reads it (sysfs sim_gpioN/value): what a requested output
// drives, or the pull when nobody drives it; -1 without the line.
int gpio_sim_value(int line);

}  // namespace ostd::vm

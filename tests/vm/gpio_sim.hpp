#pragma once
// The gpio-sim chip guest-tests.sh makes for the buttons ("ostd-buttons": lines
// BRIGHTNESS_UP, BRIGHTNESS_DOWN, RECALIBRATE at offsets 0, 1, 2), and pressing them the
// way a finger does: by pulling the line, which the chip reports as edge events.
#include <string>

namespace ostd::vm {

// The simulated chip's /dev node, e.g. /dev/gpiochip0, or "" without gpio-sim.
std::string gpio_sim_chip();

// A button pressed (pulled to ground: the lines are active low) or released.
void set_button_pressed(int line, bool pressed);

// Pressed and released after 150 ms: a short press with the buttons' default timings.
void short_press(int line);

}  // namespace ostd::vm

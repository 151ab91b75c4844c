#pragma once
// The daemon's configuration as plain values. Parsing and checking live in
// config_parser.hpp; every other module reads these structs and never sees TOML.
// The defaults here are the documented defaults of config/ostd.toml: a key left out
// of the file takes the value written here.
#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace ostd::config {

// [camera] — the tracking camera, or whatever stands in for it.
struct CameraConfig {
  // v4l2:/dev/videoN | images:DIR | video:FILE | sim:
  std::string source = "sim:";
  int width = 640;                    // pixels
  int height = 480;                   // pixels
  double fps = 30.0;                  // requested frame rate (v4l2), pacing of sim/images/video
  std::string pixel_format = "YUYV";  // YUYV | UYVY | GREY | NV12 | YU12 | MJPEG (v4l2 only)
  bool loop = false;                  // images:/video: start again at the end

  bool operator==(const CameraConfig&) const = default;
};

// [tracking] — the square marker on the jaw model.
struct TrackingConfig {
  std::string dictionary = "DICT_4X4_50";  // an OpenCV ArUco predefined dictionary name
  std::vector<int> marker_ids = {0};       // ids that belong to the case
  double marker_size_mm = 50.0;            // black square's side length
  // Search a window around the markers of the previous frame first (the whole frame
  // when they are not there).
  bool roi_search = true;
  // Detect on the image reduced by this factor, refine the corners at full resolution.
  double detect_scale = 0.5;

  bool operator==(const TrackingConfig&) const = default;
};

// [display] — the microdisplay back-end. Its resolution belongs to the calibration,
// because the calibrated projection maps into that display's pixels.
struct DisplayConfig {
  std::string backend = "offscreen";  // offscreen | drm
  std::filesystem::path png;          // offscreen: where to write the picture; empty = nowhere
  int png_every = 0;        // write every Nth presented frame; 0 = only the last one, at exit
  double brightness = 1.0;  // 0..1, scales the overlay's colours
  // backend "drm" ([drm] in the file, read with the device tables).
  std::string drm_driver;     // "" = any card
  std::string drm_connector;  // "" = the first connected
  int drm_refresh_hz = 0;     // 0 = any

  bool operator==(const DisplayConfig&) const = default;
};

// [sim] — the simulated headset camera (source "sim:"). Its image size is
// camera.width × camera.height. Defaults reproduce the paper's section 5.4 set-up.
struct SimConfig {
  // Truth intrinsics the frames are rendered with: fx, skew, cx, fy, cy (Table 1).
  std::array<double, 5> intrinsics = {520.7812, -0.1944, 330.9274, 520.6107, 237.5057};
  std::array<double, 5> distortion = {0, 0, 0, 0, 0};  // k1 k2 p1 p2 k3 (OpenCV order)
  double noise_sigma = 2.0;    // Gaussian sensor noise, grey levels (0..255 scale)
  double blur_sigma_px = 0.6;  // Gaussian defocus/motion blur, pixels; 0 = sharp
  double exposure = 1.0;       // gain on the scene's radiance; 1 = well exposed
  // "xy-table": the paper's experiment, the marker moved left and right in steps;
  // "static": the marker held still at the start position; with a [tool]: "pivot", the
  // jaw held still and the tool's tip held at pivot_mm while the handpiece swings;
  // "drilling", the jaw held still and the tool drilling the case's [plan] with the
  // deviations below (see daemon/capture/sim_tool.hpp).
  std::string path = "xy-table";
  double distance_mm = 400.0;                        // marker to camera along the optical axis
  std::array<double, 2> center_mm = {0.0, -100.0};   // table's zero position, camera x, y
  double step_mm = 5.0;                              // one step of the XY table
  int steps = 4;                                     // steps to each side of zero
  int frames_per_step = 15;                          // frames held at each position
  std::array<double, 3> tilt_deg = {0.0, 0.0, 0.0};  // marker rotation about x, y, z
  unsigned seed = 1;                                 // noise generator seed
  // path "pivot": the divot the tip is held in, case frame (mm), and the cone the
  // handpiece's axis swings around, half-angle in degrees.
  std::array<double, 3> pivot_mm = {40.0, -80.0, 0.0};
  double swing_deg = 20.0;
  // path "drilling": the hole drilled against the plan. The actual entry is the planned
  // entry plus entry_offset_mm (case frame); the actual axis is the planned one tilted by
  // drill_tilt_deg about the case frame's y axis (x when the plan runs along y); the
  // tip goes drill_depth_mm deep along it (0: the plan's depth), passing through
  // drill_waypoint_mm (case frame; [] = straight) on the way down.
  std::array<double, 3> entry_offset_mm = {1.0, 0.0, 0.0};
  double drill_tilt_deg = 5.0;
  double drill_depth_mm = 0.0;
  std::vector<double> drill_waypoint_mm;  // empty or [x, y, z]

  bool operator==(const SimConfig&) const = default;
};

// [filter] — smoothing and prediction of the tracked pose (One Euro filter).
struct FilterConfig {
  bool enabled = true;
  double min_cutoff_hz = 1.0;     // cutoff at rest: lower is steadier
  double beta_translation = 0.2;  // s/mm: how fast the cutoff rises with speed
  double beta_rotation = 20.0;    // s/rad
  double d_cutoff_hz = 1.0;       // cutoff of the speed estimate
  // Predict the pose to the moment the frame is on the display, by the measured
  // capture-to-display latency, at most this far ahead; 0 = no prediction.
  double max_prediction_ms = 50.0;
  double reset_after_ms = 250.0;  // a marker lost longer than this starts the filter afresh

  bool operator==(const FilterConfig&) const = default;
};

// [run] — the frame loop.
struct RunConfig {
  int frames = 0;                  // stop after this many frames; 0 = run until stopped
  double status_interval_s = 1.0;  // status line period on stderr

  bool operator==(const RunConfig&) const = default;
};

// [session] — the training session `ostd run` records (daemon/sessions/session_file.hpp):
// every frame's poses and guidance, the events, and now and then the camera's picture.
struct SessionConfig {
  bool record = true;
  // Where session files go; "" = $STATE_DIRECTORY/sessions (systemd's StateDirectory=)
  // when set, else sessions are not recorded.
  std::filesystem::path dir;
  std::string trainee;  // a name or an id, written into the session; "" = not given
  // Keep every Nth camera picture (grey JPEG, ~25 kB at 640×480), for the eye view; 0 = none.
  int picture_every = 30;
  // A session file stops growing here (the recording stops, not the overlay), and never
  // takes the last 64 MB of its file system, which calibrations and pushes need.
  int max_mb = 200;
  // When a session starts, the oldest session files go until the folder holds at most this.
  int keep_mb = 300;

  bool operator==(const SessionConfig&) const = default;
};

// ---------------------------------------------------------------------------------------
// The box's devices: camera recovery, exposure, buttons and brightness.

// [recovery] — a live camera (v4l2:) that is lost: reopened with a growing interval,
// and the daemon exits non-zero after `attempts` attempts in a row without a frame.
struct RecoveryConfig {
  int attempts = 10;
  std::array<double, 2> interval_s = {0.5, 5.0};  // first wait, doubled up to the second
  int timeout_ms = 0;  // no frame this long: stopped; 0 = the larger of 2 s and 3 frames

  bool operator==(const RecoveryConfig&) const = default;
};

// [exposure] — the camera's exposure time and gain.
struct ExposureConfig {
  // "marker": ostd's loop keeps the marker's white below saturation and its black above
  // the noise floor, measured on the marker; "manual": exposure_us and gain as given;
  // "camera": the camera's own automatic exposure, untouched.
  std::string mode = "marker";
  double exposure_us = 0;          // manual, and where the loop starts; 0 = as the camera is
  double gain = 0;                 // device units (see ostd's log); 0 = as the camera is
  double max_exposure_us = 20000;  // the loop exposes no longer (motion blur)
  double white_target = 200;       // grey level the loop brings the marker's white to
  double white_limit = 245;        // a white above this (or clipping) is darkened
  double noise_floor = 12;         // a black below this is brightened, if the white allows

  bool operator==(const ExposureConfig&) const = default;
};

// [buttons] — GPIO buttons through the GPIO character device (libgpiod). A line is
// named by its name ("BRIGHTNESS_UP") or as "CHIP:OFFSET" (chip as "gpiochip0", its
// label, or a /dev path); "" means the box has no such button.
struct ButtonsConfig {
  std::string brightness_up;     // a press: one step brighter
  std::string brightness_down;   // a press: one step darker
  std::string recalibrate;       // long press: start (or cancel) recalibration; short: confirm
  bool active_low = true;        // pressed reads 0 (a button to ground with a pull-up)
  std::string bias = "pull-up";  // pull-up | pull-down | disabled | as-is
  int debounce_ms = 20;
  int long_press_ms = 1000;

  bool operator==(const ButtonsConfig&) const = default;
};

// [alarm] — the nerve alarm's buzzer on a GPIO output line (issue 13), driven active while
// the drill tip is closer to the nerve than the case's safety margin. Named like a button:
// the line's name ("BUZZER") or "CHIP:OFFSET"; "" means the box has no buzzer (the alarm
// is then on the display alone).
struct AlarmConfig {
  std::string line;
  bool active_low = false;  // true: the buzzer sounds while the line is driven low

  bool operator==(const AlarmConfig&) const = default;
};

// [brightness] — the microdisplay's brightness in steps.
struct BrightnessConfig {
  int steps = 10;  // levels 1..steps; the overlay or backlight at level/steps
  // "none": the overlay's intensity; "auto": the one device of /sys/class/backlight if
  // there is exactly one, else the overlay; or the name of a device there.
  std::string backlight = "none";
  // A PWM channel driving the microdisplay's illumination, "CHIP:CHANNEL": CHIP the PWM
  // controller's device name (e.g. "fe20c000.pwm", "1-0040"; its pwmchipN number moves
  // between boots) or "pwmchipN"; "" = none. Exclusive with `backlight`.
  std::string pwm;
  int64_t pwm_period_ns = 1000000;  // of the PWM channel: 1 kHz
  // Where the level is kept across restarts; "" = $STATE_DIRECTORY (systemd's
  // StateDirectory=) when set, else it is not kept.
  std::filesystem::path state_dir;

  bool operator==(const BrightnessConfig&) const = default;
};

// [recalibration] — the guided SPAAM recalibration a long press of buttons.recalibrate
// (or `ostdctl recalibrate`) starts: a crosshair at each target, aligned by the wearer
// with the marked point and confirmed with a short press.
struct RecalibrationConfig {
  // Crosshair pixels [u, v] of the display, in the order shown; empty = the 8 of a 4×2
  // grid at 1/8, 3/8, 5/8, 7/8 of the display's width and 1/4, 3/4 of its height.
  std::vector<std::array<int, 2>> targets_px;
  // A run whose RMS residual is above this is discarded and the old calibration stays.
  double max_rms_px = 2.5;
  // The marked point, in the case frame (without a layout, the marker's frame: its
  // centre is the origin), millimetres.
  std::array<double, 3> point_mm = {0.0, 0.0, 0.0};

  bool operator==(const RecalibrationConfig&) const = default;
};

// [tool] — the tracked handpiece: its tool file (markers and nominal geometry) and its
// pivot calibration. Without a tool file, only the jaw is tracked.
struct ToolConfig {
  std::filesystem::path file;  // "" = no tool; relative to the config file
  // Where `ostd calibrate tool` stores the tip, with its history beside it; "" = beside
  // the tool file, named <tool file's stem>-calibration.toml.
  std::filesystem::path calibration;
  // A pivot fit with a larger RMS residual is refused, mm.
  double max_rms_mm = 1.0;
  // A pivot whose rotations span less than this about two axes is refused: the tip is
  // then not determined along the axis the handpiece was not swung about, degrees.
  double min_rotation_deg = 15.0;

  bool operator==(const ToolConfig&) const = default;
};

struct Config {
  std::filesystem::path file;  // the file this was read from (for messages)
  CameraConfig camera;
  TrackingConfig tracking;
  FilterConfig filter;
  DisplayConfig display;
  SimConfig sim;
  RunConfig run;
  SessionConfig session;
  RecoveryConfig recovery;
  ExposureConfig exposure;
  ButtonsConfig buttons;
  AlarmConfig alarm;
  BrightnessConfig brightness;
  RecalibrationConfig recalibration;
  ToolConfig tool;
  // [calibration] file and [case] file; relative paths in the TOML resolve against the
  // config file's folder, and are stored here already resolved.
  std::filesystem::path calibration_file = "calibration/paper-device.yaml";
  std::filesystem::path case_file = "cases/example/case.toml";

  bool operator==(const Config&) const = default;
};

}  // namespace ostd::config

#include "daemon/config/config_parser.hpp"

#include <array>
#include <limits>
#include <map>
#include <utility>

#include "daemon/config/toml_checker.hpp"

namespace ostd::config {
namespace fs = std::filesystem;
using namespace toml_check;  // NOLINT(google-build-using-namespace): this file's vocabulary

namespace {

// Tables of allowed values. Each is the single place to extend when a back-end arrives.
constexpr auto kPixelFormats = std::to_array<std::string_view>(
    {"YUYV", "UYVY", "GREY", "NV12", "YU12", "MJPEG", "RGB888", "BGR888"});
constexpr auto kDisplayBackends = std::to_array<std::string_view>({"offscreen", "drm"});
constexpr auto kSimPaths =
    std::to_array<std::string_view>({"xy-table", "static", "pivot", "drilling"});

// OpenCV's predefined ArUco dictionaries and how many markers each holds, copied here so
// that the configuration can be checked without linking OpenCV (test_config checks this
// table against OpenCV itself).
struct DictionaryInfo {
  std::string_view name;
  int size;
};
constexpr std::array<DictionaryInfo, 21> kDictionaries = {{
    {"DICT_4X4_50", 50},        {"DICT_4X4_100", 100},         {"DICT_4X4_250", 250},
    {"DICT_4X4_1000", 1000},    {"DICT_5X5_50", 50},           {"DICT_5X5_100", 100},
    {"DICT_5X5_250", 250},      {"DICT_5X5_1000", 1000},       {"DICT_6X6_50", 50},
    {"DICT_6X6_100", 100},      {"DICT_6X6_250", 250},         {"DICT_6X6_1000", 1000},
    {"DICT_7X7_50", 50},        {"DICT_7X7_100", 100},         {"DICT_7X7_250", 250},
    {"DICT_7X7_1000", 1000},    {"DICT_ARUCO_ORIGINAL", 1024}, {"DICT_APRILTAG_16h5", 30},
    {"DICT_APRILTAG_25h9", 35}, {"DICT_APRILTAG_36h10", 2320}, {"DICT_APRILTAG_36h11", 587},
}};
constexpr std::string_view kDictionaryForms =
    "an OpenCV dictionary name: DICT_{4X4,5X5,6X6,7X7}_{50,100,250,1000}, "
    "DICT_ARUCO_ORIGINAL or DICT_APRILTAG_{16h5,25h9,36h10,36h11}";

}  // namespace

std::string camera_source_problem(std::string_view uri) {
  auto after = [&](std::string_view scheme) { return uri.substr(scheme.size()); };
  if (uri == "sim:") return {};
  if (uri.starts_with("sim:")) return "sim: takes nothing after the colon; set it up in [sim]";
  if (uri.starts_with("v4l2:")) {
    const std::string_view device = after("v4l2:");
    if (device.starts_with("/dev/") && device.size() > 5) return {};
    return "v4l2: needs a device path under /dev/, e.g. v4l2:/dev/video0";
  }
  // libcamera:, libcamera:INDEX or libcamera:ID: any text names a camera by its id.
  if (uri.starts_with("libcamera:")) return {};
  if (uri.starts_with("images:"))
    return after("images:").empty() ? "images: needs a folder, e.g. images:frames" : "";
  if (uri.starts_with("video:"))
    return after("video:").empty() ? "video: needs a file, e.g. video:run.mp4" : "";
  return "unknown scheme";
}

namespace {

void read_camera(Checker& c, TableReader t, CameraConfig& cam) {
  t.field("source", [&](const toml::node& n, const std::string& key) {
    const auto s = c.string(n, key, kCameraSourceForms);
    if (!s) return;
    if (const std::string problem = camera_source_problem(*s); !problem.empty()) {
      c.expected(n, key, kCameraSourceForms, problem);
    } else {
      cam.source = *s;
    }
  });
  t.field("width", [&](const toml::node& n, const std::string& key) {
    set(cam.width, c.integer(n, key, from_to(16, 8192)));
  });
  t.field("height", [&](const toml::node& n, const std::string& key) {
    set(cam.height, c.integer(n, key, from_to(16, 8192)));
  });
  t.field("fps", [&](const toml::node& n, const std::string& key) {
    set(cam.fps, c.number(n, key, above_to(0, 240)));
  });
  t.field("pixel_format", [&](const toml::node& n, const std::string& key) {
    set(cam.pixel_format, c.one_of(n, key, kPixelFormats));
  });
  t.field("loop",
          [&](const toml::node& n, const std::string& key) { set(cam.loop, c.boolean(n, key)); });
  t.finish();
}

void read_tracking(Checker& c, TableReader t, TrackingConfig& tracking) {
  // The dictionary is read first whatever the order in the file, because it bounds the
  // marker ids.
  // 0 while the dictionary is not known (a bad name); a plain int, not an optional,
  // because GCC 12 cannot see that the optional is set where it is read.
  int dictionary_size = aruco_dictionary_size(tracking.dictionary).value_or(0);
  t.field("dictionary", [&](const toml::node& n, const std::string& key) {
    dictionary_size = 0;
    const auto s = c.string(n, key, kDictionaryForms);
    if (!s) return;
    dictionary_size = aruco_dictionary_size(*s).value_or(0);
    if (dictionary_size > 0) {
      tracking.dictionary = *s;
      return;
    }
    std::vector<std::string_view> names;
    names.reserve(kDictionaries.size());
    for (const DictionaryInfo& d : kDictionaries) names.push_back(d.name);
    std::string hint = Checker::did_you_mean(*s, names);
    if (hint.empty()) hint = Checker::did_you_mean("DICT_" + *s, names);
    c.expected(n, key, kDictionaryForms, hint);
  });
  t.field("marker_ids", [&](const toml::node& n, const std::string& key) {
    const toml::array* array = n.as_array();
    if (array == nullptr || array->empty()) {
      c.expected(n, key, "a non-empty array of marker ids, e.g. [0]");
      return;
    }
    Bounds bounds = at_least(0);
    std::string note;
    if (dictionary_size > 0) {
      bounds = from_to(0, dictionary_size - 1);
      note = tracking.dictionary + " has " + std::to_string(dictionary_size) + " markers";
    }
    std::vector<int> ids;
    std::map<int64_t, std::size_t> first_index;
    bool ok = true;
    for (std::size_t i = 0; i < array->size(); ++i) {
      const std::string element = Checker::element(key, i);
      const auto id = c.integer((*array)[i], element, bounds, note);
      if (!id) {
        ok = false;
        continue;
      }
      const auto [it, inserted] = first_index.emplace(*id, i);
      if (!inserted) {
        c.report(line_of((*array)[i]), element,
                 "marker id " + std::to_string(*id) + " is listed twice (also " +
                     Checker::element(key, it->second) + "); each marker is one id");
        ok = false;
        continue;
      }
      ids.push_back(static_cast<int>(*id));
    }
    if (ok) tracking.marker_ids = std::move(ids);
  });
  t.field("marker_size_mm", [&](const toml::node& n, const std::string& key) {
    set(tracking.marker_size_mm, c.number(n, key, above_to(0, 1000)));
  });
  t.field("roi_search", [&](const toml::node& n, const std::string& key) {
    set(tracking.roi_search, c.boolean(n, key));
  });
  t.field("detect_scale", [&](const toml::node& n, const std::string& key) {
    set(tracking.detect_scale, c.number(n, key, above_to(0, 1)));
  });
  t.finish();
}

void read_filter(Checker& c, TableReader t, FilterConfig& filter) {
  t.field("enabled", [&](const toml::node& n, const std::string& key) {
    set(filter.enabled, c.boolean(n, key));
  });
  t.field("min_cutoff_hz", [&](const toml::node& n, const std::string& key) {
    set(filter.min_cutoff_hz, c.number(n, key, above_to(0, 1000)));
  });
  t.field("beta_translation", [&](const toml::node& n, const std::string& key) {
    set(filter.beta_translation, c.number(n, key, from_to(0, 1000)));
  });
  t.field("beta_rotation", [&](const toml::node& n, const std::string& key) {
    set(filter.beta_rotation, c.number(n, key, from_to(0, 1000)));
  });
  t.field("d_cutoff_hz", [&](const toml::node& n, const std::string& key) {
    set(filter.d_cutoff_hz, c.number(n, key, above_to(0, 1000)));
  });
  t.field("max_prediction_ms", [&](const toml::node& n, const std::string& key) {
    set(filter.max_prediction_ms, c.number(n, key, from_to(0, 200)));
  });
  t.field("reset_after_ms", [&](const toml::node& n, const std::string& key) {
    set(filter.reset_after_ms, c.number(n, key, above_to(0, 10000)));
  });
  t.finish();
}

void read_display(Checker& c, TableReader t, DisplayConfig& display) {
  t.field("backend", [&](const toml::node& n, const std::string& key) {
    set(display.backend, c.one_of(n, key, kDisplayBackends));
  });
  t.field("png", [&](const toml::node& n, const std::string& key) {
    // Kept as written, relative to the working directory: it names an output the
    // person running the daemon chose, not a part of the installed configuration.
    set(display.png, c.string(n, key, "a file path (a string; \"\" = write no picture)"));
  });
  t.field("png_every", [&](const toml::node& n, const std::string& key) {
    set(display.png_every, c.integer(n, key, at_least(0)));
  });
  t.field("brightness", [&](const toml::node& n, const std::string& key) {
    set(display.brightness, c.number(n, key, from_to(0, 1)));
  });
  t.finish();
}

// The keys of the tool's scripted paths, "pivot" and "drilling".
void read_sim_tool(Checker& c, TableReader& t, SimConfig& sim) {
  const Bounds mm = from_to(-1000, 1000);
  t.field("pivot_mm", [&](const toml::node& n, const std::string& key) {
    set(sim.pivot_mm, c.numbers<3>(n, key, {mm, mm, mm}, {"x", "y", "z"}));
  });
  t.field("swing_deg", [&](const toml::node& n, const std::string& key) {
    set(sim.swing_deg, c.number(n, key, above_to(0, 60)));
  });
  t.field("entry_offset_mm", [&](const toml::node& n, const std::string& key) {
    const Bounds near = from_to(-50, 50);
    set(sim.entry_offset_mm, c.numbers<3>(n, key, {near, near, near}, {"x", "y", "z"}));
  });
  t.field("drill_tilt_deg", [&](const toml::node& n, const std::string& key) {
    set(sim.drill_tilt_deg, c.number(n, key, between(-45, 45)));
  });
  t.field("drill_depth_mm", [&](const toml::node& n, const std::string& key) {
    set(sim.drill_depth_mm, c.number(n, key, from_to(0, 100), "0 = the plan's depth"));
  });
  t.field("drill_waypoint_mm", [&](const toml::node& n, const std::string& key) {
    const toml::array* array = n.as_array();
    if (array != nullptr && array->empty()) {
      sim.drill_waypoint_mm.clear();
      return;
    }
    if (const auto p = c.numbers<3>(n, key, {mm, mm, mm}, {"x", "y", "z"}))
      sim.drill_waypoint_mm.assign(p->begin(), p->end());
  });
}

void read_sim(Checker& c, TableReader t, SimConfig& sim) {
  t.field("intrinsics", [&](const toml::node& n, const std::string& key) {
    set(sim.intrinsics, c.numbers<5>(n, key, {above(0), any(), any(), above(0), any()},
                                     {"fx", "skew", "cx", "fy", "cy"}));
  });
  t.field("distortion", [&](const toml::node& n, const std::string& key) {
    set(sim.distortion,
        c.numbers<5>(n, key, {any(), any(), any(), any(), any()}, {"k1", "k2", "p1", "p2", "k3"}));
  });
  t.field("noise_sigma", [&](const toml::node& n, const std::string& key) {
    set(sim.noise_sigma, c.number(n, key, at_least(0)));
  });
  t.field("blur_sigma_px", [&](const toml::node& n, const std::string& key) {
    set(sim.blur_sigma_px, c.number(n, key, from_to(0, 20)));
  });
  t.field("exposure", [&](const toml::node& n, const std::string& key) {
    set(sim.exposure, c.number(n, key, above_to(0, 10)));
  });
  t.field("path", [&](const toml::node& n, const std::string& key) {
    set(sim.path, c.one_of(n, key, kSimPaths));
  });
  t.field("distance_mm", [&](const toml::node& n, const std::string& key) {
    set(sim.distance_mm, c.number(n, key, above(0)));
  });
  t.field("center_mm", [&](const toml::node& n, const std::string& key) {
    set(sim.center_mm, c.numbers<2>(n, key, {any(), any()}, {"x", "y"}));
  });
  t.field("step_mm", [&](const toml::node& n, const std::string& key) {
    set(sim.step_mm, c.number(n, key, at_least(0)));
  });
  t.field("steps", [&](const toml::node& n, const std::string& key) {
    set(sim.steps, c.integer(n, key, from_to(0, 100)));
  });
  t.field("frames_per_step", [&](const toml::node& n, const std::string& key) {
    set(sim.frames_per_step, c.integer(n, key, at_least(1)));
  });
  t.field("tilt_deg", [&](const toml::node& n, const std::string& key) {
    const Bounds tilt = between(-90, 90);
    set(sim.tilt_deg, c.numbers<3>(n, key, {tilt, tilt, tilt}, {"about x", "about y", "about z"}));
  });
  t.field("seed", [&](const toml::node& n, const std::string& key) {
    set(sim.seed, c.integer(n, key, from_to(0, std::numeric_limits<unsigned>::max())));
  });
  read_sim_tool(c, t, sim);
  t.finish();
}

void read_session(Checker& c, TableReader t, SessionConfig& session) {
  t.field("record", [&](const toml::node& n, const std::string& key) {
    set(session.record, c.boolean(n, key));
  });
  t.field("dir", [&](const toml::node& n, const std::string& key) {
    // Kept as written: an absolute folder of the box, like brightness.state_dir.
    constexpr std::string_view kWhat = "an absolute folder (\"\" = $STATE_DIRECTORY/sessions)";
    const auto s = c.string(n, key, kWhat);
    if (s && !s->empty() && !fs::path(*s).is_absolute()) {
      c.expected(n, key, kWhat);
      return;
    }
    set(session.dir, s);
  });
  t.field("trainee", [&](const toml::node& n, const std::string& key) {
    set(session.trainee, c.string(n, key, "a trainee's name or id (\"\" = not given)"));
  });
  t.field("picture_every", [&](const toml::node& n, const std::string& key) {
    set(session.picture_every, c.integer(n, key, from_to(0, 10000), "0 = no pictures"));
  });
  t.field("max_mb", [&](const toml::node& n, const std::string& key) {
    set(session.max_mb, c.integer(n, key, from_to(1, 1000000)));
  });
  t.field("keep_mb", [&](const toml::node& n, const std::string& key) {
    set(session.keep_mb, c.integer(n, key, from_to(0, 1000000), "0 = keep none but the new one"));
  });
  t.finish();
}

void read_run(Checker& c, TableReader t, RunConfig& run) {
  t.field("frames", [&](const toml::node& n, const std::string& key) {
    set(run.frames, c.integer(n, key, at_least(0)));
  });
  t.field("status_interval_s", [&](const toml::node& n, const std::string& key) {
    set(run.status_interval_s, c.number(n, key, above(0)));
  });
  t.finish();
}

// ---------------------------------------------------------------------------------------
// The box's devices (issues 10, 13): [recovery], [exposure], [buttons], [alarm], [brightness]. Kept
// together so that the device keys are found, and moved, in one place.

constexpr auto kExposureModes = std::to_array<std::string_view>({"marker", "manual", "camera"});
constexpr auto kBiases =
    std::to_array<std::string_view>({"pull-up", "pull-down", "disabled", "as-is"});

void read_recovery(Checker& c, TableReader t, RecoveryConfig& recovery) {
  t.field("attempts", [&](const toml::node& n, const std::string& key) {
    set(recovery.attempts, c.integer(n, key, from_to(1, 1000)));
  });
  t.field("interval_s", [&](const toml::node& n, const std::string& key) {
    const auto v =
        c.numbers<2>(n, key, {above_to(0, 3600), above_to(0, 3600)}, {"first", "longest"});
    if (v && (*v)[1] < (*v)[0]) {
      c.expected(n, key, "[first, longest] with longest >= first");
      return;
    }
    set(recovery.interval_s, v);
  });
  t.field("timeout_ms", [&](const toml::node& n, const std::string& key) {
    set(recovery.timeout_ms, c.integer(n, key, from_to(0, 600000), "0 = automatic"));
  });
  t.finish();
}

void read_exposure(Checker& c, TableReader t, ExposureConfig& exposure) {
  t.field("mode", [&](const toml::node& n, const std::string& key) {
    set(exposure.mode, c.one_of(n, key, kExposureModes));
  });
  t.field("exposure_us", [&](const toml::node& n, const std::string& key) {
    set(exposure.exposure_us, c.number(n, key, from_to(0, 10e6), "0 = as the camera is"));
  });
  t.field("gain", [&](const toml::node& n, const std::string& key) {
    set(exposure.gain, c.number(n, key, at_least(0), "0 = as the camera is"));
  });
  t.field("max_exposure_us", [&](const toml::node& n, const std::string& key) {
    set(exposure.max_exposure_us, c.number(n, key, above_to(0, 10e6)));
  });
  t.field("white_target", [&](const toml::node& n, const std::string& key) {
    set(exposure.white_target, c.number(n, key, between(0, 255)));
  });
  t.field("white_limit", [&](const toml::node& n, const std::string& key) {
    set(exposure.white_limit, c.number(n, key, above_to(0, 255)));
  });
  t.field("noise_floor", [&](const toml::node& n, const std::string& key) {
    set(exposure.noise_floor, c.number(n, key, from_to(0, 128)));
  });
  t.finish();
  if (exposure.white_target >= exposure.white_limit) {
    c.report(0, "exposure.white_target",
             "must be below exposure.white_limit (" + shortest(exposure.white_limit) + ")");
  }
}

void read_buttons(Checker& c, TableReader t, ButtonsConfig& buttons) {
  constexpr std::string_view kLine =
      "a GPIO line name, or CHIP:OFFSET like \"gpiochip0:17\" (\"\" = no button)";
  for (auto [leaf, out] : {std::pair{"brightness_up", &buttons.brightness_up},
                           std::pair{"brightness_down", &buttons.brightness_down},
                           std::pair{"recalibrate", &buttons.recalibrate}}) {
    t.field(leaf, [&, out = out](const toml::node& n, const std::string& key) {
      set(*out, c.string(n, key, kLine));
    });
  }
  t.field("active_low", [&](const toml::node& n, const std::string& key) {
    set(buttons.active_low, c.boolean(n, key));
  });
  t.field("bias", [&](const toml::node& n, const std::string& key) {
    set(buttons.bias, c.one_of(n, key, kBiases));
  });
  t.field("debounce_ms", [&](const toml::node& n, const std::string& key) {
    set(buttons.debounce_ms, c.integer(n, key, from_to(0, 1000)));
  });
  t.field("long_press_ms", [&](const toml::node& n, const std::string& key) {
    set(buttons.long_press_ms, c.integer(n, key, from_to(100, 10000)));
  });
  t.finish();
}

void read_alarm(Checker& c, TableReader t, AlarmConfig& alarm) {
  t.field("line", [&](const toml::node& n, const std::string& key) {
    set(alarm.line,
        c.string(n, key,
                 "a GPIO line name, or CHIP:OFFSET like \"gpiochip0:18\" (\"\" = no buzzer)"));
  });
  t.field("active_low", [&](const toml::node& n, const std::string& key) {
    set(alarm.active_low, c.boolean(n, key));
  });
  t.finish();
}

void read_brightness(Checker& c, TableReader t, BrightnessConfig& brightness) {
  t.field("steps", [&](const toml::node& n, const std::string& key) {
    set(brightness.steps, c.integer(n, key, from_to(1, 100)));
  });
  t.field("backlight", [&](const toml::node& n, const std::string& key) {
    const auto s = c.non_empty_string(
        n, key, "\"none\", \"auto\" or the name of a device in /sys/class/backlight");
    if (s && s->find('/') != std::string::npos) {
      c.expected(n, key, "a device name in /sys/class/backlight, not a path");
      return;
    }
    set(brightness.backlight, s);
  });
  t.field("pwm", [&](const toml::node& n, const std::string& key) {
    constexpr std::string_view kWhat =
        "\"CHIP:CHANNEL\", CHIP a PWM controller's device name (e.g. \"fe20c000.pwm\") or "
        "pwmchipN, CHANNEL its channel number (\"\" = none)";
    const auto s = c.string(n, key, kWhat);
    if (!s) return;
    const std::size_t colon = s->rfind(':');
    const std::string chip = colon == std::string::npos ? "" : s->substr(0, colon);
    const std::string channel = colon == std::string::npos ? "" : s->substr(colon + 1);
    const bool ok = s->empty() || (!chip.empty() && chip.find('/') == std::string::npos &&
                                   !channel.empty() && channel.size() <= 4 &&
                                   channel.find_first_not_of("0123456789") == std::string::npos);
    if (!ok) {
      c.expected(n, key, kWhat);
      return;
    }
    if (!s->empty() && brightness.backlight != "none") {
      c.report(line_of(n), key,
               "a PWM channel and a backlight (brightness.backlight = \"" + brightness.backlight +
                   "\") cannot both be the light; set one of them");
      return;
    }
    set(brightness.pwm, s);
  });
  t.field("pwm_period_ns", [&](const toml::node& n, const std::string& key) {
    // 1 µs to 1 s: more than LED drivers' dimming inputs take; the controller refuses what
    // it cannot make, and the daemon says so.
    set(brightness.pwm_period_ns, c.integer(n, key, from_to(1000, 1000000000)));
  });
  t.field("state_dir", [&](const toml::node& n, const std::string& key) {
    // Kept as written: an absolute folder of the box (a relative one would depend on the
    // daemon's working directory).
    const auto s = c.string(n, key, "an absolute folder (\"\" = $STATE_DIRECTORY)");
    if (s && !s->empty() && !fs::path(*s).is_absolute()) {
      c.expected(n, key, "an absolute folder (\"\" = $STATE_DIRECTORY)");
      return;
    }
    set(brightness.state_dir, s);
  });
  t.finish();
}

void read_recalibration(Checker& c, TableReader t, RecalibrationConfig& r) {
  t.field("targets_px", [&](const toml::node& n, const std::string& key) {
    const toml::array* array = n.as_array();
    constexpr std::string_view kWhat =
        "an array of at least 6 crosshair pixels [u, v] ([] = the 8 of the default grid)";
    if (array == nullptr || (!array->empty() && array->size() < 6) || array->size() > 100) {
      c.expected(n, key, kWhat, "SPAAM needs 6 alignments at least");
      return;
    }
    std::vector<std::array<int, 2>> targets;
    for (std::size_t i = 0; i < array->size(); ++i) {
      const std::string element = Checker::element(key, i);
      const toml::array* pair = (*array)[i].as_array();
      if (pair == nullptr || pair->size() != 2) {
        c.expected((*array)[i], element, "a pixel [u, v] (two integers)");
        return;
      }
      std::array<int, 2> px{};
      for (std::size_t k = 0; k < 2; ++k) {
        // Whole pixels: the crosshair is drawn on one, and the solver gets that one.
        const auto v = c.integer((*pair)[k], Checker::element(element, k), from_to(0, 8191),
                                 k == 0 ? "u, a display column" : "v, a display row");
        if (!v) return;
        px[k] = static_cast<int>(*v);
      }
      targets.push_back(px);
    }
    r.targets_px = std::move(targets);
  });
  t.field("max_rms_px", [&](const toml::node& n, const std::string& key) {
    set(r.max_rms_px, c.number(n, key, above_to(0, 100)));
  });
  t.field("point_mm", [&](const toml::node& n, const std::string& key) {
    const Bounds mm = from_to(-1000, 1000);
    set(r.point_mm, c.numbers<3>(n, key, {mm, mm, mm}, {"x", "y", "z"}));
  });
  t.finish();
}

void read_tool(Checker& c, TableReader t, ToolConfig& tool) {
  constexpr std::string_view kFile = "a file path (a string; \"\" = no tool)";
  t.field("file", [&](const toml::node& n, const std::string& key) {
    if (const auto s = c.string(n, key, kFile); s && !s->empty()) tool.file = resolve(c.file(), *s);
  });
  t.field("calibration", [&](const toml::node& n, const std::string& key) {
    const auto s = c.string(n, key, "a file path (a string; \"\" = beside the tool file)");
    if (s && !s->empty()) tool.calibration = resolve(c.file(), *s);
  });
  t.field("max_rms_mm", [&](const toml::node& n, const std::string& key) {
    set(tool.max_rms_mm, c.number(n, key, above_to(0, 100)));
  });
  t.field("min_rotation_deg", [&](const toml::node& n, const std::string& key) {
    set(tool.min_rotation_deg, c.number(n, key, above_to(0, 90)));
  });
  t.finish();
  if (!tool.file.empty() && tool.calibration.empty()) {
    tool.calibration = tool.file.parent_path() / (tool.file.stem().string() + "-calibration.toml");
  }
}

void read_drm(Checker& c, TableReader t, DisplayConfig& display) {
  t.field("driver", [&](const toml::node& n, const std::string& key) {
    set(display.drm_driver, c.string(n, key, "a DRM driver name, e.g. \"vc4\" (\"\" = any)"));
  });
  t.field("connector", [&](const toml::node& n, const std::string& key) {
    set(display.drm_connector,
        c.string(n, key, "a connector name, e.g. \"HDMI-A-1\" (\"\" = the first connected)"));
  });
  t.field("refresh_hz", [&](const toml::node& n, const std::string& key) {
    set(display.drm_refresh_hz, c.integer(n, key, from_to(0, 1000), "0 = any"));
  });
  t.finish();
}

void read_devices(Checker& c, TableReader& top, Config& config) {
  read_drm(c, TableReader(c, top.table("drm"), "drm"), config.display);
  read_recovery(c, TableReader(c, top.table("recovery"), "recovery"), config.recovery);
  read_exposure(c, TableReader(c, top.table("exposure"), "exposure"), config.exposure);
  read_buttons(c, TableReader(c, top.table("buttons"), "buttons"), config.buttons);
  read_alarm(c, TableReader(c, top.table("alarm"), "alarm"), config.alarm);
  read_brightness(c, TableReader(c, top.table("brightness"), "brightness"), config.brightness);
  read_recalibration(c, TableReader(c, top.table("recalibration"), "recalibration"),
                     config.recalibration);
}

Config read_config(Checker& c, const toml::table& root) {
  Config config;
  config.file = c.file();
  // Defaults are relative to the config file too, exactly as if they were written in it.
  config.calibration_file = resolve(c.file(), config.calibration_file);
  config.case_file = resolve(c.file(), config.case_file);

  TableReader top(c, root, "");
  constexpr std::string_view kPath = "a file path (a non-empty string)";
  top.field("calibration", [&](const toml::node& n, const std::string& key) {
    if (const auto s = c.non_empty_string(n, key, kPath))
      config.calibration_file = resolve(c.file(), *s);
  });
  top.field("case", [&](const toml::node& n, const std::string& key) {
    if (const auto s = c.non_empty_string(n, key, kPath)) config.case_file = resolve(c.file(), *s);
  });
  read_camera(c, TableReader(c, top.table("camera"), "camera"), config.camera);
  read_tracking(c, TableReader(c, top.table("tracking"), "tracking"), config.tracking);
  read_filter(c, TableReader(c, top.table("filter"), "filter"), config.filter);
  read_display(c, TableReader(c, top.table("display"), "display"), config.display);
  read_sim(c, TableReader(c, top.table("sim"), "sim"), config.sim);
  read_run(c, TableReader(c, top.table("run"), "run"), config.run);
  read_session(c, TableReader(c, top.table("session"), "session"), config.session);
  read_devices(c, top, config);
  read_tool(c, TableReader(c, top.table("tool"), "tool"), config.tool);
  top.finish();
  return config;
}

}  // namespace

std::optional<int> aruco_dictionary_size(std::string_view name) {
  for (const DictionaryInfo& d : kDictionaries)
    if (d.name == name) return d.size;
  return std::nullopt;
}

std::vector<std::string> known_config_keys() {
  Checker checker("");
  read_config(checker, toml::table{});
  return checker.known_keys();
}

Parsed<Config> parse_config_text(std::string_view text, const fs::path& file_for_messages) {
  return parse_text<Config>(text, file_for_messages, read_config);
}

Parsed<Config> parse_config_file(const fs::path& file) {
  return parse_file<Config>(file, "config file", kMaxConfigBytes, read_config);
}

}  // namespace ostd::config

#include <csignal>
#include <iostream>

#include <opencv2/core.hpp>

#include "daemon/app/calibration_watcher.hpp"
#include "daemon/app/commands.hpp"
#include "daemon/app/frame_loop.hpp"
#include "daemon/app/output_devices.hpp"
#include "daemon/app/session.hpp"
#include "daemon/common/error.hpp"

namespace ostd::app {
namespace {

std::atomic<bool> g_stop{false};

extern "C" void on_stop_signal(int /*signal*/) {
  g_stop.store(true);
}

// SIGTERM is how systemd stops the service; the loop finishes its frame, writes the
// last picture and exits 0, so a stop is never logged as a failure.
void install_stop_handlers() {
  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

}  // namespace

int run_command(const RunArgs& args) {
  try {
    Session session = load_session(args.config);
    config::Config& cfg = session.config;
    if (args.input) cfg.camera.source = *args.input;
    if (args.frames) cfg.run.frames = *args.frames;
    if (args.png) cfg.display.png = *args.png;

    // Right after the load, so that a calibration replaced while the camera and the
    // display open is noticed (its first poll compares the file with what was loaded).
    CalibrationReloader reloader(cfg.calibration_file, cfg.tracking, std::cerr);

    std::unique_ptr<capture::FrameSource> source = open_camera(cfg, session.calibration);
    tracking::MarkerTracker tracker(cfg.tracking, session.calibration.camera,
                                    session.calibration.distortion);
    std::unique_ptr<overlay::Display> display = open_display(cfg.display, session.calibration);
    overlay::Renderer renderer(*display, session.scene);

    std::cerr << "ostd: config " << cfg.file.string() << " | source " << source->describe()
              << " | calibration " << cfg.calibration_file.string() << " | case \""
              << session.case_description.name << "\" (" << session.scene.size()
              << " objects) | display " << display->describe() << std::endl;

    LoopOptions options;
    options.frames = cfg.run.frames;
    options.status_interval_s = cfg.run.status_interval_s;
    options.pace_fps = cfg.camera.fps;
    options.png = cfg.display.png;
    options.png_every = cfg.display.png_every;
    options.brightness = cfg.display.brightness;
    options.status = &std::cerr;
    options.calibration_reloader = &reloader;

    install_stop_handlers();
    const LoopSummary s =
        run_frame_loop(*source, tracker, session.calibration, *display, renderer, options, g_stop);

    const double tracked_pct =
        s.frames > 0 ? 100.0 * static_cast<double>(s.tracked) / static_cast<double>(s.frames) : 0.0;
    std::cerr << "ostd: stopped after " << s.frames << " frames in " << s.seconds << " s | tracked "
              << s.tracked << " (" << tracked_pct << " %) | latency p50 "
              << static_cast<double>(s.latency_p50_us) / 1000.0 << " ms p99 "
              << static_cast<double>(s.latency_p99_us) / 1000.0 << " ms | dropped " << s.dropped;
    if (!cfg.display.png.empty()) std::cerr << " | picture " << cfg.display.png.string();
    std::cerr << std::endl;
    return 0;
  } catch (const Error& e) {
    std::cerr << "ostd run: " << e.what() << std::endl;
  } catch (const cv::Exception& e) {
    std::cerr << "ostd run: OpenCV: " << e.what() << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "ostd run: " << e.what() << std::endl;
  }
  return 1;
}

}  // namespace ostd::app

#include "daemon/commands/bench_command.hpp"

#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <utility>

#include <opencv2/core.hpp>

#include "daemon/bench/accuracy_experiment.hpp"
#include "daemon/bench/independent_experiment.hpp"
#include "daemon/bench/render_benchmark.hpp"
#include "daemon/bench/tracking_benchmark.hpp"
#include "daemon/calibration/calibration_file.hpp"
#include "daemon/commands/soak_benchmark.hpp"
#include "daemon/common/error.hpp"
#include "daemon/runtime/session.hpp"

namespace ostd::commands {
namespace {

struct BenchArgs {
  std::filesystem::path config = runtime::default_config_path();
  std::filesystem::path plot;
  std::filesystem::path case_file;  // accuracy: the case whose markers are tracked
  bool quick = false;
  int frames = 255;
  int clutter_frames = 40;
};

// Runs `body`, turning the errors of a bad input into a message and exit status 1.
template <class F>
int guarded(const char* name, F body) {
  try {
    body();
    return 0;
  } catch (const Error& e) {
    std::cerr << "ostd bench " << name << ": " << e.what() << std::endl;
  } catch (const cv::Exception& e) {
    std::cerr << "ostd bench " << name << ": OpenCV: " << e.what() << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "ostd bench " << name << ": " << e.what() << std::endl;
  }
  return 1;
}

int bench_accuracy(const BenchArgs& args) {
  return guarded("accuracy", [&] {
    const config::Config cfg = runtime::load_config(args.config);
    const model::Calibration calibration = calibration::load_calibration(cfg.calibration_file);
    const config::Case case_file = runtime::load_case(
        args.case_file.empty() ? cfg.case_file : args.case_file, cfg.tracking.dictionary);
    const bench::ExperimentOptions options =
        bench::default_experiment(cfg, calibration, args.quick, case_file.markers);
    const std::vector<bench::ConditionResult> rows = bench::run_accuracy_experiment(options);
    bench::print_accuracy_table(std::cout, options, rows);
    // The choice of corner refinement is a matter of one marker's corners.
    if (options.layout.empty()) {
      std::cout << '\n';
      bench::print_refinement_table(
          std::cout, bench::compare_refinements(options, {"clean", "noise", "defocus"}));
      // Frames not from the simulator: unrelated poses and jumps, beside OpenCV.
      std::cout << '\n';
      std::vector<bench::IndependentResult> independent;
      for (const bench::IndependentSetup& setup :
           bench::standard_independent_setups(args.quick ? 30 : 150)) {
        independent.push_back(
            bench::run_independent(setup, cfg.tracking, tracking::tracker_options(cfg.tracking)));
      }
      bench::print_independent_table(std::cout, independent);
    }
    if (!args.plot.empty()) {
      bench::write_fig8_plot(args.plot, rows, "noise");
      std::cout << "\nFig. 8 plot (condition noise): " << args.plot.string() << '\n';
    }
    std::cout.flush();
  });
}

int bench_tracking(const BenchArgs& args) {
  return guarded("tracking", [&] {
    const config::Config cfg = runtime::load_config(args.config);
    const bench::TrackingBenchmarkOptions options =
        bench::default_tracking_benchmark(cfg, args.frames);
    bench::print_tracking_table(std::cout, options, bench::run_tracking_benchmark(options));
    std::cout << '\n';
    bench::print_clutter_table(std::cout,
                               bench::run_clutter_benchmark(options, args.clutter_frames));
    std::cout.flush();
  });
}

int bench_render(const BenchArgs& args) {
  return guarded("render", [&] {
    // The whole session, so that a case with a scan brings it, read and placed as the
    // daemon would.
    runtime::Session session = runtime::load_session(args.config);
    bench::RenderBenchmarkOptions options;
    options.frames = args.frames;
    options.surfaces = std::move(session.scene);
    options.case_scan = std::move(session.volume);
    if (!session.volume_summary.empty()) std::cout << session.volume_summary << '\n';
    if (args.quick) {
      options.displays = {{430, 240}, {1280, 720}};
      options.volume_sides = {64, 256};
    }
    const std::vector<bench::RenderRow> rows = bench::run_render_benchmark(options);
    bench::print_render_table(std::cout, rows);
    if (!args.plot.empty()) {
      bench::write_fig6_plot(args.plot, rows);
      std::cout << "\nFig. 6 plot: " << args.plot.string() << '\n';
    }
    std::cout.flush();
  });
}

int bench_soak(const SoakOptions& options) {
  return guarded("soak", [&] {
    print_soak_report(std::cout, run_soak_benchmark(options));
    std::cout.flush();
  });
}

}  // namespace

void add_bench_commands(CLI::App& app, int& status) {
  // The arguments outlive parse(): the callbacks run during it.
  auto args = std::make_shared<BenchArgs>();
  CLI::App* bench = app.add_subcommand("bench", "Accuracy and speed figures of the tracking");
  bench->require_subcommand(1);

  CLI::App* accuracy = bench->add_subcommand(
      "accuracy", "The paper's 5.4 error experiment on the simulated camera: table and plot");
  accuracy->add_option("--config", args->config, "Configuration file")->capture_default_str();
  accuracy->add_option("--plot", args->plot, "Write the Fig. 8 plot to this PNG file");
  accuracy->add_flag("--quick", args->quick, "2 frames per table position instead of 15");
  accuracy->add_option("--case", args->case_file,
                       "Track this case's marker layout (default: the config's case)");
  accuracy->callback([args, &status] { status = bench_accuracy(*args); });

  CLI::App* speed = bench->add_subcommand(
      "tracking", "Per-stage tracking times against OpenCV's default ArUco and AprilTag 3");
  speed->add_option("--config", args->config, "Configuration file")->capture_default_str();
  speed->add_option("--frames", args->frames, "Frames per camera")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  speed
      ->add_option("--clutter-frames", args->clutter_frames,
                   "Cluttered frames per camera (the slow paths)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  speed->callback([args, &status] { status = bench_tracking(*args); });

  auto render_args = std::make_shared<BenchArgs>();
  render_args->frames = 20;
  CLI::App* render = bench->add_subcommand(
      "render", "The paper's Fig. 6: frames per second against volume size and display size");
  render->add_option("--config", render_args->config, "Configuration file (its case's surfaces)")
      ->capture_default_str();
  render->add_option("--frames", render_args->frames, "Frames timed per configuration")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  render->add_option("--plot", render_args->plot, "Write the Fig. 6 plot to this PNG file");
  render->add_flag("--quick", render_args->quick, "Two displays and two volume sizes only");
  render->callback([render_args, &status] { status = bench_render(*render_args); });

  // Its own options: its --frames default differs from `tracking`'s.
  auto soak_args = std::make_shared<SoakOptions>();
  soak_args->config = runtime::default_config_path();
  CLI::App* soak = bench->add_subcommand(
      "soak", "The pipeline of ostd run on the looping sim: camera, unpaced: RSS over time");
  soak->add_option("--config", soak_args->config, "Configuration file")->capture_default_str();
  soak->add_option("--frames", soak_args->frames, "Frames to run")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  soak->add_option("--every", soak_args->every, "Sample the RSS every K frames")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  soak->callback([soak_args, &status] { status = bench_soak(*soak_args); });
}

}  // namespace ostd::commands

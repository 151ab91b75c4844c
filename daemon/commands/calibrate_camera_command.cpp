#include "daemon/commands/calibrate_camera_command.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/calibration/calibration_report.hpp"
#include "daemon/calibration/calibration_store.hpp"
#include "daemon/calibration/camera_calibration.hpp"
#include "daemon/capture/frame_source.hpp"
#include "daemon/common/error.hpp"

namespace ostd::commands {
namespace {

namespace fs = std::filesystem;
using calibration::BoardSpec;
using calibration::CameraCalibrationOptions;
using calibration::CameraCalibrationResult;
using calibration::DetectedView;

struct Args {
  std::string images;
  std::string input;
  int every = 1;
  int views = 40;
  std::string board;
  std::string out;
  std::string base;
  std::string import;
  std::string report;
  CameraCalibrationOptions options;
};

std::string fixed(double v, int decimals) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(decimals) << v;
  return out.str();
}

bool is_image_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

// Views gathered and their board found as they are read, so that a long --input run
// never holds more than one frame.
struct Gathered {
  std::vector<DetectedView> views;
  cv::Size size;
};

void add_view(Gathered& g, const std::string& name, const cv::Mat& gray, const BoardSpec& spec) {
  if (g.size.empty()) g.size = gray.size();
  if (gray.size() != g.size) {
    throw Error(name + ": the image is " + std::to_string(gray.cols) + "×" +
                std::to_string(gray.rows) + ", the views before it " +
                std::to_string(g.size.width) + "×" + std::to_string(g.size.height) +
                "; all views must come from one camera at one resolution");
  }
  g.views.push_back(calibration::detect_view({name, gray}, spec));
}

// The PNG and JPEG files of a folder in name order, as the images: source reads them.
Gathered gather_images(const fs::path& dir, const BoardSpec& spec) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(dir.string() + ": not a folder (--images)");
  std::vector<fs::path> files;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    if (is_image_file(e.path()) && e.is_regular_file(ec)) files.push_back(e.path());
  }
  if (ec) throw Error(dir.string() + ": cannot list the folder: " + ec.message());
  if (files.empty()) {
    throw Error(dir.string() + ": no image files (expected names ending in .png, .jpg or .jpeg)");
  }
  std::sort(files.begin(), files.end(),
            [](const fs::path& a, const fs::path& b) { return a.filename() < b.filename(); });
  Gathered g;
  for (const fs::path& f : files) {
    const cv::Mat gray = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
    const std::string name = f.filename().string();
    if (gray.empty()) {
      // One unreadable file should not cost the other views; it is named like any other
      // view that could not be used.
      g.views.push_back({name, std::nullopt, "cannot be decoded as an image"});
      continue;
    }
    add_view(g, name, gray, spec);
  }
  return g;
}

// Every `every`-th frame of a frame source, until `views` frames are taken or the source
// ends. The camera settings are [camera]'s defaults (640×480, YUYV, 30 fps for v4l2:).
Gathered gather_frames(const std::string& uri, int every, int views, const BoardSpec& spec) {
  config::CameraConfig camera;
  camera.source = uri;
  const std::unique_ptr<capture::FrameSource> source =
      capture::open_source(uri, camera, config::SimConfig{}, config::TrackingConfig{});
  Gathered g;
  for (uint64_t n = 0; static_cast<int>(g.views.size()) < views; ++n) {
    std::optional<capture::Frame> frame = source->next();
    if (!frame) break;
    if (n % static_cast<uint64_t>(every) != 0) continue;
    add_view(g, "frame " + std::to_string(frame->sequence), frame->gray, spec);
  }
  if (g.views.empty()) throw Error(source->describe() + ": the source gave no frames");
  return g;
}

void print_intrinsics(std::ostream& out, const model::Intrinsics& k, const model::Distortion& d,
                      const std::array<double, 9>* sd) {
  const auto value = [&](double v, int i, int decimals) {
    std::string s = fixed(v, decimals);
    if (sd != nullptr && (*sd)[i] > 0) s += " ± " + fixed((*sd)[i], decimals);
    return s;
  };
  out << "camera_matrix: fx " << value(k.fx, 0, 3) << ", fy " << value(k.fy, 1, 3) << ", cx "
      << value(k.cx, 2, 3) << ", cy " << value(k.cy, 3, 3) << ", skew " << fixed(k.skew, 4)
      << " (px)\n";
  out << "distortion_coefficients: k1 " << value(d.k1, 4, 5) << ", k2 " << value(d.k2, 5, 5)
      << ", p1 " << value(d.p1, 6, 5) << ", p2 " << value(d.p2, 7, 5) << ", k3 "
      << value(d.k3, 8, 5) << "\n";
}

void print_result(std::ostream& out, const CameraCalibrationResult& r, double max_rms) {
  out << "ostd calibrate camera: board " << r.board << ", " << r.image_width << "x"
      << r.image_height << ", " << r.views.size() << " views, " << r.used_views() << " used, "
      << r.views.size() - r.used_views() << " left out\n";
  for (const std::string& s : r.left_out()) out << "  left out: " << s << "\n";
  size_t width = 4;
  for (const auto& v : r.views) width = std::max(width, v.name.size());
  out << "  " << std::left << std::setw(static_cast<int>(width)) << "view" << std::right
      << "   RMS px  corners\n";
  for (const auto& v : r.views) {
    if (!v.used) continue;
    out << "  " << std::left << std::setw(static_cast<int>(width)) << v.name << std::right
        << std::setw(9) << fixed(v.rms_px, 3) << std::setw(9) << v.image_points.size() << "\n";
  }
  out << "RMS reprojection error: " << fixed(r.rms_px, 3) << " px (limit " << fixed(max_rms, 3)
      << " px)\n";
  print_intrinsics(out, r.intrinsics, r.distortion, &r.std_dev);
}

model::Calibration base_calibration(const std::string& base) {
  // Without --base the eye/display part is the neutral one: identity T_eye_cam, scale 1,
  // the paper's 430×240 microdisplay (model::Calibration's defaults).
  return base.empty() ? model::Calibration{} : calibration::load_calibration(base);
}

fs::path report_path(const Args& a) {
  if (!a.report.empty()) return a.report;
  fs::path p = a.out;
  return p.replace_extension(".report.png");
}

int import_command(const Args& a) {
  const calibration::ImportedIntrinsics imported = calibration::import_intrinsics(a.import);
  model::Calibration c = base_calibration(a.base);
  c.camera = imported.intrinsics;
  c.distortion = imported.distortion;
  c.image_width = imported.image_width;
  c.image_height = imported.image_height;
  calibration::commit_calibration(
      a.out, c, imported.format == "OpenCV" ? "camera-import-opencv" : "camera-import-ros");
  std::cout << "ostd calibrate camera: imported " << a.import << " (" << imported.format << "), "
            << imported.image_width << "x" << imported.image_height << "\n";
  print_intrinsics(std::cout, imported.intrinsics, imported.distortion, nullptr);
  std::cout << "wrote " << a.out << " (eye/display part from "
            << (a.base.empty() ? std::string("the defaults") : a.base) << ")" << std::endl;
  return 0;
}

int calibrate_command(const Args& a) {
  const BoardSpec spec = calibration::parse_board_spec(a.board);
  // The base is read before any view, so that a wrong --base fails in a second, not after
  // the whole board detection.
  model::Calibration c = base_calibration(a.base);
  const Gathered g = a.images.empty() ? gather_frames(a.input, a.every, a.views, spec)
                                      : gather_images(a.images, spec);
  const fs::path report = report_path(a);
  CameraCalibrationResult r;
  try {
    r = calibration::calibrate_camera(g.views, g.size, spec, a.options);
  } catch (const calibration::CalibrationRefused& refused) {
    // The numbers and the picture are what tell the person which views to retake.
    print_result(std::cout, refused.result(), a.options.max_rms_px);
    calibration::write_report_png(report, calibration::camera_calibration_report(
                                              refused.result(), a.options.max_rms_px, true));
    std::cout << "wrote the report " << report.string() << "; nothing else written" << std::endl;
    throw;
  }
  print_result(std::cout, r, a.options.max_rms_px);
  c.camera = r.intrinsics;
  c.distortion = r.distortion;
  c.image_width = r.image_width;
  c.image_height = r.image_height;
  calibration::commit_calibration(a.out, c,
                                  spec.kind == calibration::BoardKind::kCheckerboard
                                      ? "camera-zhang-checkerboard"
                                      : "camera-zhang-charuco",
                                  r.rms_px);
  calibration::write_report_png(
      report, calibration::camera_calibration_report(r, a.options.max_rms_px, false));
  std::cout << "wrote " << a.out << " (eye/display part from "
            << (a.base.empty() ? std::string("the defaults") : a.base) << ") and the report "
            << report.string() << std::endl;
  return 0;
}

}  // namespace

void add_calibrate_camera_command(CLI::App& calibrate, int& status) {
  // The options' storage must outlive this function: the callback owns it.
  auto args = std::make_shared<Args>();
  CLI::App* sub = calibrate.add_subcommand(
      "camera",
      "Calibrate the tracking camera's intrinsics and lens distortion from views of a "
      "checkerboard or ChArUco board (Zhang's method), or import them from OpenCV or ROS");
  CLI::Option* images =
      sub->add_option("--images", args->images,
                      "Folder of views (.png, .jpg, .jpeg, in name order), one board each");
  CLI::Option* input =
      sub->add_option("--input", args->input,
                      "Frame source instead of --images (v4l2:/dev/videoN, images:DIR, "
                      "video:FILE); v4l2 runs at 640x480 YUYV 30 fps")
          ->excludes(images);
  sub->add_option("--every", args->every,
                  "With --input: take every Nth frame (e.g. 15 on a 30 fps camera is two "
                  "views a second, time to move the board)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--views", args->views,
                  "With --input: stop after taking N frames (or at the end of the source)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  CLI::Option* board = sub->add_option(
      "--board", args->board,
      "checkerboard:COLSxROWS:SQUARE_MM (inner corners) or "
      "charuco:COLSxROWS:SQUARE_MM:MARKER_MM:DICT (squares), e.g. checkerboard:9x6:25, "
      "charuco:7x5:30:22:DICT_4X4_50");
  sub->add_option("--out", args->out, "Calibration file to write (replaced atomically)")
      ->required();
  sub->add_option("--base", args->base,
                  "Existing calibration whose eye/display part (T_eye_cam, scale_factor, "
                  "display size, display_projection) is kept; default: identity T_eye_cam, "
                  "scale 1 and the paper's 430x240 display");
  sub->add_option("--min-views", args->options.min_views,
                  "Refuse with fewer views that show the board")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  sub->add_option("--max-rms", args->options.max_rms_px,
                  "Refuse when the RMS reprojection error is above this, px")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_flag("--fix-aspect-ratio", args->options.fix_aspect_ratio,
                "Hold fx/fy at 1 (square pixels); only fy is estimated");
  sub->add_flag("--zero-tangent-dist", args->options.zero_tangent_dist,
                "Hold the tangential distortion p1, p2 at 0");
  sub->add_flag("--fix-principal-point", args->options.fix_principal_point,
                "Hold the principal point at the image centre ((w-1)/2, (h-1)/2)");
  sub->add_option("--import", args->import,
                  "Instead of calibrating, import intrinsics from an OpenCV file "
                  "(camera_matrix, distortion_coefficients, image_width, image_height) or a "
                  "ROS camera_info YAML into --out")
      ->excludes(images)
      ->excludes(input)
      ->excludes(board);
  sub->add_option("--report", args->report,
                  "Report picture to write (PNG); default: next to --out, <out stem>.report.png");

  sub->callback([args, &status] {
    const Args& a = *args;
    if (a.import.empty()) {
      // Checked here rather than with ->required() because --import needs neither.
      if (a.images.empty() && a.input.empty()) {
        throw CLI::RequiredError("--images or --input (or --import)");
      }
      if (a.board.empty()) throw CLI::RequiredError("--board");
    }
    try {
      status = a.import.empty() ? calibrate_command(a) : import_command(a);
      return;
    } catch (const std::exception& e) {
      std::cerr << "ostd calibrate camera: " << e.what() << std::endl;
    }
    status = 1;
  });
}

}  // namespace ostd::commands

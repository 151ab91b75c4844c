#pragma once
// The picture every calibration leaves behind for a person to look at: the image area with
// each view's points and their residual vectors (magnified, the factor written on it), a
// bar chart of the per-view errors with the overall RMS and the limit, and the views that
// were left out marked in red. It knows nothing of boards or cameras: any calibration
// that has points with residuals, grouped into views, can draw one.
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

namespace ostd::calibration {

struct ReportPoint {
  cv::Point2f point;     // where it was measured, pixels of the image area
  cv::Point2f residual;  // measured − predicted by the calibration, pixels
};

struct ReportView {
  std::string name;
  bool used = true;             // false: left out, drawn as a red mark with its reason
  std::string left_out_reason;  // e.g. "board not found"
  double error_px = 0.0;        // the view's RMS error (used views)
  std::vector<ReportPoint> points;
};

struct CalibrationReport {
  std::string title;    // first line, e.g. "ostd calibrate camera  checkerboard:9x6:25"
  cv::Size image_size;  // the area the points live in (camera image, display)
  std::vector<ReportView> views;
  double rms_px = 0.0;             // overall RMS, drawn as a line across the chart
  double limit_px = 0.0;           // the refusal threshold, drawn when > 0
  bool refused = false;            // the result was refused: said in the title band
  double residual_scale = 50.0;    // residual vectors are drawn this many times longer
  std::vector<std::string> notes;  // further lines of text under the chart (K, distortion…)
};

// Where each part of the picture goes; the tests and report_png use the same numbers.
struct ReportLayout {
  cv::Size canvas;
  cv::Rect image_area;  // the image, scaled by image_scale
  double image_scale = 1.0;
  cv::Rect chart_area;  // the per-view error bars
  int notes_top = 0;    // first text line under the chart

  // A point of the image area → canvas pixel.
  cv::Point2d to_canvas(const cv::Point2f& p) const {
    return {image_area.x + (p.x + 0.5) * image_scale - 0.5,
            image_area.y + (p.y + 0.5) * image_scale - 0.5};
  }
};

// Background colours (BGR), so that a test can tell drawing from empty space.
inline const cv::Scalar kReportBackground(40, 40, 40);
inline const cv::Scalar kReportImageBackground(0, 0, 0);

ReportLayout report_layout(const CalibrationReport& report);

// The picture, 8-bit BGR, report_layout(report).canvas in size.
cv::Mat render_report(const CalibrationReport& report);

// Renders and writes it as PNG, atomically (a temporary file renamed over `path`), so a
// viewer never shows half a picture. Throws ostd::Error naming the file.
void write_report_png(const std::filesystem::path& path, const CalibrationReport& report);

}  // namespace ostd::calibration

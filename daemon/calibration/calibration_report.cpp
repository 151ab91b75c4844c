#include "daemon/calibration/calibration_report.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <system_error>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "daemon/common/error.hpp"

namespace ostd::calibration {

namespace {

constexpr int kMargin = 20;
constexpr int kTitleBand = 64;     // two lines of title and summary
constexpr int kChartHeight = 200;  // bars plus their labels
constexpr int kLineHeight = 18;
constexpr int kMinWidth = 720;
// An image wider than this is scaled down so the report stays a size a screen shows whole.
constexpr int kMaxImageWidth = 960;
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kFontScale = 0.45;

const cv::Scalar kText(230, 230, 230);
const cv::Scalar kDim(150, 150, 150);
const cv::Scalar kRed(60, 60, 235);
const cv::Scalar kGreen(90, 200, 90);

std::string fixed(double v, int decimals) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(decimals) << v;
  return out.str();
}

// Distinct, bright colours for consecutive views: hues spaced by the golden angle, so
// neighbours in the list never look alike however many views there are.
cv::Scalar view_colour(size_t i) {
  const double hue = std::fmod(static_cast<double>(i) * 137.508, 360.0);
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(hue / 2.0, 200, 255)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
  return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

void text(cv::Mat& img, const std::string& s, cv::Point at, const cv::Scalar& colour,
          double scale = kFontScale) {
  cv::putText(img, s, at, kFont, scale, colour, 1, cv::LINE_AA);
}

cv::Point rounded(const cv::Point2d& p) {
  return {static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y))};
}

// Dashes along a horizontal line, for reference levels that must not read as bars.
void dashed_line(cv::Mat& img, int x0, int x1, int y, const cv::Scalar& colour) {
  for (int x = x0; x < x1; x += 10) cv::line(img, {x, y}, {std::min(x + 6, x1), y}, colour, 1);
}

void draw_image_area(cv::Mat& img, const CalibrationReport& r, const ReportLayout& l) {
  cv::rectangle(img, l.image_area, kReportImageBackground, cv::FILLED);
  cv::rectangle(img, l.image_area, kDim, 1);
  const double magnify = r.residual_scale * l.image_scale;
  for (size_t i = 0; i < r.views.size(); ++i) {
    const ReportView& v = r.views[i];
    if (!v.used) continue;
    const cv::Scalar colour = view_colour(i);
    for (const ReportPoint& p : v.points) {
      const cv::Point2d at = l.to_canvas(p.point);
      const cv::Point2d tip = at + cv::Point2d(p.residual.x, p.residual.y) * magnify;
      cv::line(img, rounded(at), rounded(tip), colour, 1, cv::LINE_AA);
      cv::circle(img, rounded(at), 1, colour, cv::FILLED);
    }
  }
  // The scale bar: how long a residual of 1 px is drawn.
  const int bar = std::max(1, static_cast<int>(std::lround(magnify)));
  const int y = l.image_area.y + l.image_area.height - 12;
  const int x = l.image_area.x + 10;
  cv::line(img, {x, y}, {x + bar, y}, kText, 2);
  text(img, "residuals drawn x" + fixed(r.residual_scale, 0) + ": this bar is a 1 px residual",
       {x + bar + 8, y + 4}, kText);
}

void draw_chart(cv::Mat& img, const CalibrationReport& r, const ReportLayout& l) {
  const cv::Rect c = l.chart_area;
  // Leaves room above the bars for the title and below them for the view numbers.
  const int top = c.y + 22, bottom = c.y + c.height - 34;
  // The reference lines' labels go in a column right of the bars, where no bar hides them.
  const int left = c.x + 50, right = c.x + c.width - 120;
  text(img, "error per view (RMS px)", {c.x, c.y + 12}, kText);
  double y_max = r.rms_px;
  for (const ReportView& v : r.views) {
    if (v.used) y_max = std::max(y_max, v.error_px);
  }
  // The limit is drawn only when it is on the chart's scale; one far above every bar
  // would squash them into a line.
  const bool limit_on_chart = r.limit_px > 0 && r.limit_px <= 2.0 * y_max;
  if (limit_on_chart) y_max = std::max(y_max, r.limit_px);
  y_max = y_max > 0 ? 1.15 * y_max : 1.0;
  const auto y_of = [&](double e) {
    return static_cast<int>(std::lround(bottom - (bottom - top) * e / y_max));
  };
  cv::line(img, {left, bottom}, {right, bottom}, kDim, 1);
  cv::line(img, {left, top}, {left, bottom}, kDim, 1);
  text(img, fixed(y_max, 2), {c.x, top + 5}, kDim, 0.4);
  text(img, "0", {c.x + 30, bottom + 4}, kDim, 0.4);

  const int n = std::max<int>(1, static_cast<int>(r.views.size()));
  const double slot = static_cast<double>(right - left - 4) / n;
  const int bar_w = std::max(1, static_cast<int>(slot * 0.7));
  const int label_every = std::max(1, static_cast<int>(std::ceil(22.0 / slot)));
  for (size_t i = 0; i < r.views.size(); ++i) {
    const ReportView& v = r.views[i];
    const int x0 = left + 4 + static_cast<int>(i * slot);
    const int xc = x0 + bar_w / 2;
    if (v.used) {
      cv::rectangle(img, {x0, y_of(v.error_px)}, {x0 + bar_w, bottom - 1}, view_colour(i),
                    cv::FILLED);
    } else {
      // A left-out view has no error to plot; a red cross where its bar would stand.
      const int s = std::clamp(bar_w / 2, 3, 7);
      cv::line(img, {xc - s, bottom - 2 - 2 * s}, {xc + s, bottom - 2}, kRed, 2, cv::LINE_AA);
      cv::line(img, {xc - s, bottom - 2}, {xc + s, bottom - 2 - 2 * s}, kRed, 2, cv::LINE_AA);
    }
    if (i % label_every == 0 || !v.used) {
      text(img, std::to_string(i), {xc - 6, bottom + 16}, v.used ? kDim : kRed, 0.38);
    }
  }
  const int y_rms = y_of(r.rms_px);
  dashed_line(img, left, right, y_rms, kGreen);
  text(img, "RMS " + fixed(r.rms_px, 3) + " px", {right + 6, y_rms + 4}, kGreen);
  if (limit_on_chart) {
    const int y_limit = y_of(r.limit_px);
    dashed_line(img, left, right, y_limit, kRed);
    text(img, "limit " + fixed(r.limit_px, 2) + " px", {right + 6, y_limit + 4}, kRed);
  }
  text(img, "views (number = input order; red x = left out)", {left, bottom + 32}, kDim, 0.4);
}

}  // namespace

ReportLayout report_layout(const CalibrationReport& r) {
  ReportLayout l;
  const int w = std::max(1, r.image_size.width), h = std::max(1, r.image_size.height);
  l.image_scale = w > kMaxImageWidth ? static_cast<double>(kMaxImageWidth) / w : 1.0;
  const int iw = static_cast<int>(std::lround(w * l.image_scale));
  const int ih = static_cast<int>(std::lround(h * l.image_scale));
  const int width = std::max(kMinWidth, iw + 2 * kMargin);
  l.image_area = cv::Rect(kMargin, kTitleBand, iw, ih);
  l.chart_area = cv::Rect(kMargin, kTitleBand + ih + kMargin, width - 2 * kMargin, kChartHeight);
  l.notes_top = l.chart_area.y + l.chart_area.height + kLineHeight;
  size_t lines = r.notes.size();
  for (const ReportView& v : r.views) lines += v.used ? 0 : 1;
  l.canvas = cv::Size(width, l.notes_top + static_cast<int>(lines) * kLineHeight + kMargin);
  return l;
}

cv::Mat render_report(const CalibrationReport& r) {
  const ReportLayout l = report_layout(r);
  cv::Mat img(l.canvas, CV_8UC3, kReportBackground);
  text(img, r.title, {kMargin, 24}, kText, 0.55);
  int used = 0;
  for (const ReportView& v : r.views) used += v.used ? 1 : 0;
  std::string summary = "RMS " + fixed(r.rms_px, 3) + " px over " + std::to_string(used) +
                        " views, " + std::to_string(r.views.size() - used) + " left out";
  if (r.limit_px > 0) summary += "; limit " + fixed(r.limit_px, 2) + " px";
  text(img, summary, {kMargin, 48}, r.refused ? kRed : kGreen);
  if (r.refused) {
    text(img, "REFUSED", {l.canvas.width - kMargin - 80, 48}, kRed, 0.55);
  }
  draw_image_area(img, r, l);
  draw_chart(img, r, l);
  int y = l.notes_top;
  for (size_t i = 0; i < r.views.size(); ++i) {
    const ReportView& v = r.views[i];
    if (v.used) continue;
    text(img, "left out: " + std::to_string(i) + " " + v.name + " (" + v.left_out_reason + ")",
         {kMargin, y}, kRed);
    y += kLineHeight;
  }
  for (const std::string& note : r.notes) {
    text(img, note, {kMargin, y}, kText);
    y += kLineHeight;
  }
  return img;
}

void write_report_png(const std::filesystem::path& path, const CalibrationReport& report) {
  const cv::Mat img = render_report(report);
  std::vector<uchar> png;
  if (!cv::imencode(".png", img, png)) throw Error(path.string() + ": cannot encode the PNG");
  const std::filesystem::path dir = path.parent_path().empty() ? "." : path.parent_path();
  const std::filesystem::path tmp = dir / ("." + path.filename().string() + ".tmp");
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
    out.close();
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw Error(path.string() + ": cannot write the report (is the folder there and writable?)");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw Error(path.string() + ": cannot write the report: " + ec.message());
}

}  // namespace ostd::calibration

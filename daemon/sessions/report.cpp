#include "daemon/sessions/report.hpp"

#include <cairo-pdf.h>
#include <cairo.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>

#include <nlohmann/json.hpp>

#include "daemon/common/error.hpp"

namespace ostd::sessions {
namespace {

bool drawn(BodyState s) {
  return s == BodyState::kTracking || s == BodyState::kLowConfidence;
}

}  // namespace

SessionFigures session_figures(const RecordedSession& session) {
  SessionFigures f;
  f.frames = session.frames.size();
  if (session.frames.empty()) return f;
  const double last_dt = static_cast<double>(median_frame_interval_us(session)) * 1e-6;
  const int64_t t0 = session.frames.front().t_capture_us;
  bool alarm = false;
  for (std::size_t i = 0; i < session.frames.size(); ++i) {
    const FrameSample& s = session.frames[i];
    const double dt =
        i + 1 < session.frames.size()
            ? static_cast<double>(session.frames[i + 1].t_capture_us - s.t_capture_us) * 1e-6
            : last_dt;
    f.duration_s += dt;
    if (!drawn(s.jaw.state)) f.jaw_lost_s += dt;
    if (s.jaw.state == BodyState::kLowConfidence) f.jaw_low_confidence_s += dt;
    if (!drawn(s.tool.state)) f.tool_lost_s += dt;
    if (!s.guidance) {
      alarm = false;
      continue;
    }
    const GuidanceSample& g = *s.guidance;
    // The figures are the tip's; a frame without it has only the alarm's state.
    if (s.tip_case_mm && (!f.closest_nerve_mm || g.nerve_mm < *f.closest_nerve_mm)) {
      f.closest_nerve_mm = g.nerve_mm;
      f.closest_nerve_at_s = static_cast<double>(s.t_capture_us - t0) * 1e-6;
    }
    if (g.alarm) f.within_margin_s += dt;
    if (g.alarm && !alarm) ++f.alarms;
    alarm = g.alarm;
  }
  return f;
}

namespace {

struct Series {
  std::vector<double> t, v;
};

// One quantity of the guidance over the session; frames without guidance leave a gap.
Series guidance_series(const RecordedSession& session,
                       const std::function<double(const GuidanceSample&)>& get) {
  Series s;
  if (session.frames.empty()) return s;
  const int64_t t0 = session.frames.front().t_capture_us;
  for (const FrameSample& f : session.frames) {
    s.t.push_back(static_cast<double>(f.t_capture_us - t0) * 1e-6);
    s.v.push_back(f.guidance && f.tip_case_mm ? get(*f.guidance) : std::nan(""));
  }
  return s;
}

struct Box {
  double x, y, w, h;
};

void text(cairo_t* cr, double x, double y, const std::string& s, double size, bool bold = false) {
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL,
                         bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_move_to(cr, x, y);
  cairo_show_text(cr, s.c_str());
}

void text_right(cairo_t* cr, double x, double y, const std::string& s, double size) {
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  cairo_move_to(cr, x - e.x_advance, y);
  cairo_show_text(cr, s.c_str());
}

std::string fixed(double v, int decimals) {
  std::array<char, 32> b{};
  std::snprintf(b.data(), b.size(), "%.*f", decimals, v);
  return b.data();
}

// A tick step of 1, 2 or 5 times a power of ten giving about `n` ticks over `range`.
double nice_step(double range, int n) {
  const double raw = range / std::max(1, n);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * p) return m * p;
  return 10 * p;
}

// A line plot of `s` in `box`, with a dashed horizontal line at `threshold` (and the
// samples below it in red when `below_is_bad`). The axis ends at `cap` at most, the
// samples above it drawn along the top: what matters of a distance is how near it came.
void plot(cairo_t* cr, const Box& box, const std::string& title, const Series& s, double t_end,
          std::optional<double> threshold = std::nullopt, bool below_is_bad = false,
          double cap = INFINITY) {
  double lo = INFINITY, hi = -INFINITY;
  for (double v : s.v)
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (threshold) lo = std::min(lo, *threshold), hi = std::max(hi, *threshold);
  hi = std::min(hi, std::max(cap, lo + 1e-3));
  if (!std::isfinite(lo)) lo = 0, hi = 1;
  if (hi - lo < 1e-6) lo -= 0.5, hi += 0.5;
  const double step = nice_step(hi - lo, 4);
  lo = std::floor(lo / step) * step;
  hi = std::ceil(hi / step) * step;
  const double left = box.x + 38, right = box.x + box.w - 6, top = box.y + 16,
               bottom = box.y + box.h - 16;
  const auto X = [&](double t) { return left + (right - left) * t / std::max(t_end, 1e-9); };
  const auto Y = [&](double v) {
    return bottom - (bottom - top) * (std::clamp(v, lo, hi) - lo) / (hi - lo);
  };

  cairo_set_source_rgb(cr, 0, 0, 0);
  text(cr, box.x, box.y + 10, title, 9, true);
  cairo_set_line_width(cr, 0.4);
  cairo_set_source_rgb(cr, 0.75, 0.75, 0.75);
  for (double v = lo; v <= hi + step / 2; v += step) {
    cairo_move_to(cr, left, Y(v));
    cairo_line_to(cr, right, Y(v));
  }
  cairo_stroke(cr);
  cairo_set_source_rgb(cr, 0, 0, 0);
  for (double v = lo; v <= hi + step / 2; v += step)
    text_right(cr, left - 3, Y(v) + 3, fixed(v, step < 1 ? 1 : 0), 7);
  const double t_step = nice_step(t_end, 8);
  for (double t = 0; t <= t_end + t_step / 2; t += t_step) {
    text(cr, X(t) - 4, bottom + 10, fixed(t, t_step < 1 ? 1 : 0), 7);
  }
  text(cr, box.x, bottom + 10, "time, s", 7);
  cairo_rectangle(cr, left, top, right - left, bottom - top);
  cairo_set_line_width(cr, 0.6);
  cairo_stroke(cr);

  if (threshold) {
    const double dash[] = {3, 2};
    cairo_set_dash(cr, dash, 2, 0);
    cairo_set_source_rgb(cr, 0.85, 0.1, 0.1);
    cairo_move_to(cr, left, Y(*threshold));
    cairo_line_to(cr, right, Y(*threshold));
    cairo_stroke(cr);
    cairo_set_dash(cr, nullptr, 0, 0);
  }
  cairo_set_line_width(cr, 1.0);
  bool down = false;
  for (std::size_t i = 0; i < s.t.size(); ++i) {
    if (!std::isfinite(s.v[i])) {
      if (down) cairo_stroke(cr);
      down = false;
      continue;
    }
    const bool bad = below_is_bad && threshold && s.v[i] < *threshold;
    if (down && i > 0) {
      cairo_line_to(cr, X(s.t[i]), Y(s.v[i]));
      cairo_stroke(cr);
    }
    bad ? cairo_set_source_rgb(cr, 0.85, 0.1, 0.1) : cairo_set_source_rgb(cr, 0.1, 0.3, 0.75);
    cairo_move_to(cr, X(s.t[i]), Y(s.v[i]));
    down = true;
  }
  if (down) cairo_new_path(cr);
}

// Two bands of the tracking state over time: the case (jaw) and the handpiece.
void state_strip(cairo_t* cr, const Box& box, const RecordedSession& session, double t_end) {
  const double left = box.x + 38, right = box.x + box.w - 6;
  cairo_set_source_rgb(cr, 0, 0, 0);
  text(cr, box.x, box.y + 10, "Tracking (green: tracked, amber: unsure, red: lost)", 9, true);
  const int64_t t0 = session.frames.empty() ? 0 : session.frames.front().t_capture_us;
  for (int row = 0; row < 2; ++row) {
    const double y = box.y + 16 + row * 14;
    cairo_set_source_rgb(cr, 0, 0, 0);
    text_right(cr, left - 3, y + 9, row == 0 ? "jaw" : "drill", 7);
    for (std::size_t i = 0; i < session.frames.size(); ++i) {
      const FrameSample& f = session.frames[i];
      const double t = static_cast<double>(f.t_capture_us - t0) * 1e-6;
      const double t_next =
          i + 1 < session.frames.size()
              ? static_cast<double>(session.frames[i + 1].t_capture_us - t0) * 1e-6
              : t_end;
      const BodyState s = row == 0 ? f.jaw.state : f.tool.state;
      if (s == BodyState::kTracking)
        cairo_set_source_rgb(cr, 0.2, 0.7, 0.3);
      else if (s == BodyState::kLowConfidence)
        cairo_set_source_rgb(cr, 1.0, 0.75, 0.0);
      else
        cairo_set_source_rgb(cr, 0.85, 0.1, 0.1);
      const double x0 = left + (right - left) * t / std::max(t_end, 1e-9);
      const double x1 = left + (right - left) * t_next / std::max(t_end, 1e-9);
      cairo_rectangle(cr, x0, y, std::max(x1 - x0, 0.3), 10);
      cairo_fill(cr);
    }
  }
}

struct Row {
  std::string name, value, unit;
};

std::vector<Row> figure_rows(const ReportInput& in) {
  const SessionFigures& f = in.figures;
  std::vector<Row> rows;
  if (in.hole) {
    rows.push_back({"entry deviation", fixed(in.hole->entry_deviation_mm, 2), "mm"});
    rows.push_back({"apex deviation", fixed(in.hole->apex_deviation_mm, 2), "mm"});
    rows.push_back({"angular deviation", fixed(in.hole->angle_deviation_deg, 1), "deg"});
    rows.push_back({"depth error", fixed(in.hole->depth_error_mm, 2), "mm"});
  } else {
    rows.push_back({"hole", "not drilled", ""});
  }
  if (f.closest_nerve_mm) {
    rows.push_back({"closest to the nerve", fixed(*f.closest_nerve_mm, 2), "mm"});
    rows.push_back({"  at", fixed(f.closest_nerve_at_s, 1), "s"});
  }
  rows.push_back({"safety margin", fixed(in.safety_margin_mm, 1), "mm"});
  rows.push_back({"time within the margin", fixed(f.within_margin_s, 2), "s"});
  rows.push_back({"alarms", std::to_string(f.alarms), ""});
  rows.push_back({"duration", fixed(f.duration_s, 1), "s"});
  rows.push_back({"frames", std::to_string(f.frames), ""});
  rows.push_back({"jaw not tracked", fixed(f.jaw_lost_s, 1), "s"});
  rows.push_back({"jaw tracked unsure", fixed(f.jaw_low_confidence_s, 1), "s"});
  rows.push_back({"drill not tracked", fixed(f.tool_lost_s, 1), "s"});
  return rows;
}

void draw_page(cairo_t* cr, const ReportInput& in) {
  const RecordedSession& session = *in.session;
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  cairo_set_source_rgb(cr, 0, 0, 0);
  text(cr, 40, 50, "Drilling session report", 18, true);
  const auto started = session.info_value(kInfoStartedUtc).value_or("?");
  text(cr, 40, 70,
       "Trainee: " + (in.trainee.empty() ? std::string("(not given)") : in.trainee) +
           "    Case: " + in.case_name,
       10);
  text(cr, 40, 84,
       "Recorded " + started + "    Calibration " +
           session.info_value(kInfoCalibrationId).value_or("?") + "    " +
           session.file.filename().string(),
       8);
  const std::vector<Row> rows = figure_rows(in);
  double y = 108;
  // Two columns, the first one the longer when the rows are odd in number.
  const std::size_t per_column = (rows.size() + 1) / 2;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double x = i < per_column ? 40 : 310;
    const double yy = y + 14.0 * static_cast<double>(i % per_column);
    text(cr, x, yy, rows[i].name, 9);
    text_right(cr, x + 200, yy, rows[i].value, 9);
    text(cr, x + 205, yy, rows[i].unit, 9);
  }
  y += 14.0 * static_cast<double>(per_column) + 10;
  const double t_end = std::max(in.figures.duration_s, 1e-3);
  const double h = 118;
  plot(cr, {40, y, 515, h}, "Entry offset from the planned axis (mm)",
       guidance_series(session, [](const GuidanceSample& g) { return g.entry_offset_mm; }), t_end);
  y += h + 4;
  plot(cr, {40, y, 515, h}, "Angle to the planned axis (deg)",
       guidance_series(session, [](const GuidanceSample& g) { return g.angle_deg; }), t_end);
  y += h + 4;
  plot(cr, {40, y, 515, h}, "Depth remaining to the apex (mm)",
       guidance_series(session, [](const GuidanceSample& g) { return g.depth_remaining_mm; }),
       t_end, 0.0);
  y += h + 4;
  // Up to five margins: the approach, not the handpiece's way in from the tray.
  const double nerve_cap = 5 * in.safety_margin_mm;
  plot(cr, {40, y, 515, h},
       "Drill tip to the nerve (mm, up to " + fixed(nerve_cap, 0) + "; dashed: the safety margin)",
       guidance_series(session, [](const GuidanceSample& g) { return g.nerve_mm; }), t_end,
       in.safety_margin_mm, true, nerve_cap);
  y += h + 4;
  state_strip(cr, {40, y, 515, 48}, session, t_end);
}

std::filesystem::path beside(const std::filesystem::path& out, const std::string& suffix) {
  std::filesystem::path p = out;
  p.replace_extension();
  return p.string() + suffix;
}

void write_text(const std::filesystem::path& file, const std::string& content) {
  const std::filesystem::path tmp = file.string() + ".tmp";
  {
    std::ofstream o(tmp);
    o << content;
    if (!o) throw Error(file.string() + ": cannot write");
  }
  std::filesystem::rename(tmp, file);
}

void write_figures(const ReportInput& in, const std::filesystem::path& out) {
  const std::vector<Row> rows = figure_rows(in);
  std::string csv = "figure,value,unit\n";
  for (const Row& r : rows) {
    std::string name = r.name;
    name.erase(0, name.find_first_not_of(' '));
    if (name == "at") name = "closest to the nerve at";
    csv += name + "," + r.value + "," + r.unit + "\n";
  }
  write_text(beside(out, ".csv"), csv);

  nlohmann::json j;
  j["session"] = in.session->file.string();
  j["trainee"] = in.trainee;
  j["case"] = in.case_name;
  j["safety_margin_mm"] = in.safety_margin_mm;
  const SessionFigures& f = in.figures;
  j["frames"] = f.frames;
  j["duration_s"] = f.duration_s;
  j["jaw_lost_s"] = f.jaw_lost_s;
  j["jaw_low_confidence_s"] = f.jaw_low_confidence_s;
  j["tool_lost_s"] = f.tool_lost_s;
  j["closest_nerve_mm"] = f.closest_nerve_mm ? nlohmann::json(*f.closest_nerve_mm) : nullptr;
  j["closest_nerve_at_s"] = f.closest_nerve_at_s;
  j["within_margin_s"] = f.within_margin_s;
  j["alarms"] = f.alarms;
  if (in.hole) {
    j["hole"] = {{"entry_deviation_mm", in.hole->entry_deviation_mm},
                 {"apex_deviation_mm", in.hole->apex_deviation_mm},
                 {"angle_deviation_deg", in.hole->angle_deviation_deg},
                 {"depth_error_mm", in.hole->depth_error_mm}};
  } else {
    j["hole"] = nullptr;
  }
  write_text(beside(out, ".json"), j.dump(2) + "\n");

  std::string frames =
      "frame,t_s,jaw_state,tool_state,entry_offset_mm,angle_deg,depth_remaining_mm,nerve_mm,"
      "alarm\n";
  const int64_t t0 = in.session->frames.empty() ? 0 : in.session->frames.front().t_capture_us;
  for (const FrameSample& s : in.session->frames) {
    frames += std::to_string(s.frame) + "," +
              fixed(static_cast<double>(s.t_capture_us - t0) * 1e-6, 4) + "," +
              std::string(to_string(s.jaw.state)) + "," + std::string(to_string(s.tool.state));
    if (s.guidance && !s.tip_case_mm) {
      frames += std::string(",,,,,") + (s.guidance->alarm ? "1" : "0") + "\n";
    } else if (s.guidance) {
      const GuidanceSample& g = *s.guidance;
      frames += "," + fixed(g.entry_offset_mm, 3) + "," + fixed(g.angle_deg, 3) + "," +
                fixed(g.depth_remaining_mm, 3) + "," + fixed(g.nerve_mm, 3) + "," +
                (g.alarm ? "1" : "0") + "\n";
    } else {
      frames += ",,,,,\n";
    }
  }
  write_text(beside(out, "-frames.csv"), frames);
}

}  // namespace

void write_report(const ReportInput& input, const std::filesystem::path& out) {
  if (input.session == nullptr) throw Error("write_report: no session");
  const std::string ext = out.extension().string();
  // A4 portrait in points; the PNG at 150 dpi.
  constexpr double kWidthPt = 595, kHeightPt = 842, kPngScale = 150.0 / 72.0;
  const std::filesystem::path tmp = out.string() + ".tmp";
  if (ext == ".pdf") {
    cairo_surface_t* surface = cairo_pdf_surface_create(tmp.c_str(), kWidthPt, kHeightPt);
    cairo_t* cr = cairo_create(surface);
    draw_page(cr, input);
    cairo_show_page(cr);
    cairo_destroy(cr);
    cairo_surface_finish(surface);
    const cairo_status_t status = cairo_surface_status(surface);
    cairo_surface_destroy(surface);
    if (status != CAIRO_STATUS_SUCCESS)
      throw Error(out.string() + ": cannot write the report: " + cairo_status_to_string(status));
  } else if (ext == ".png") {
    cairo_surface_t* surface =
        cairo_image_surface_create(CAIRO_FORMAT_RGB24, static_cast<int>(kWidthPt * kPngScale),
                                   static_cast<int>(kHeightPt * kPngScale));
    cairo_t* cr = cairo_create(surface);
    cairo_scale(cr, kPngScale, kPngScale);
    draw_page(cr, input);
    cairo_destroy(cr);
    const cairo_status_t status = cairo_surface_write_to_png(surface, tmp.c_str());
    cairo_surface_destroy(surface);
    if (status != CAIRO_STATUS_SUCCESS)
      throw Error(out.string() + ": cannot write the report: " + cairo_status_to_string(status));
  } else {
    throw Error(out.string() + ": the report is written as .pdf or .png, not \"" + ext + "\"");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, out, ec);
  if (ec) throw Error(out.string() + ": cannot write the report: " + ec.message());
  write_figures(input, out);
}

}  // namespace ostd::sessions

// The guidance view: its layout and axes (overlay/guidance_view.hpp) and its drawing
// (overlay/guidance_drawer.hpp). Shapes are triangulated on the CPU in display pixels
// and drawn in one flat colour a batch, so what the tests measure is what the maths says.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include <Eigen/Geometry>

#include "overlay/gl_program.hpp"
#include "overlay/guidance_drawer.hpp"
#include "overlay/shaders.hpp"

namespace ostd::overlay {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// The layout is drawn for 240 rows; other displays scale it by their height.
constexpr double kDesignHeight = 240.0;
constexpr double kFigureLetterPx = 13.0;  // cap height of the figures' letters
constexpr double kAlarmLetterPx = 24.0;   // "NERVE"
constexpr int kCircleSegments = 48;

int scaled(double px, double s) {
  return static_cast<int>(std::lround(px * s));
}

// `offset` held to the disc of `radius` about the origin.
Vector2d held_to(const Vector2d& offset, double radius) {
  const double n = offset.norm();
  return n > radius ? Vector2d(offset * (radius / n)) : offset;
}

std::string figure(const char* label, double value, bool known) {
  if (!known) return std::string(label) + " --";
  char text[32];
  // One decimal: a tenth of a millimetre or a degree is what the trainee can act on.
  std::snprintf(text, sizeof text, "%s %.1f", label, std::abs(value) < 0.05 ? 0.0 : value);
  return text;
}

}  // namespace

const std::array<float, 3>& band_rgb(GuidanceBand band) {
  switch (band) {
    case GuidanceBand::kGreen:
      return kBandGreenRgb;
    case GuidanceBand::kAmber:
      return kBandAmberRgb;
    case GuidanceBand::kRed:
      return kBandRedRgb;
  }
  return kBandRedRgb;
}

TargetLayout target_layout(int width, int height) {
  (void)width;  // the view keeps to the left edge whatever the width
  const double s = height / kDesignHeight;
  TargetLayout l;
  l.centre = {scaled(62, s), scaled(86, s)};
  l.radius_px = scaled(44, s);
  l.bar_column = scaled(118, s);
  l.bar_row = scaled(42, s);
  l.bar_width = std::max(3, scaled(8, s));
  l.bar_length = scaled(88, s);
  l.figures_column = scaled(12, s);
  l.figures_row = scaled(142, s);
  l.figures_pitch = scaled(20, s);
  l.frame_px = std::max(3, scaled(4, s));
  return l;
}

std::pair<Vector3d, Vector3d> target_axes(const Eigen::Matrix<double, 3, 4>& P,
                                          const Vector3d& plan_axis) {
  const Vector3d a = plan_axis.normalized();
  const Eigen::Matrix3d M = P.leftCols<3>();
  // P = K [R | t] with K upper triangular: M's last row is the eye's forward axis r3, its
  // middle row fy r2 + cy r3, so r2 (display down) is that row less its r3 part, and the
  // display's right is r2 × r3.
  const double depth_scale = M.row(2).norm();
  if (P.allFinite() && depth_scale > 0) {
    const Vector3d r3 = M.row(2).transpose() / depth_scale;
    const Vector3d m2 = M.row(1).transpose();
    const Vector3d down_eye = m2 - m2.dot(r3) * r3;
    if (down_eye.norm() > 1e-9 * m2.norm() && m2.norm() > 0) {
      const Vector3d r2 = down_eye.normalized();
      const Vector3d r1 = r2.cross(r3);
      Vector3d right = r1 - r1.dot(a) * a;
      if (right.norm() < 1e-6) {  // looking across the axis, edge-on: take down first
        Vector3d down = (r2 - r2.dot(a) * a).normalized();
        return {down.cross(a).dot(r1) >= 0 ? down.cross(a) : a.cross(down), down};
      }
      right.normalize();
      Vector3d down = a.cross(right);
      if (down.dot(r2) < 0) down = -down;
      return {right, down};
    }
  }
  const Vector3d right = a.unitOrthogonal();
  return {right, a.cross(right)};
}

Vector2d target_dot_px(const GuidanceView& view, const Eigen::Matrix<double, 3, 4>& P,
                       const TargetLayout& layout) {
  const auto [right, down] = target_axes(P, view.plan_axis);
  const Vector2d mm(view.lateral_offset_mm.dot(right), view.lateral_offset_mm.dot(down));
  const double r = layout.radius_px;
  return layout.centre.cast<double>() + held_to(mm * (r / kTargetFullScaleMm), r);
}

Vector2d target_ring_px(const GuidanceView& view, const Eigen::Matrix<double, 3, 4>& P,
                        const TargetLayout& layout) {
  const auto [right, down] = target_axes(P, view.plan_axis);
  const Vector2d lean(view.tilt.dot(right), view.tilt.dot(down));
  const double r = layout.radius_px;
  if (!(lean.norm() > 0)) return layout.centre.cast<double>();
  const Vector2d offset = lean.normalized() * (view.angle_deg * r / kTargetFullScaleDeg);
  return layout.centre.cast<double>() + held_to(offset, r);
}

// ---- drawing -----------------------------------------------------------------------------

GuidanceDrawer::GuidanceDrawer()
    : program_(link_program(shaders::kFlatVert, shaders::kFlatFrag, "flat")) {
  u_rgb_ = glGetUniformLocation(program_, "u_rgb");
  glGenVertexArrays(1, &vertex_array_);
  glGenBuffers(1, &vertex_buffer_);
  glBindVertexArray(vertex_array_);
  glBindBuffer(GL_ARRAY_BUFFER, vertex_buffer_);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 0, nullptr);
  glBindVertexArray(0);
}

GuidanceDrawer::~GuidanceDrawer() {
  for (TextLayer::Slot& slot : slots_) TextLayer::release(slot);
  if (vertex_buffer_ != 0) glDeleteBuffers(1, &vertex_buffer_);
  if (vertex_array_ != 0) glDeleteVertexArrays(1, &vertex_array_);
  if (program_ != 0) glDeleteProgram(program_);
}

GuidanceDrawer::Batch& GuidanceDrawer::batch(const std::array<float, 3>& rgb, float intensity) {
  const std::array<float, 3> c = {rgb[0] * intensity, rgb[1] * intensity, rgb[2] * intensity};
  for (Batch& b : batches_)
    if (b.rgb == c) return b;
  batches_.push_back({c, {}});
  return batches_.back();
}

void GuidanceDrawer::quad(Batch& b, const Vector2d& p0, const Vector2d& p1, double width_px) {
  const Vector2d along = p1 - p0;
  if (!(along.norm() > 0)) return;
  const Vector2d n = Vector2d(-along.y(), along.x()).normalized() * (width_px / 2);
  const Vector2d c[4] = {p0 + n, p0 - n, p1 + n, p1 - n};
  for (const int i : {0, 1, 2, 1, 3, 2}) {
    b.xy.push_back(static_cast<float>(c[i].x()));
    b.xy.push_back(static_cast<float>(c[i].y()));
  }
}

void GuidanceDrawer::rect(Batch& b, double column, double row, double width, double height) {
  // Pixel centres are at integers, so the pixels [column, column + width) span these edges.
  const double x0 = column - 0.5, x1 = column + width - 0.5;
  const double y0 = row - 0.5, y1 = row + height - 0.5;
  for (const auto& [x, y] : {std::pair{x0, y0}, {x1, y0}, {x0, y1}, {x1, y0}, {x1, y1}, {x0, y1}}) {
    b.xy.push_back(static_cast<float>(x));
    b.xy.push_back(static_cast<float>(y));
  }
}

void GuidanceDrawer::ring(Batch& b, const Vector2d& centre, double radius, double width_px) {
  for (int i = 0; i < kCircleSegments; ++i) {
    const double t0 = 2 * std::numbers::pi * i / kCircleSegments;
    const double t1 = 2 * std::numbers::pi * (i + 1) / kCircleSegments;
    const Vector2d u0(std::cos(t0), std::sin(t0)), u1(std::cos(t1), std::sin(t1));
    const double in = radius - width_px / 2, out = radius + width_px / 2;
    const Vector2d c[4] = {centre + in * u0, centre + out * u0, centre + in * u1,
                           centre + out * u1};
    for (const int k : {0, 1, 2, 1, 3, 2}) {
      b.xy.push_back(static_cast<float>(c[k].x()));
      b.xy.push_back(static_cast<float>(c[k].y()));
    }
  }
}

void GuidanceDrawer::disc(Batch& b, const Vector2d& centre, double radius) {
  for (int i = 0; i < kCircleSegments; ++i) {
    const double t0 = 2 * std::numbers::pi * i / kCircleSegments;
    const double t1 = 2 * std::numbers::pi * (i + 1) / kCircleSegments;
    for (const Vector2d& p :
         {centre, Vector2d(centre + radius * Vector2d(std::cos(t0), std::sin(t0))),
          Vector2d(centre + radius * Vector2d(std::cos(t1), std::sin(t1)))}) {
      b.xy.push_back(static_cast<float>(p.x()));
      b.xy.push_back(static_cast<float>(p.y()));
    }
  }
}

void GuidanceDrawer::flush(int width, int height) {
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  glUseProgram(program_);
  glBindVertexArray(vertex_array_);
  glBindBuffer(GL_ARRAY_BUFFER, vertex_buffer_);
  for (const Batch& b : batches_) {
    if (b.xy.empty()) continue;
    // Pixel (x, y), centres at integers and y down, to NDC as clip_from_projection maps them.
    ndc_.resize(b.xy.size());
    for (size_t i = 0; i < b.xy.size(); i += 2) {
      ndc_[i] = static_cast<float>((2.0 * b.xy[i] + 1.0) / width - 1.0);
      ndc_[i + 1] = static_cast<float>(1.0 - (2.0 * b.xy[i + 1] + 1.0) / height);
    }
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(ndc_.size() * sizeof(float)), ndc_.data(),
                 GL_STREAM_DRAW);
    glUniform3f(u_rgb_, b.rgb[0], b.rgb[1], b.rgb[2]);
    glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(b.xy.size() / 2));
  }
  glBindVertexArray(0);
  batches_.clear();
}

void GuidanceDrawer::draw(const GuidanceView& view, const Eigen::Matrix<double, 3, 4>& P,
                          bool case_pose, int width, int height, float brightness) {
  if (!(brightness > 0.0f)) return;  // 0 is off, for the guidance too
  const TargetLayout l = target_layout(width, height);
  const double s = height / kDesignHeight;
  const Eigen::Matrix<double, 3, 4> no_pose = Eigen::Matrix<double, 3, 4>::Zero();
  const Eigen::Matrix<double, 3, 4>& eye = case_pose ? P : no_pose;

  // The alarm: a red frame round the whole display, seen from the corner of the eye.
  if (view.alarm) {
    Batch& red = batch(kBandRedRgb, brightness);
    const int f = l.frame_px;
    rect(red, 0, 0, width, f);
    rect(red, 0, height - f, width, f);
    rect(red, 0, f, f, height - 2 * f);
    rect(red, width - f, f, f, height - 2 * f);
  }

  // The bullseye: outer ring (full scale, red in alarm), inner ring (half), cross.
  const Vector2d centre = l.centre.cast<double>();
  const double r = l.radius_px;
  ring(batch(view.alarm ? kBandRedRgb : kTargetRgb, brightness), centre, r, std::max(1.5, 2 * s));
  Batch& target = batch(kTargetRgb, brightness);
  ring(target, centre, r / 2, 1.0);
  rect(target, l.centre.x() - l.radius_px, l.centre.y(), 2 * l.radius_px + 1, 1);
  rect(target, l.centre.x(), l.centre.y() - l.radius_px, 1, 2 * l.radius_px + 1);

  // The depth bar: its outline, the depth drilled from the top, and past the apex red.
  const double per_mm = view.planned_depth_mm > 0 ? l.bar_length / view.planned_depth_mm : 0;
  const int bar_bottom = l.bar_row + l.bar_length;
  const int overshoot_px = static_cast<int>(std::lround(kBarOvershootMm * per_mm));
  rect(target, l.bar_column - 1, l.bar_row - 1, l.bar_width + 2, 1);
  rect(target, l.bar_column - 1, l.bar_row, 1, l.bar_length);
  rect(target, l.bar_column + l.bar_width, l.bar_row, 1, l.bar_length);
  rect(batch(kFigureRgb, brightness), l.bar_column - 4, bar_bottom, l.bar_width + 8, 1);  // apex
  if (view.tool_seen && view.depth_mm > 0) {
    const double drilled = std::min(view.depth_mm, view.planned_depth_mm);
    rect(batch(kDrillRgb, brightness), l.bar_column, l.bar_row, l.bar_width,
         std::lround(drilled * per_mm));
    if (view.depth_mm > view.planned_depth_mm) {
      const auto past =
          std::lround(std::min(view.depth_mm - view.planned_depth_mm, kBarOvershootMm) * per_mm);
      rect(batch(kBandRedRgb, brightness), l.bar_column, bar_bottom + 1, l.bar_width,
           std::min<long>(past, overshoot_px));
    }
  }

  if (view.tool_seen) {
    // The angle's ring under the entry's dot, so the dot stays whole when they meet.
    ring(batch(kTiltRgb, brightness), target_ring_px(view, eye, l), std::max(4.0, 6 * s),
         std::max(1.5, 2 * s));
    disc(batch(kDrillRgb, brightness), target_dot_px(view, eye, l), std::max(2.5, 4 * s));
  }

  // The drill's axis in 3-D, through the case's projection: both ends in front of the eye.
  if (view.tool_seen && case_pose) {
    const Vector3d d = view.direction.normalized();
    auto pixel = [&](const Vector3d& X, Vector2d& out) {
      const Eigen::Vector3d h = P * X.homogeneous();
      if (!(h.z() > 0)) return false;
      out = h.head<2>() / h.z();
      return out.allFinite();
    };
    Vector2d tip, back, ahead;
    if (pixel(view.tip_mm, tip) && pixel(view.tip_mm - kDrillAxisBackMm * d, back)) {
      quad(batch(kDrillRgb, brightness), back, tip, 2.0);
      if (view.depth_remaining_mm > 0 && pixel(view.tip_mm + view.depth_remaining_mm * d, ahead)) {
        quad(batch(kDrillRgb, 0.5f * brightness), tip, ahead, 1.0);
      }
    }
  }
  flush(width, height);

  // The figures: four short lines in large letters, the nerve's in its band's colour.
  const bool known = view.tool_seen;
  const double offset_mm = view.lateral_offset_mm.norm();
  const std::string lines[4] = {
      figure("OFS", offset_mm, known), figure("ANG", view.angle_deg, known),
      figure("DEP", view.depth_remaining_mm, known), figure("NRV", view.nerve_distance_mm, known)};
  const int thickness = std::max(1, scaled(2, s));
  for (int i = 0; i < 4; ++i) {
    TextLayer::Slot& slot = slots_[static_cast<size_t>(i)];
    TextLayer::set(slot, lines[i], kFigureLetterPx * s, thickness);
    const std::array<float, 3>& rgb = i == 3 && known ? band_rgb(view.band) : kFigureRgb;
    text_.draw(slot, l.figures_column, l.figures_row + i * l.figures_pitch, width, height,
               {rgb[0] * brightness, rgb[1] * brightness, rgb[2] * brightness});
  }
  if (view.alarm) {
    TextLayer::Slot& slot = slots_[4];
    TextLayer::set(slot, "NERVE", kAlarmLetterPx * s, std::max(2, scaled(3, s)));
    text_.draw(
        slot, (width - slot.width) / 2, l.frame_px + scaled(4, s), width, height,
        {kBandRedRgb[0] * brightness, kBandRedRgb[1] * brightness, kBandRedRgb[2] * brightness});
  }
}

}  // namespace ostd::overlay

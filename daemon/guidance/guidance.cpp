#include "daemon/guidance/guidance.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/BVH>

#include "daemon/common/error.hpp"

namespace ostd::guidance {
namespace {

using Eigen::Vector3d;

Vector3d to_vector(const std::array<double, 3>& a) {
  return {a[0], a[1], a[2]};
}

double degrees(double radians) {
  return radians * 180.0 / std::numbers::pi;
}

// The angle between two unit vectors, accurate near 0 and 180° where acos is not.
double angle_between(const Vector3d& a, const Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// The point of triangle (a, b, c) nearest p: the Voronoi-region walk of Ericson,
// "Real-Time Collision Detection", 5.1.5, which needs no division but the last.
Vector3d closest_on_triangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                             const Vector3d& c) {
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  }
  const double sum = va + vb + vc;
  if (!(sum > 0)) return a;  // a degenerate triangle: its corners are tested by its neighbours
  return a + ab * (vb / sum) + ac * (vc / sum);
}

}  // namespace

// ---- the nerve -------------------------------------------------------------------------

struct NerveSurface::Impl {
  std::vector<Vector3d> a, b, c;  // the triangles' corners, case frame
  Eigen::AlignedBox3d bounds;
  Eigen::KdBVH<double, 3, int> tree;

  // The winding number of the closed surface about p: the triangles' solid angles
  // (Van Oosterom & Strackee's formula) over 4π; ±1 inside, 0 outside.
  double winding_number(const Vector3d& p) const {
    double sum = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      const Vector3d x = a[i] - p, y = b[i] - p, z = c[i] - p;
      const double lx = x.norm(), ly = y.norm(), lz = z.norm();
      const double numerator = x.dot(y.cross(z));
      const double denominator = lx * ly * lz + x.dot(y) * lz + x.dot(z) * ly + y.dot(z) * lx;
      sum += 2 * std::atan2(numerator, denominator);
    }
    return sum / (4 * std::numbers::pi);
  }

  struct NearestSearch;
};

// Eigen's BVMinimize protocol: the least squared distance from p to a box or a triangle,
// remembering the nearest point found.
struct NerveSurface::Impl::NearestSearch {
  using Scalar = double;
  const Impl* surface = nullptr;
  Vector3d p = Vector3d::Zero();
  Vector3d best_point = Vector3d::Zero();
  double best = std::numeric_limits<double>::infinity();

  double minimumOnVolume(const Eigen::AlignedBox3d& box) const {
    return box.squaredExteriorDistance(p);
  }
  double minimumOnObject(int i) {
    const auto k = static_cast<std::size_t>(i);
    const Vector3d q = closest_on_triangle(p, surface->a[k], surface->b[k], surface->c[k]);
    const double d2 = (q - p).squaredNorm();
    if (d2 < best) {
      best = d2;
      best_point = q;
    }
    return d2;
  }
};

NerveSurface::NerveSurface(std::span<const Eigen::Vector3f> positions,
                           std::span<const uint32_t> indices, const Eigen::Matrix4d& T_case_object)
    : impl_(std::make_unique<Impl>()) {
  if (indices.size() < 3 || indices.size() % 3 != 0) {
    throw Error("guidance: the nerve's mesh has no triangles (" + std::to_string(indices.size()) +
                " indices)");
  }
  std::vector<Vector3d> case_points;
  case_points.reserve(positions.size());
  for (const Eigen::Vector3f& p : positions) {
    case_points.push_back((T_case_object * p.cast<double>().homogeneous()).head<3>());
  }
  std::vector<int> ids;
  std::vector<Eigen::AlignedBox3d> boxes;
  const std::size_t n = indices.size() / 3;
  ids.reserve(n);
  boxes.reserve(n);
  for (std::size_t t = 0; t < n; ++t) {
    const uint32_t i = indices[3 * t], j = indices[3 * t + 1], k = indices[3 * t + 2];
    if (i >= case_points.size() || j >= case_points.size() || k >= case_points.size()) {
      throw Error("guidance: the nerve's mesh has an index past its " +
                  std::to_string(case_points.size()) + " positions (triangle " + std::to_string(t) +
                  ")");
    }
    impl_->a.push_back(case_points[i]);
    impl_->b.push_back(case_points[j]);
    impl_->c.push_back(case_points[k]);
    Eigen::AlignedBox3d box(case_points[i]);
    box.extend(case_points[j]).extend(case_points[k]);
    impl_->bounds.extend(box);
    boxes.push_back(box);
    ids.push_back(static_cast<int>(t));
  }
  impl_->tree.init(ids.begin(), ids.end(), boxes.begin(), boxes.end());
}

NerveSurface::~NerveSurface() = default;
NerveSurface::NerveSurface(NerveSurface&&) noexcept = default;
NerveSurface& NerveSurface::operator=(NerveSurface&&) noexcept = default;

std::size_t NerveSurface::triangle_count() const {
  return impl_->a.size();
}

NerveSurface::Nearest NerveSurface::nearest(const Vector3d& p_mm) const {
  Impl::NearestSearch search;
  search.surface = impl_.get();
  search.p = p_mm;
  Eigen::BVMinimize(impl_->tree, search);
  Nearest out;
  out.point_mm = search.best_point;
  out.distance_mm = std::sqrt(search.best);
  // Outside the mesh's box the point is outside the mesh: the winding number, which
  // visits every triangle, is needed only near it.
  if (impl_->bounds.contains(p_mm) && std::abs(impl_->winding_number(p_mm)) > 0.5) {
    out.distance_mm = -out.distance_mm;
  }
  return out;
}

Band band_for(double nerve_distance_mm, double safety_margin_mm) {
  if (!(nerve_distance_mm >= safety_margin_mm)) return Band::kRed;  // NaN too: never safe
  if (nerve_distance_mm < 2 * safety_margin_mm) return Band::kAmber;
  return Band::kGreen;
}

const char* to_string(Band band) {
  switch (band) {
    case Band::kGreen:
      return "green";
    case Band::kAmber:
      return "amber";
    case Band::kRed:
      return "red";
  }
  return "red";
}

// ---- the live figures --------------------------------------------------------------------

Figures plan_figures(const config::CasePlan& plan, const DrillPose& drill) {
  const Vector3d entry = to_vector(plan.entry_mm);
  const Vector3d along = to_vector(plan.apex_mm) - entry;
  const double planned_depth = along.norm();
  const Vector3d a = along / planned_depth;

  Figures f;
  const Vector3d from_entry = drill.tip_mm - entry;
  f.depth_mm = from_entry.dot(a);
  f.depth_remaining_mm = planned_depth - f.depth_mm;
  f.lateral_offset_mm = from_entry - f.depth_mm * a;
  f.entry_offset_mm = f.lateral_offset_mm.norm();

  const double length = drill.direction.norm();
  if (length > 0) {
    const Vector3d d = drill.direction / length;
    f.tilt = d - d.dot(a) * a;
    f.angle_deg = degrees(angle_between(d, a));
  }
  return f;
}

void set_nerve_distance(Figures& f, const config::CasePlan& plan, double nerve_distance_mm) {
  f.nerve_distance_mm = nerve_distance_mm;
  f.band = band_for(nerve_distance_mm, plan.safety_margin_mm);
  f.within_margin = !(nerve_distance_mm >= plan.safety_margin_mm);
}

Figures compute_figures(const config::CasePlan& plan, const NerveSurface& nerve,
                        const DrillPose& drill) {
  Figures f = plan_figures(plan, drill);
  const NerveSurface::Nearest nearest = nerve.nearest(drill.tip_mm);
  set_nerve_distance(f, plan, nearest.distance_mm);
  f.nerve_point_mm = nearest.point_mm;
  return f;
}

NerveAlarm::Change NerveAlarm::observe(const Figures& figures) {
  const bool was = active_;
  active_ = figures.within_margin;
  if (active_ == was) return Change::kNone;
  return active_ ? Change::kFired : Change::kCleared;
}

// ---- the final hole ----------------------------------------------------------------------

std::optional<Hole> find_hole(const config::CasePlan& plan,
                              std::span<const Eigen::Vector3d> tip_positions_mm, std::string* why) {
  auto fail = [&](std::string reason) -> std::optional<Hole> {
    if (why != nullptr) *why = std::move(reason);
    return std::nullopt;
  };
  const Vector3d entry = to_vector(plan.entry_mm);
  const Vector3d a = (to_vector(plan.apex_mm) - entry).normalized();

  std::vector<Vector3d> inside;
  for (const Vector3d& p : tip_positions_mm) {
    if (p.allFinite() && (p - entry).dot(a) > 0) inside.push_back(p);
  }
  if (inside.empty()) {
    return fail("the drill tip never went past the plan's entry plane (" +
                std::to_string(tip_positions_mm.size()) + " positions)");
  }
  Vector3d centroid = Vector3d::Zero();
  for (const Vector3d& p : inside) centroid += p;
  centroid /= static_cast<double>(inside.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Vector3d& p : inside) scatter += (p - centroid) * (p - centroid).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter);
  Vector3d h = eigen.eigenvectors().col(2);  // the largest eigenvalue's: the line's direction
  if (h.dot(a) < 0) h = -h;

  double lowest = std::numeric_limits<double>::infinity();
  double highest = -lowest;
  double square_sum = 0;
  for (const Vector3d& p : inside) {
    const double t = (p - centroid).dot(h);
    lowest = std::min(lowest, t);
    highest = std::max(highest, t);
    square_sum += (p - centroid - t * h).squaredNorm();
  }
  if (highest - lowest < kMinHoleMm) {
    return fail("the drill tip went past the entry plane but moved only " +
                std::to_string(highest - lowest) + " mm there, too little for a hole's axis");
  }
  const double h_along_a = h.dot(a);
  if (!(h_along_a > 1e-6)) {
    return fail("the tip's path past the entry plane runs along the plane, not into the bone");
  }
  Hole hole;
  hole.axis = h;
  hole.samples = inside.size();
  hole.rms_from_axis_mm = std::sqrt(square_sum / static_cast<double>(inside.size()));
  // The axis c + t h meets the entry plane where (c + t h − entry)·a = 0.
  hole.entry_mm = centroid - ((centroid - entry).dot(a) / h_along_a) * h;
  hole.apex_mm = centroid + highest * h;
  return hole;
}

Deviation deviation_of(const config::CasePlan& plan, const Hole& hole) {
  const Vector3d entry = to_vector(plan.entry_mm);
  const Vector3d apex = to_vector(plan.apex_mm);
  const Vector3d a = (apex - entry).normalized();
  Deviation d;
  d.entry_mm = (hole.entry_mm - entry).norm();
  const Vector3d apex_error = hole.apex_mm - apex;
  d.apex_mm = apex_error.norm();
  d.depth_error_mm = apex_error.dot(a);
  d.apex_lateral_mm = (apex_error - d.depth_error_mm * a).norm();
  d.angle_deg = degrees(angle_between(hole.axis.normalized(), a));
  return d;
}

}  // namespace ostd::guidance

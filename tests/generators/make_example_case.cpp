// make_example_case: writes the example training case's meshes (config/cases/example/)
// from a few measurements, so the shipped files can be reproduced and checked.
//
//   make_example_case <output folder>
//
// Writes jaw.ply, nerve_canal.ply, implant.ply and surgical_guide.ply (ASCII PLY,
// millimetres, with normals) and prints where the implant goes, which case.toml records.
//
// The jaw frame (jaw, nerve canal and guide meshes): origin at the middle of the arch's
// footprint on its base, x toward the patient's left, y posterior, z up out of the base
// toward the teeth. The implant frame: origin at the centre of the implant's platform,
// z along its axis out of the bone (the apex is at z = -10).
//
// The arch is a horseshoe, ~50 mm wide and ~44 mm deep; its rounded cross-section is
// 11 mm wide with the bone crest at 21 mm and tooth crowns to 25.5 mm. Tooth 36 (the
// patient's lower left first molar) is missing; the implant stands in its place with its
// apex 2.0 mm above the inferior alveolar canal that runs along the left side.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace {

using Eigen::Vector3d;
using Grid = std::vector<std::vector<Vector3d>>;  // rows of points

constexpr double kPi = std::numbers::pi;

// ---- Measurements (millimetres) -------------------------------------------------------
constexpr double kArchHalfWidth = 18.0;    // arch centre line, at the incisors' sides
constexpr double kArchSpread = 0.1;        // how much wider the arch gets posteriorly
constexpr double kArchDepth = 38.0;        // arch centre line, incisors to the ends
constexpr double kJawHalfThickness = 5.5;  // buccal to lingual / 2
constexpr double kCrestHeight = 21.0;      // base to the bone crest
constexpr double kCrownHeight = 4.5;       // crowns above the crest
constexpr double kSectionExponent = 3.0;   // superellipse: 2 is an ellipse, larger boxier
constexpr double kToothRowShare = 0.9;     // of each half arch, from the midline
constexpr int kImplantTooth = 6;           // first molar; on the left side: FDI 36

constexpr double kCanalRadius = 1.25;
constexpr double kImplantRadius = 2.0;
constexpr double kImplantLength = 10.0;
constexpr double kImplantBelowCrest = 0.5;  // the platform sits just under the crest
constexpr double kNerveGap = 2.0;           // apex to the canal's roof
constexpr double kThreadPitch = 0.8;
constexpr double kThreadDepth = 0.3;

constexpr double kGuideClearance = 0.3;  // above the highest crown
constexpr double kGuideThickness = 2.0;
constexpr double kGuideHalfWidth = 7.3;
constexpr double kSkirtThickness = 1.5;
constexpr double kSkirtDepth = 6.0;
constexpr double kSleeveInnerRadius = 2.5;
constexpr double kSleeveOuterRadius = 3.5;
constexpr double kSleeveHeight = 4.0;  // above the guide's top

constexpr double kStep = 0.8;  // sample spacing along the arch
constexpr int kSectionSamples = 36;
constexpr int kRoundSamples = 48;

double sign_power(double x, double p) {
  return std::copysign(std::pow(std::abs(x), p), x);
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

// ---- The arch centre line, parametrised by arc length ---------------------------------
class Arch {
 public:
  Arch() {
    // A dense table of arc length against the curve's angle parameter.
    constexpr int kTable = 4000;
    double length = 0.0;
    Vector3d previous = raw(-kPi / 2);
    for (int i = 0; i <= kTable; ++i) {
      const double theta = -kPi / 2 + kPi * i / kTable;
      const Vector3d p = raw(theta);
      length += (p - previous).norm();
      previous = p;
      thetas_.push_back(theta);
      lengths_.push_back(length);
    }
    half_length_ = length / 2;
    // Centre the footprint: the anterior outer surface to the posterior ends.
    y_shift_ = (-kJawHalfThickness + kArchDepth) / 2;
  }

  double half_length() const { return half_length_; }

  // s in [-half_length, half_length]; negative: the patient's right, positive: left.
  Vector3d point(double s) const { return raw(theta(s)) - Vector3d(0, y_shift_, 0); }
  Vector3d tangent(double s) const {
    const double t = theta(s);
    const double c = std::cos(t), n = std::sin(t);
    const double dx = kArchHalfWidth * (c * (1 + kArchSpread * (1 - c)) + kArchSpread * n * n);
    const double dy = kArchDepth * n;
    return Vector3d(dx, dy, 0).normalized();
  }
  // Horizontal, away from the tongue.
  Vector3d buccal(double s) const {
    const Vector3d t = tangent(s);
    return {t.y(), -t.x(), 0};
  }

 private:
  static Vector3d raw(double theta) {
    const double c = std::cos(theta);
    return {kArchHalfWidth * std::sin(theta) * (1 + kArchSpread * (1 - c)), kArchDepth * (1 - c),
            0};
  }
  double theta(double s) const {
    const double target = s + half_length_;
    auto it = std::lower_bound(lengths_.begin(), lengths_.end(), target);
    if (it == lengths_.begin()) return thetas_.front();
    if (it == lengths_.end()) return thetas_.back();
    const size_t i = static_cast<size_t>(it - lengths_.begin());
    const double f = (target - lengths_[i - 1]) / (lengths_[i] - lengths_[i - 1]);
    return thetas_[i - 1] + f * (thetas_[i] - thetas_[i - 1]);
  }

  std::vector<double> thetas_;
  std::vector<double> lengths_;
  double half_length_ = 0;
  double y_shift_ = 0;
};

// Arc-length samples along the whole arch, kStep apart.
std::vector<double> arch_samples(const Arch& arch) {
  const int n = static_cast<int>(std::ceil(2 * arch.half_length() / kStep));
  std::vector<double> s;
  for (int i = 0; i <= n; ++i) s.push_back(-arch.half_length() + 2 * arch.half_length() * i / n);
  return s;
}

// ---- Teeth ---------------------------------------------------------------------------
struct Tooth {
  double centre;  // arc length
  double half_width;
  int fdi;
};

std::vector<Tooth> teeth(const Arch& arch) {
  // Mesio-distal crown widths of lower teeth, central incisor to second molar.
  const double widths[] = {5.0, 5.5, 6.5, 7.0, 7.0, 11.0, 10.5};
  double total = 0;
  for (double w : widths) total += w;
  const double scale = kToothRowShare * arch.half_length() / total;
  std::vector<Tooth> out;
  for (int side : {-1, 1}) {
    double start = 0;
    for (int i = 0; i < 7; ++i) {
      const double w = widths[i] * scale;
      // Patient's left (x > 0) is quadrant 3, right is quadrant 4.
      out.push_back({side * (start + w / 2), w / 2, (side > 0 ? 30 : 40) + i + 1});
      start += w;
    }
  }
  return out;
}

double implant_site(const Arch& arch) {
  for (const Tooth& t : teeth(arch)) {
    if (t.fdi == 30 + kImplantTooth) return t.centre;
  }
  return 0;
}

// The crowns' height above the crest along the arch: one dome per tooth, none at 36.
double crown_height(const Arch& arch, double s) {
  double h = 0;
  for (const Tooth& t : teeth(arch)) {
    if (t.fdi == 30 + kImplantTooth) continue;
    const double x = (s - t.centre) / t.half_width;
    if (std::abs(x) < 1) h = std::max(h, kCrownHeight * std::pow(1 - x * x, 0.35));
  }
  return h;
}

// ---- Mesh building -------------------------------------------------------------------
class MeshBuilder {
 public:
  // One smooth patch from a grid: rows × columns, columns closed into loops when `wrap`.
  // Triangle (r,c) (r+1,c) (r,c+1) faces along (row step) × (column step); `flip`
  // reverses that. Normals average only this patch's faces, so the edges between
  // patches (a cap on a tube) stay sharp.
  void add_grid(const Grid& grid, bool wrap, bool flip) {
    const auto base = static_cast<uint32_t>(positions_.size());
    const size_t rows = grid.size();
    const size_t cols = grid.front().size();
    for (const auto& row : grid) {
      for (const auto& p : row) positions_.push_back(p);
    }
    normals_.resize(positions_.size(), Vector3d::Zero());
    const size_t col_cells = wrap ? cols : cols - 1;
    for (size_t r = 0; r + 1 < rows; ++r) {
      for (size_t c = 0; c < col_cells; ++c) {
        const size_t c1 = (c + 1) % cols;
        const uint32_t a = base + static_cast<uint32_t>(r * cols + c);
        const uint32_t b = base + static_cast<uint32_t>((r + 1) * cols + c);
        const uint32_t d = base + static_cast<uint32_t>(r * cols + c1);
        const uint32_t e = base + static_cast<uint32_t>((r + 1) * cols + c1);
        add_triangle(a, b, d, flip);
        add_triangle(b, e, d, flip);
      }
    }
  }

  // A flat or gently curved cap: a fan from `centre` to a closed loop.
  void add_fan(const Vector3d& centre, const std::vector<Vector3d>& loop, bool flip) {
    const auto base = static_cast<uint32_t>(positions_.size());
    positions_.push_back(centre);
    for (const auto& p : loop) positions_.push_back(p);
    normals_.resize(positions_.size(), Vector3d::Zero());
    const auto n = static_cast<uint32_t>(loop.size());
    for (uint32_t i = 0; i < n; ++i) add_triangle(base, base + 1 + i, base + 1 + (i + 1) % n, flip);
  }

  void write_ply(const std::filesystem::path& file, const std::string& what) const {
    std::ofstream out(file, std::ios::binary);
    out << "ply\nformat ascii 1.0\n"
        << "comment " << what << "\n"
        << "comment made by tests/generators/make_example_case; millimetres\n"
        << "element vertex " << positions_.size() << "\n"
        << "property float x\nproperty float y\nproperty float z\n"
        << "property float nx\nproperty float ny\nproperty float nz\n"
        << "element face " << indices_.size() / 3 << "\n"
        << "property list uchar uint vertex_indices\nend_header\n";
    char line[160];
    for (size_t i = 0; i < positions_.size(); ++i) {
      const Vector3d& p = positions_[i];
      const Vector3d n = normals_[i].normalized();
      std::snprintf(line, sizeof line, "%.3f %.3f %.3f %.4f %.4f %.4f\n", tidy(p.x(), 5e-4),
                    tidy(p.y(), 5e-4), tidy(p.z(), 5e-4), tidy(n.x(), 5e-5), tidy(n.y(), 5e-5),
                    tidy(n.z(), 5e-5));
      out << line;
    }
    for (size_t i = 0; i < indices_.size(); i += 3) {
      out << "3 " << indices_[i] << ' ' << indices_[i + 1] << ' ' << indices_[i + 2] << '\n';
    }
    if (!out) throw std::runtime_error("cannot write " + file.string());
  }

 private:
  // "-0.000" and "0.000" are the same number; print one of them.
  static double tidy(double x, double half_last_digit) {
    return std::abs(x) < half_last_digit ? 0.0 : x;
  }

  void add_triangle(uint32_t a, uint32_t b, uint32_t c, bool flip) {
    if (flip) std::swap(b, c);
    const Vector3d area_normal =
        (positions_[b] - positions_[a]).cross(positions_[c] - positions_[a]);
    normals_[a] += area_normal;
    normals_[b] += area_normal;
    normals_[c] += area_normal;
    indices_.insert(indices_.end(), {a, b, c});
  }

  std::vector<Vector3d> positions_;
  std::vector<Vector3d> normals_;
  std::vector<uint32_t> indices_;
};

// A closed tube swept along the arch: `section(s)` gives each sample's cross-section as
// a counter-clockwise loop in (buccal, up) coordinates, offsets from the arch centre
// line. With (row step) ≈ tangent and (column step) counter-clockwise, the faces point
// out of the tube; the start cap faces backward along the arch, the end cap forward.
template <typename Section>
void add_sweep(MeshBuilder& mesh, const Arch& arch, const std::vector<double>& samples,
               Section section) {
  Grid grid;
  std::vector<Vector3d> centres;
  for (double s : samples) {
    const Vector3d origin = arch.point(s);
    const Vector3d buccal = arch.buccal(s);
    std::vector<Vector3d> row;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    const std::vector<Eigen::Vector2d> loop = section(s);
    for (const auto& q : loop) {
      row.push_back(origin + q.x() * buccal + q.y() * Vector3d::UnitZ());
      centre += q / static_cast<double>(loop.size());
    }
    centres.push_back(origin + centre.x() * buccal + centre.y() * Vector3d::UnitZ());
    grid.push_back(row);
  }
  mesh.add_grid(grid, true, false);
  mesh.add_fan(centres.front(), grid.front(), false);
  mesh.add_fan(centres.back(), grid.back(), true);
}

// ---- The objects -----------------------------------------------------------------------
MeshBuilder make_jaw(const Arch& arch) {
  MeshBuilder mesh;
  add_sweep(mesh, arch, arch_samples(arch), [&](double s) {
    const double crown = crown_height(arch, s);
    std::vector<Eigen::Vector2d> loop;
    for (int i = 0; i < kSectionSamples; ++i) {
      const double phi = 2 * kPi * i / kSectionSamples;
      const double w = kJawHalfThickness * sign_power(std::cos(phi), 2 / kSectionExponent);
      double h = kCrestHeight / 2 * (1 + sign_power(std::sin(phi), 2 / kSectionExponent));
      // Crowns lift only the upper part of the section, so the bone below keeps its shape.
      h += crown * smoothstep((h - 0.55 * kCrestHeight) / (0.45 * kCrestHeight));
      loop.emplace_back(w, h);
    }
    return loop;
  });
  return mesh;
}

// The inferior alveolar canal: from the mandibular foramen near the left end of the arch
// down under the molars (lowest under the implant) and up to the mental foramen between
// the premolars.
struct Canal {
  double start;   // arc length, mental foramen
  double end;     // arc length, posterior
  double site;    // arc length, the implant
  double lowest;  // centre height under the implant
};

Canal canal(const Arch& arch) {
  const double site = implant_site(arch);
  const double platform = kCrestHeight - kImplantBelowCrest;
  const double lowest = platform - kImplantLength - kNerveGap - kCanalRadius;
  double mental = 0;
  for (const Tooth& t : teeth(arch)) {
    if (t.fdi == 34) mental = t.centre + t.half_width;  // between 34 and 35
  }
  return {mental, arch.half_length() - 1.5, site, lowest};
}

double canal_height(const Canal& c, double s) {
  if (s >= c.site) return c.lowest + 4.0 * std::pow((s - c.site) / (c.end - c.site), 2);
  return c.lowest + 2.0 * std::pow((c.site - s) / (c.site - c.start), 2);
}

MeshBuilder make_nerve_canal(const Arch& arch) {
  const Canal c = canal(arch);
  std::vector<double> samples;
  const int n = static_cast<int>(std::ceil((c.end - c.start) / kStep));
  for (int i = 0; i <= n; ++i) samples.push_back(c.start + (c.end - c.start) * i / n);
  MeshBuilder mesh;
  add_sweep(mesh, arch, samples, [&](double s) {
    std::vector<Eigen::Vector2d> loop;
    for (int i = 0; i < 16; ++i) {
      const double phi = 2 * kPi * i / 16;
      loop.emplace_back(kCanalRadius * std::cos(phi),
                        canal_height(c, s) + kCanalRadius * std::sin(phi));
    }
    return loop;
  });
  return mesh;
}

// A threaded root-form implant along z: platform at z = 0, apex at z = -kImplantLength.
MeshBuilder make_implant() {
  constexpr double kCollar = 0.8;  // smooth neck under the platform
  constexpr double kApex = 2.0;    // length of the tapered, rounded apex
  constexpr int kRows = 100;       // ~8 per thread turn
  constexpr int kAround = 36;
  constexpr double kTipT = 0.97;  // the grid stops just short of the tip; a fan closes it
  Grid grid;
  auto radius = [&](double z, double angle) {
    const double depth = -z;
    double r = kImplantRadius;
    if (depth > kCollar) {
      // A helical thread: a triangle wave over (depth / pitch - turns), so a ridge winds
      // around the body rather than stacking rings.
      const double phase = depth / kThreadPitch - angle / (2 * kPi);
      const double f = phase - std::floor(phase);
      const double tri = 1 - std::abs(2 * f - 1);
      r -= kThreadDepth * tri * smoothstep((depth - kCollar) / 0.4);
    }
    const double into_apex = (depth - (kImplantLength - kApex)) / kApex;
    if (into_apex > 0) r *= std::sqrt(1 - into_apex * into_apex) * (1 - 0.3 * into_apex);
    return r;
  };
  for (int i = 0; i <= kRows; ++i) {
    const double depth = (kImplantLength - kApex * (1 - kTipT)) * i / kRows;
    std::vector<Vector3d> row;
    for (int j = 0; j < kAround; ++j) {
      const double angle = 2 * kPi * j / kAround;
      const double r = radius(-depth, angle);
      row.emplace_back(r * std::cos(angle), r * std::sin(angle), -depth);
    }
    grid.push_back(row);
  }
  MeshBuilder mesh;
  // Rows go down the axis, columns counter-clockwise about it: (−z) × (tangent) points out.
  mesh.add_grid(grid, true, false);
  mesh.add_fan(Vector3d::Zero(), grid.front(), false);
  mesh.add_fan(Vector3d(0, 0, -kImplantLength), grid.back(), true);
  return mesh;
}

struct Site {
  Vector3d platform;  // jaw frame
};

Site site(const Arch& arch) {
  Vector3d p = arch.point(implant_site(arch));
  p.z() = kCrestHeight - kImplantBelowCrest;
  return {p};
}

// A tooth-borne guide: a plate over the crowns with skirts down both sides, and a sleeve
// whose bore is the implant's axis (vertical through the site) for the drill.
MeshBuilder make_surgical_guide(const Arch& arch) {
  double highest = 0;
  for (double s : arch_samples(arch)) highest = std::max(highest, crown_height(arch, s));
  const double bottom = kCrestHeight + highest + kGuideClearance;
  const double top = bottom + kGuideThickness;
  const Vector3d axis_point = site(arch).platform;

  // The plate's samples along the arch: a uniform grid, with the site on a grid line so
  // the square of plate around the sleeve is cut on grid lines too.
  std::vector<double> samples = arch_samples(arch);
  const double site_s = implant_site(arch);
  size_t site_index = 0;
  for (size_t i = 0; i < samples.size(); ++i) {
    if (std::abs(samples[i] - site_s) < std::abs(samples[site_index] - site_s)) site_index = i;
  }
  const double shift = site_s - samples[site_index];
  for (double& s : samples) s += shift;
  samples.front() = std::max(samples.front(), -arch.half_length());
  samples.back() = std::min(samples.back(), arch.half_length());
  const auto half_cells = static_cast<size_t>(std::ceil(kGuideHalfWidth / kStep));
  const size_t hole_first = site_index - half_cells;
  const size_t hole_last = site_index + half_cells;

  constexpr int kAcross = 8;  // cells across the plate
  auto plate_point = [&](double s, int k, double z) {
    const double w = -kGuideHalfWidth + 2 * kGuideHalfWidth * k / kAcross;
    Vector3d p = arch.point(s) + w * arch.buccal(s);
    p.z() = z;
    return p;
  };

  MeshBuilder mesh;
  // Plate top and bottom, away from the sleeve. Rows along the arch, columns lingual to
  // buccal: (tangent) × (buccal) points down.
  for (const double z : {top, bottom}) {
    for (const auto& [first, last] :
         {std::pair{size_t{0}, hole_first}, std::pair{hole_last, samples.size() - 1}}) {
      Grid grid;
      for (size_t i = first; i <= last; ++i) {
        std::vector<Vector3d> row;
        for (int k = 0; k <= kAcross; ++k) row.push_back(plate_point(samples[i], k, z));
        grid.push_back(row);
      }
      mesh.add_grid(grid, false, z == top);
    }
  }
  // Around the sleeve: rings from the sleeve's outer wall out to the edge of the square,
  // whose loop follows the plate's own grid points so no cracks open between them.
  std::vector<std::pair<size_t, int>> square;  // (sample index, column)
  square.reserve(2 * (kAcross + (hole_last - hole_first)));
  for (int k = 0; k < kAcross; ++k) square.emplace_back(hole_first, k);
  for (size_t i = hole_first; i < hole_last; ++i) square.emplace_back(i, kAcross);
  for (int k = kAcross; k > 0; --k) square.emplace_back(hole_last, k);
  for (size_t i = hole_last; i > hole_first; --i) square.emplace_back(i, 0);
  for (const double z : {top, bottom}) {
    constexpr int kRings = 4;
    Grid grid(kRings + 1);
    for (const auto& [i, k] : square) {
      const Vector3d outer = plate_point(samples[i], k, z);
      const Vector3d out = (outer - axis_point).cwiseProduct(Vector3d(1, 1, 0)).normalized();
      Vector3d inner = axis_point + kSleeveOuterRadius * out;
      inner.z() = z;
      for (int r = 0; r <= kRings; ++r) {
        grid[static_cast<size_t>(r)].push_back(inner + (outer - inner) * r / kRings);
      }
    }
    // Rows outward, columns around the square; which way is up depends on the square's
    // turn, so orient by the first face.
    const Vector3d n = (grid[1][0] - grid[0][0]).cross(grid[0][1] - grid[0][0]);
    mesh.add_grid(grid, true, (n.z() > 0) != (z == top));
  }
  // The plate's edges: buccal and lingual walls, then the two ends.
  for (const int k : {0, kAcross}) {
    Grid grid;
    for (double s : samples) grid.push_back({plate_point(s, k, bottom), plate_point(s, k, top)});
    mesh.add_grid(grid, false, k == 0);  // (tangent) × (up) is buccal
  }
  for (const size_t i : {size_t{0}, samples.size() - 1}) {
    Grid grid(2);
    for (int k = 0; k <= kAcross; ++k) {
      grid[0].push_back(plate_point(samples[i], k, bottom));
      grid[1].push_back(plate_point(samples[i], k, top));
    }
    mesh.add_grid(grid, false, i == 0);  // (up) × (buccal) is forward along the arch
  }

  // Skirts down the outside of the crowns, buccal and lingual, overlapping the plate.
  for (const int side : {-1, 1}) {
    const double inner = kGuideHalfWidth - kSkirtThickness;
    const double outer = kGuideHalfWidth;
    add_sweep(mesh, arch, samples, [&](double) {
      const double w0 = side > 0 ? inner : -outer;
      const double w1 = side > 0 ? outer : -inner;
      return std::vector<Eigen::Vector2d>{{w0, bottom - kSkirtDepth},
                                          {w1, bottom - kSkirtDepth},
                                          {w1, bottom + 0.5 * kGuideThickness},
                                          {w0, bottom + 0.5 * kGuideThickness}};
    });
  }

  // The sleeve: a tube on the implant's axis, from the plate's underside to above it.
  const double sleeve_top = top + kSleeveHeight;
  auto circle = [&](double r, double z) {
    std::vector<Vector3d> loop;
    for (int j = 0; j < kRoundSamples; ++j) {
      const double angle = 2 * kPi * j / kRoundSamples;
      loop.emplace_back(axis_point.x() + r * std::cos(angle), axis_point.y() + r * std::sin(angle),
                        z);
    }
    return loop;
  };
  // Rows down, columns counter-clockwise: faces point away from the axis.
  mesh.add_grid({circle(kSleeveOuterRadius, sleeve_top), circle(kSleeveOuterRadius, bottom)}, true,
                false);
  mesh.add_grid({circle(kSleeveInnerRadius, sleeve_top), circle(kSleeveInnerRadius, bottom)}, true,
                true);
  // Rows outward, columns counter-clockwise: faces point up.
  mesh.add_grid({circle(kSleeveInnerRadius, sleeve_top), circle(kSleeveOuterRadius, sleeve_top)},
                true, false);
  mesh.add_grid({circle(kSleeveInnerRadius, bottom), circle(kSleeveOuterRadius, bottom)}, true,
                true);
  return mesh;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make_example_case <output folder>\n";
    return 2;
  }
  try {
    const std::filesystem::path folder = argv[1];
    std::filesystem::create_directories(folder);
    const Arch arch;
    make_jaw(arch).write_ply(folder / "jaw.ply", "lower jaw: dental arch with tooth 36 missing");
    make_nerve_canal(arch).write_ply(folder / "nerve_canal.ply",
                                     "left inferior alveolar canal, 2.5 mm diameter");
    make_implant().write_ply(folder / "implant.ply",
                             "implant 4 x 10 mm; platform centre at the origin, apex at z = -10");
    make_surgical_guide(arch).write_ply(folder / "surgical_guide.ply",
                                        "tooth-borne surgical guide with a sleeve at 36");
    const Vector3d platform = site(arch).platform;
    std::printf("wrote %s/{jaw,nerve_canal,implant,surgical_guide}.ply\n", folder.c_str());
    std::printf("implant platform in the jaw frame: [%.3f, %.3f, %.3f] mm, axis +z\n", platform.x(),
                platform.y(), platform.z());
  } catch (const std::exception& e) {
    std::cerr << "make_example_case: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

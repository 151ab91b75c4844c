// Writes a CT of the example case's jaw model as a DICOM series, through GDCM: what a
// school's CBCT of its plastic jaw would give, with a known geometry, so that a test can
// check that the scan drawn in the overlay lands where the case's meshes land.
//
//   make_example_ct CASE_DIR OUT_DIR
//
// reads CASE_DIR/jaw.ply and CASE_DIR/nerve_canal.ply (the example case, placed as its
// case.toml places them: at (0, −50, 0) mm in the case frame), and writes OUT_DIR/ct-NNN.dcm
// and OUT_DIR/geometry.toml (and OUT_DIR/case.toml, the example case with this CT). The scan's
// patient frame is turned and moved against the case frame (a scanner does not know where the
// marker is): T_case_patient is in geometry.toml, with the centres of four 1.5 mm steel beads set
// into the model's base, in both frames, for a registration by fiducials.
//
// Values (Hounsfield units): air −1000; the jaw's outer 1.5 mm cortical bone 1700, the
// cancellous bone inside it 450; the nerve canal 30 (soft tissue); the beads 3000. Sensor
// noise σ 25 HU from a fixed seed; partial volumes at the boundaries from 2×2×2 samples per
// voxel. Voxels 0.5 × 0.5 mm in the slice, slices every 0.6 mm.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "overlay/mesh.hpp"
#include "tests/volume/dicom_writer.hpp"

namespace {

namespace fs = std::filesystem;

constexpr double kPixelMm = 0.5;
constexpr double kSliceMm = 0.6;
constexpr double kMarginMm = 4.0;
constexpr double kCorticalMm = 1.5;
constexpr double kBeadRadiusMm = 0.75;
constexpr double kAir = -1000, kCortical = 1700, kCancellous = 450, kCanal = 30, kBead = 3000;
constexpr double kNoiseHu = 25;

// The case frame → the scanner's patient frame (LPS): the model lay on the scanner's table
// turned by 12° and tipped back, far from the scanner's origin.
Eigen::Matrix4d T_patient_case() {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = (Eigen::AngleAxisd(12.0 * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(-80.0 * M_PI / 180, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  T.topRightCorner<3, 1>() << -42.0, 118.0, -395.0;
  return T;
}

struct Triangle {
  Eigen::Vector3d a, b, c;
};

std::vector<Triangle> triangles_in_patient(const ostd::overlay::Mesh& mesh,
                                           const Eigen::Matrix4d& T_patient_mesh) {
  std::vector<Triangle> out;
  const auto at = [&](uint32_t i) {
    return (T_patient_mesh * mesh.positions[i].cast<double>().homogeneous()).head<3>().eval();
  };
  for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    out.push_back({at(mesh.indices[t]), at(mesh.indices[t + 1]), at(mesh.indices[t + 2])});
  }
  return out;
}

// Where a ray along +x from (·, y, z) crosses the triangles: the x of every crossing.
// Inside is between the 1st and 2nd, the 3rd and 4th, ... (the meshes are closed).
class XRays {
 public:
  XRays(std::vector<Triangle> triangles, double y0, double z0, double dy, double dz, int ny, int nz)
      : triangles_(std::move(triangles)), y0_(y0), z0_(z0), dy_(dy), dz_(dz), ny_(ny), nz_(nz) {
    buckets_.resize(static_cast<std::size_t>(ny) * static_cast<std::size_t>(nz));
    for (std::size_t t = 0; t < triangles_.size(); ++t) {
      const Triangle& tr = triangles_[t];
      const double ylo = std::min({tr.a.y(), tr.b.y(), tr.c.y()});
      const double yhi = std::max({tr.a.y(), tr.b.y(), tr.c.y()});
      const double zlo = std::min({tr.a.z(), tr.b.z(), tr.c.z()});
      const double zhi = std::max({tr.a.z(), tr.b.z(), tr.c.z()});
      const int j0 = std::max(0, static_cast<int>(std::floor((ylo - y0_) / dy_)));
      const int j1 = std::min(ny_ - 1, static_cast<int>(std::ceil((yhi - y0_) / dy_)));
      const int k0 = std::max(0, static_cast<int>(std::floor((zlo - z0_) / dz_)));
      const int k1 = std::min(nz_ - 1, static_cast<int>(std::ceil((zhi - z0_) / dz_)));
      for (int k = k0; k <= k1; ++k) {
        for (int j = j0; j <= j1; ++j) buckets_[bucket(j, k)].push_back(t);
      }
    }
  }
  std::size_t bucket(int j, int k) const {
    return static_cast<std::size_t>(k) * static_cast<std::size_t>(ny_) +
           static_cast<std::size_t>(j);
  }
  // Crossings of the ray at (y, z), sorted; (y, z) must lie in the bucket (j, k).
  std::vector<double> crossings(double y, double z, int j, int k) const {
    std::vector<double> xs;
    for (std::size_t t : buckets_[bucket(j, k)]) {
      const Triangle& tr = triangles_[t];
      // Barycentric test in the yz plane.
      const double d = (tr.b.y() - tr.a.y()) * (tr.c.z() - tr.a.z()) -
                       (tr.c.y() - tr.a.y()) * (tr.b.z() - tr.a.z());
      if (std::abs(d) < 1e-12) continue;
      const double u =
          ((y - tr.a.y()) * (tr.c.z() - tr.a.z()) - (tr.c.y() - tr.a.y()) * (z - tr.a.z())) / d;
      const double v =
          ((tr.b.y() - tr.a.y()) * (z - tr.a.z()) - (y - tr.a.y()) * (tr.b.z() - tr.a.z())) / d;
      if (u < 0 || v < 0 || u + v > 1) continue;
      xs.push_back(tr.a.x() + u * (tr.b.x() - tr.a.x()) + v * (tr.c.x() - tr.a.x()));
    }
    std::sort(xs.begin(), xs.end());
    return xs;
  }

 private:
  std::vector<Triangle> triangles_;
  double y0_, z0_, dy_, dz_;
  int ny_, nz_;
  std::vector<std::vector<std::size_t>> buckets_;
};

// Inside-masks sampled 2×2×2 per voxel: the fraction of each voxel inside the mesh.
std::vector<float> coverage(const XRays& rays, const Eigen::Vector3d& origin, int nx, int ny,
                            int nz) {
  std::vector<float> out(static_cast<std::size_t>(nx) * ny * nz, 0.0f);
  for (int k = 0; k < nz; ++k) {
    for (int j = 0; j < ny; ++j) {
      for (int sz = 0; sz < 2; ++sz) {
        for (int sy = 0; sy < 2; ++sy) {
          const double y = origin.y() + (j + (sy - 0.5) * 0.5) * kPixelMm;
          const double z = origin.z() + (k + (sz - 0.5) * 0.5) * kSliceMm;
          const std::vector<double> xs = rays.crossings(y, z, j, k);
          for (std::size_t c = 0; c + 1 < xs.size(); c += 2) {
            for (int sx = 0; sx < 2; ++sx) {
              const double offset = (sx - 0.5) * 0.5 * kPixelMm;
              const int i0 = std::max(
                  0, static_cast<int>(std::ceil((xs[c] - offset - origin.x()) / kPixelMm)));
              const int i1 = std::min(
                  nx - 1,
                  static_cast<int>(std::floor((xs[c + 1] - offset - origin.x()) / kPixelMm)));
              for (int i = i0; i <= i1; ++i)
                out[(static_cast<std::size_t>(k) * ny + j) * nx + i] += 0.125f;
            }
          }
        }
      }
    }
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s CASE_DIR OUT_DIR\n", argv[0]);
    return 2;
  }
  try {
    const fs::path case_dir = argv[1], out = argv[2];
    fs::create_directories(out);
    // The meshes sit at (0, −50, 0) in the case frame, as case.toml places them.
    Eigen::Matrix4d T_case_mesh = Eigen::Matrix4d::Identity();
    T_case_mesh(1, 3) = -50.0;
    const Eigen::Matrix4d T = T_patient_case();
    const std::vector<Triangle> jaw =
        triangles_in_patient(ostd::overlay::load_mesh(case_dir / "jaw.ply"), T * T_case_mesh);
    const std::vector<Triangle> canal = triangles_in_patient(
        ostd::overlay::load_mesh(case_dir / "nerve_canal.ply"), T * T_case_mesh);

    Eigen::Vector3d lo = jaw.front().a, hi = lo;
    for (const Triangle& t : jaw) {
      for (const Eigen::Vector3d& p : {t.a, t.b, t.c}) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
    }
    lo.array() -= kMarginMm;
    hi.array() += kMarginMm;
    const int nx = static_cast<int>(std::ceil((hi.x() - lo.x()) / kPixelMm)) + 1;
    const int ny = static_cast<int>(std::ceil((hi.y() - lo.y()) / kPixelMm)) + 1;
    const int nz = static_cast<int>(std::ceil((hi.z() - lo.z()) / kSliceMm)) + 1;
    const XRays jaw_rays(jaw, lo.y(), lo.z(), kPixelMm, kSliceMm, ny, nz);
    const XRays canal_rays(canal, lo.y(), lo.z(), kPixelMm, kSliceMm, ny, nz);
    const std::vector<float> in_jaw = coverage(jaw_rays, lo, nx, ny, nz);
    const std::vector<float> in_canal = coverage(canal_rays, lo, nx, ny, nz);

    // The cortical shell: voxels of the jaw within kCorticalMm of its outside, by erosion.
    const auto index = [&](int i, int j, int k) {
      return (static_cast<std::size_t>(k) * ny + j) * nx + i;
    };
    std::vector<uint8_t> core(in_jaw.size());
    for (std::size_t v = 0; v < in_jaw.size(); ++v) core[v] = in_jaw[v] >= 0.999f;
    const int steps_xy = static_cast<int>(std::lround(kCorticalMm / kPixelMm));
    for (int s = 0; s < steps_xy; ++s) {
      std::vector<uint8_t> next = core;
      for (int k = 1; k + 1 < nz; ++k) {
        for (int j = 1; j + 1 < ny; ++j) {
          for (int i = 1; i + 1 < nx; ++i) {
            if (!core[index(i, j, k)]) continue;
            const bool z_edge = s * kPixelMm < kCorticalMm - kSliceMm / 2 &&
                                (!core[index(i, j, k - 1)] || !core[index(i, j, k + 1)]);
            if (!core[index(i - 1, j, k)] || !core[index(i + 1, j, k)] ||
                !core[index(i, j - 1, k)] || !core[index(i, j + 1, k)] || z_edge) {
              next[index(i, j, k)] = 0;
            }
          }
        }
      }
      core = std::move(next);
    }

    // Four steel beads set into the jaw model's base, around the arch, for the fiducials.
    const std::array<Eigen::Vector3d, 4> beads_case = {
        Eigen::Vector3d(-21, -36, 2), Eigen::Vector3d(21, -36, 2), Eigen::Vector3d(-9, -66, 3),
        Eigen::Vector3d(11, -64, 6)};
    std::mt19937 rng(20261216);
    std::normal_distribution<double> noise(0.0, kNoiseHu);
    std::vector<int16_t> stored(static_cast<std::size_t>(nx) * ny);
    const std::string series = ostd::test::new_uid();
    for (int k = 0; k < nz; ++k) {
      for (int j = 0; j < ny; ++j) {
        for (int i = 0; i < nx; ++i) {
          const std::size_t v = index(i, j, k);
          const double jaw_fraction = in_jaw[v];
          const double bone = core[v] ? kCancellous : kCortical;
          double hu = kAir + jaw_fraction * (bone - kAir);
          hu += std::min<double>(in_canal[v], jaw_fraction) * (kCanal - bone);
          const Eigen::Vector3d p = lo + Eigen::Vector3d(i * kPixelMm, j * kPixelMm, k * kSliceMm);
          for (const Eigen::Vector3d& b : beads_case) {
            const Eigen::Vector3d bp = (T * b.homogeneous()).head<3>();
            const double inside =
                std::clamp((kBeadRadiusMm - (p - bp).norm()) / kPixelMm + 0.5, 0.0, 1.0);
            hu += inside * (kBead - hu);
          }
          hu += noise(rng);
          stored[static_cast<std::size_t>(j) * nx + i] =
              static_cast<int16_t>(std::clamp(std::lround(hu + 1024.0), -32768L, 32767L));
        }
      }
      ostd::test::CtSlice slice;
      slice.series_uid = series;
      slice.cols = nx;
      slice.rows = ny;
      slice.position = lo + Eigen::Vector3d(0, 0, k * kSliceMm);
      slice.spacing_x = slice.spacing_y = kPixelMm;
      slice.thickness = kSliceMm;
      slice.slope = 1;
      slice.intercept = -1024;
      slice.stored = stored;
      slice.description = "ostd example jaw model, CBCT-like";
      char name[32];
      std::snprintf(name, sizeof name, "ct-%03d.dcm", k);
      ostd::test::write_ct_slice(out / name, slice);
    }

    std::ofstream geometry(out / "geometry.toml");
    geometry
        << "# Written by make_example_ct: where the scan's patient frame lies in the case frame,\n"
           "# and the four beads' centres in both, for a registration by fiducials.\n";
    const Eigen::Matrix4d T_case_patient = T.inverse();
    geometry << "T_case_patient = [";
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%s%.9f", (r || c) ? ", " : "", T_case_patient(r, c));
        geometry << buf;
      }
    }
    geometry << "]\n";
    for (const Eigen::Vector3d& b : beads_case) {
      const Eigen::Vector3d bp = (T * b.homogeneous()).head<3>();
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "[[bead]]\nscan_mm = [%.4f, %.4f, %.4f]\ncase_mm = [%.4f, %.4f, %.4f]\n",
                    bp.x(), bp.y(), bp.z(), b.x(), b.y(), b.z());
      geometry << buf;
    }
    // The example case with this scan in place of the canal's mesh, placed by its beads
    // as a person who picked them in the scan would: what `make bench` times.
    std::ofstream with_ct(out / "case.toml");
    const std::string meshes = fs::absolute(case_dir).string();
    with_ct << "# Written by make_example_ct: the example case (its jaw and implant, placed as\n"
               "# its case.toml places them) with this CT, which shows the nerve canal.\n"
               "name = \"Example lower jaw with its CT\"\n\n"
               "[[object]]\nname = \"jaw\"\nmesh = \""
            << meshes
            << "/jaw.ply\"\ncolor = [0.85, 0.82, 0.75, 0.35]\nposition_mm = [0.0, -50.0, 0.0]\n\n"
               "[[object]]\nname = \"implant\"\nmesh = \""
            << meshes
            << "/implant.ply\"\ncolor = [0.72, 0.74, 0.78, 1.0]\n"
               "position_mm = [17.011, -45.171, 20.5]\n\n"
               "[volume]\npath = \".\"\ntransfer = \"canal\"\n"
               "resolution_scale = 0.5  # 60 fps at 430x240 on llvmpipe, 18 at full resolution\n"
               "roi_min_mm = [-40.0, -80.0, -5.0]\nroi_max_mm = [40.0, -20.0, 35.0]\n";
    for (const Eigen::Vector3d& b : beads_case) {
      const Eigen::Vector3d bp = (T * b.homogeneous()).head<3>();
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "\n[[volume.fiducial]]\nscan_mm = [%.4f, %.4f, %.4f]\n"
                    "case_mm = [%.4f, %.4f, %.4f]\n",
                    bp.x(), bp.y(), bp.z(), b.x(), b.y(), b.z());
      with_ct << buf;
    }
    std::printf("make_example_ct: %dx%dx%d voxels (%.1f x %.1f x %.1f mm) in %s\n", nx, ny, nz,
                nx * kPixelMm, ny * kPixelMm, nz * kSliceMm, out.string().c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_example_ct: %s\n", e.what());
    return 1;
  }
}

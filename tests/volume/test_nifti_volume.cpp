// NIfTI-1 volumes written by nibabel (Debian's python3-nibabel: another implementation of
// the format) with a known grid, placement and scaling, read back through ostd.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "daemon/common/error.hpp"
#include "daemon/volume/nifti_volume.hpp"
#include "tests/config/temp_dir.hpp"

namespace ostd::volume {
namespace {

namespace fs = std::filesystem;
using config::test_support::TempDir;

// Runs a nibabel script in `dir`; true when it succeeded.
bool nibabel(const TempDir& dir, const std::string& body) {
  const fs::path script = dir.write("make.py", "import nibabel as nib, numpy as np\n" + body);
  const std::string command =
      "cd '" + dir.path().string() + "' && /usr/bin/python3 '" + script.string() + "'";
  return std::system(command.c_str()) == 0;
}

// A 5×4×3 grid whose stored value says where it is: 100·k + 10·j + i − 50.
const std::string kGrid =
    "i, j, k = np.meshgrid(np.arange(5), np.arange(4), np.arange(3), indexing='ij')\n"
    "data = (100 * k + 10 * j + i - 50).astype(np.int16)\n";

// Voxel (i, j, k) → RAS: a sheared, scaled grid (only a sform can hold that).
const std::string kAffine =
    "aff = np.array([[0.9, 0.1, 0, -20], [0, 1.1, 0.2, 10], [0.05, 0, 1.3, 30], [0, 0, 0, 1]])\n";

TEST(NiftiVolume, ValuesAndTheSformAreReadAsNibabelWroteThem) {
  TempDir dir;
  ASSERT_TRUE(nibabel(dir, kGrid + kAffine +
                               "img = nib.Nifti1Image(data, aff)\n"
                               "img.header.set_slope_inter(2.0, -5.0)\n"
                               "img.set_sform(aff, code=1)\n"
                               "img.set_qform(None, code=0)\n"
                               "nib.save(img, 'a.nii')\n"
                               "nib.save(img, 'a.nii.gz')\n"));
  for (const char* name : {"a.nii", "a.nii.gz"}) {
    const Volume v = read_nifti(dir.path() / name);
    ASSERT_EQ(v.nx, 5) << name;
    ASSERT_EQ(v.ny, 4) << name;
    ASSERT_EQ(v.nz, 3) << name;
    for (int k = 0; k < 3; ++k) {
      for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 5; ++i) {
          ASSERT_EQ(v.at(i, j, k), 2.0f * static_cast<float>(100 * k + 10 * j + i - 50) - 5.0f)
              << name << " voxel " << i << " " << j << " " << k;
        }
      }
    }
    // RAS → LPS: x and y negated.
    Eigen::Matrix4d ras;
    ras << 0.9, 0.1, 0, -20, 0, 1.1, 0.2, 10, 0.05, 0, 1.3, 30, 0, 0, 0, 1;
    Eigen::Matrix4d lps = ras;
    lps.row(0) *= -1;
    lps.row(1) *= -1;
    EXPECT_LT((v.T_patient_voxel - lps).norm(), 1e-5) << name << "\n" << v.T_patient_voxel;
  }
}

TEST(NiftiVolume, AQformAloneIsUsed) {
  TempDir dir;
  ASSERT_TRUE(nibabel(dir, kGrid +
                               "c, s = np.cos(0.4), np.sin(0.4)\n"
                               "aff = np.array([[c * 0.5, -s * 0.5, 0, 3], [s * 0.5, c * 0.5, 0, "
                               "-4], [0, 0, 2.0, 7], [0, 0, 0, 1]])\n"
                               "img = nib.Nifti1Image(data, None)\n"
                               "img.set_qform(aff, code=1)\n"
                               "img.set_sform(None, code=0)\n"
                               "nib.save(img, 'q.nii')\n"));
  const Volume v = read_nifti(dir.path() / "q.nii");
  EXPECT_NEAR(v.spacing_mm().x(), 0.5, 1e-5);
  EXPECT_NEAR(v.spacing_mm().z(), 2.0, 1e-5);
  const Eigen::Vector4d p = v.T_patient_voxel * Eigen::Vector4d(1, 0, 0, 1);
  EXPECT_NEAR(p.x(), -(3 + std::cos(0.4) * 0.5), 1e-5);
  EXPECT_NEAR(p.y(), -(-4 + std::sin(0.4) * 0.5), 1e-5);
  EXPECT_NEAR(p.z(), 7, 1e-5);
}

std::string message_of(const fs::path& file, const ReadLimits& limits = {}) {
  try {
    read_nifti(file, limits);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(NiftiVolume, ATruncatedFileIsRefusedByName) {
  TempDir dir;
  ASSERT_TRUE(nibabel(dir, kGrid + kAffine + "nib.save(nib.Nifti1Image(data, aff), 'a.nii')\n"));
  const fs::path file = dir.path() / "a.nii";
  fs::resize_file(file, fs::file_size(file) - 20);
  const std::string m = message_of(file);
  EXPECT_NE(m.find(file.string()), std::string::npos) << m;
  EXPECT_NE(m.find("truncated"), std::string::npos) << m;
}

TEST(NiftiVolume, ATimeSeriesIsRefused) {
  TempDir dir;
  ASSERT_TRUE(nibabel(dir,
                      "data = np.zeros((4, 4, 4, 3), np.int16)\n"
                      "nib.save(nib.Nifti1Image(data, np.eye(4)), 't.nii')\n"));
  const std::string m = message_of(dir.path() / "t.nii");
  EXPECT_NE(m.find("time series"), std::string::npos) << m;
}

TEST(NiftiVolume, NotNiftiAndTooLargeAreRefused) {
  TempDir dir;
  const fs::path junk = dir.write("junk.nii", std::string(400, 'x'));
  EXPECT_NE(message_of(junk).find("not a NIfTI-1 volume"), std::string::npos);
  ASSERT_TRUE(nibabel(dir, kGrid + kAffine + "nib.save(nib.Nifti1Image(data, aff), 'a.nii')\n"));
  ReadLimits small;
  small.max_bytes = 100;
  EXPECT_NE(message_of(dir.path() / "a.nii", small).find("more than the"), std::string::npos);
  EXPECT_NE(message_of(dir.path() / "missing.nii").find("not a regular file"), std::string::npos);
}

}  // namespace
}  // namespace ostd::volume

// Calibration files: round trip, the shipped paper device, and that every kind of bad
// file is refused with a message naming the file, the key and what was expected.
#include <stdlib.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "daemon/calibration/calibration_file.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"
#include "tests/calibration/file_helpers.hpp"

namespace ostd::calibration {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::StartsWith;

using test::kPaperDevice;

using test::read;
using test::write;

// Replaces the first occurrence of `from` in `text`; fails the test if it is absent, so a
// change to the shipped file cannot silently turn a bad-file test into a good-file one.
std::string replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "fixture text not found: " << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

std::vector<std::string> entries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  return names;
}

// The error message load_calibration gives for `path`, or "" if it loaded.
std::string load_error(const fs::path& path) {
  try {
    load_calibration(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

class CalibrationFile : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "ostd-calibration-test-XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir = tmpl;
    paper_text = read(kPaperDevice);
    ASSERT_FALSE(paper_text.empty()) << kPaperDevice;
  }
  void TearDown() override { fs::remove_all(dir); }

  // Writes a variant of the shipped file and returns load_calibration's message for it.
  std::string error_for(const std::string& text, const std::string& name = "bad.yaml") {
    const fs::path p = dir / name;
    write(p, text);
    return load_error(p);
  }

  model::Calibration valid() const {
    model::Calibration c;
    c.camera = {500.5, 501.25, 321.125, 243.75, 0.125};
    c.distortion = {-0.1, 0.02, 0.001, -0.002, 0.003};
    c.image_width = 1280;
    c.image_height = 720;
    c.T_eye_cam = model::make_rigid(
        Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, -1).normalized()).toRotationMatrix(),
        Eigen::Vector3d(-121.241, 2.0144, -20.8211));
    c.scale_factor = 4.71428;
    c.display_width = 430;
    c.display_height = 240;
    return c;
  }

  fs::path dir;
  std::string paper_text;
};

TEST_F(CalibrationFile, ShippedPaperDeviceLoadsWithTableOneValues) {
  const model::Calibration c = load_calibration(kPaperDevice);
  // Exact: the file holds these decimals and the parser's strtod is correctly rounded.
  EXPECT_EQ(c.camera.fx, 520.7812);
  EXPECT_EQ(c.camera.skew, -0.1944);
  EXPECT_EQ(c.camera.cx, 330.9274);
  EXPECT_EQ(c.camera.fy, 520.6107);
  EXPECT_EQ(c.camera.cy, 237.5057);
  EXPECT_TRUE(c.distortion.is_zero());
  EXPECT_EQ(c.image_width, 640);
  EXPECT_EQ(c.image_height, 480);
  EXPECT_TRUE((c.T_eye_cam.topLeftCorner<3, 3>().isIdentity(0.0)));
  EXPECT_EQ(c.T_eye_cam(0, 3), -121.241);
  EXPECT_EQ(c.T_eye_cam(1, 3), 2.0144);
  EXPECT_EQ(c.T_eye_cam(2, 3), -20.8211);
  EXPECT_EQ(c.T_eye_cam.row(3), Eigen::RowVector4d(0, 0, 0, 1));
  EXPECT_EQ(c.scale_factor, 4.71428);
  EXPECT_EQ(c.display_width, 430);
  EXPECT_EQ(c.display_height, 240);
}

TEST_F(CalibrationFile, SaveThenLoadGivesBackEveryValueExactly) {
  const fs::path p = dir / "device.yaml";
  const model::Calibration c = valid();
  save_calibration(p, c, "spaam");
  const std::string text = read(p);
  EXPECT_THAT(text, StartsWith("%YAML:1.0"));
  EXPECT_THAT(text, HasSubstr("method: spaam"));
  EXPECT_THAT(text, HasSubstr("schema_version: 1"));
  const model::Calibration back = load_calibration(p);
  // Exact: OpenCV writes doubles with 17 significant digits, enough to round-trip.
  EXPECT_EQ(back.camera.fx, c.camera.fx);
  EXPECT_EQ(back.camera.fy, c.camera.fy);
  EXPECT_EQ(back.camera.cx, c.camera.cx);
  EXPECT_EQ(back.camera.cy, c.camera.cy);
  EXPECT_EQ(back.camera.skew, c.camera.skew);
  EXPECT_EQ(back.distortion.k1, c.distortion.k1);
  EXPECT_EQ(back.distortion.k2, c.distortion.k2);
  EXPECT_EQ(back.distortion.p1, c.distortion.p1);
  EXPECT_EQ(back.distortion.p2, c.distortion.p2);
  EXPECT_EQ(back.distortion.k3, c.distortion.k3);
  EXPECT_EQ(back.image_width, c.image_width);
  EXPECT_EQ(back.image_height, c.image_height);
  EXPECT_EQ(back.T_eye_cam, c.T_eye_cam);  // also catches a row/column-major mix-up
  EXPECT_EQ(back.scale_factor, c.scale_factor);
  EXPECT_EQ(back.display_width, c.display_width);
  EXPECT_EQ(back.display_height, c.display_height);
}

TEST_F(CalibrationFile, SavingThePaperDeviceReproducesTheShippedValues) {
  const fs::path p = dir / "paper.yaml";
  save_calibration(p, load_calibration(kPaperDevice), "paper-table-1");
  const model::Calibration a = load_calibration(kPaperDevice), b = load_calibration(p);
  EXPECT_EQ(a.camera.K(), b.camera.K());
  EXPECT_EQ(a.T_eye_cam, b.T_eye_cam);
  EXPECT_EQ(a.scale_factor, b.scale_factor);
}

TEST_F(CalibrationFile, SaveLeavesNoTemporaryFileBehind) {
  const fs::path p = dir / "device.yaml";
  save_calibration(p, valid(), "spaam");
  save_calibration(p, valid(), "spaam-again");  // replacing an existing file
  EXPECT_EQ(entries(dir), std::vector<std::string>{"device.yaml"});
  EXPECT_THAT(read(p), HasSubstr("spaam-again"));
}

TEST_F(CalibrationFile, InvalidCalibrationIsRefusedBeforeTheOldFileIsTouched) {
  const fs::path p = dir / "device.yaml";
  save_calibration(p, valid(), "spaam");
  const std::string before = read(p);

  model::Calibration bad = valid();
  bad.scale_factor = 0.0;
  try {
    save_calibration(p, bad, "spaam");
    FAIL() << "an invalid calibration was saved";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), StartsWith(p.string() + ": scale_factor: expected a number > 0"));
  }
  bad = valid();
  bad.T_eye_cam(0, 0) = 2.0;
  EXPECT_THROW(save_calibration(p, bad, "spaam"), Error);
  bad = valid();
  bad.camera.fx = -1.0;
  EXPECT_THROW(save_calibration(p, bad, "spaam"), Error);
  EXPECT_THROW(save_calibration(p, valid(), ""), Error);  // method is required

  EXPECT_EQ(read(p), before);
  EXPECT_EQ(entries(dir), std::vector<std::string>{"device.yaml"});
}

TEST_F(CalibrationFile, SaveIntoAMissingFolderNamesTheFile) {
  const fs::path p = dir / "no-such-folder" / "device.yaml";
  try {
    save_calibration(p, valid(), "spaam");
    FAIL() << "saved into a folder that does not exist";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), StartsWith(p.string() + ": cannot create a temporary file"));
  }
}

TEST_F(CalibrationFile, MissingFileIsNamed) {
  const fs::path p = dir / "absent.yaml";
  EXPECT_EQ(load_error(p), p.string() + ": cannot read calibration: No such file or directory");
}

TEST_F(CalibrationFile, EachMissingKeyIsNamed) {
  for (const std::string key : {"schema_version", "method", "date", "camera_matrix",
                                "distortion_coefficients", "image_width", "image_height",
                                "T_eye_cam", "scale_factor", "display_width", "display_height"}) {
    // Renaming the key at the start of its line removes it without disturbing the YAML.
    const std::string msg = error_for(replace(paper_text, "\n" + key + ":", "\nx_" + key + ":"));
    EXPECT_THAT(msg, StartsWith((dir / "bad.yaml").string() + ": " + key + ": missing key")) << msg;
  }
}

TEST_F(CalibrationFile, CameraMatrixMustBeThreeByThreeWithPositiveFocalLengths) {
  const fs::path bad = dir / "bad.yaml";
  const std::string expected =
      bad.string() + ": camera_matrix: expected a 3×3 matrix with fx, fy > 0";
  EXPECT_THAT(error_for(replace(paper_text, "520.7812, -0.1944", "-520.7812, -0.1944")),
              StartsWith(expected));
  EXPECT_THAT(error_for(replace(paper_text, "0., 520.6107", "0., 0.")), StartsWith(expected));
  // A 2×3 matrix.
  std::string two_by_three =
      replace(paper_text, "   rows: 3\n   cols: 3", "   rows: 2\n   cols: 3");
  two_by_three = replace(two_by_three, ",\n           0., 0., 1. ]", " ]");
  EXPECT_THAT(error_for(two_by_three), AllOf(StartsWith(expected), HasSubstr("got a 2×3 matrix")));
  // Not a camera matrix shape (last row must be 0 0 1).
  EXPECT_THAT(error_for(replace(paper_text, "0., 0., 1. ]", "0., 0., 2. ]")),
              AllOf(StartsWith(expected), HasSubstr("0 0 1")));
  // A number instead of a matrix.
  EXPECT_THAT(error_for(replace(paper_text, "camera_matrix: !!opencv-matrix",
                                "camera_matrix: 5\nunused: !!opencv-matrix")),
              AllOf(StartsWith(expected), HasSubstr("got the integer 5")));
  // Fewer data values than rows × cols.
  EXPECT_THAT(error_for(replace(paper_text, "0., 0., 1. ]", "0., 0. ]")),
              AllOf(StartsWith(expected), HasSubstr("8 data values")));
}

TEST_F(CalibrationFile, DistortionMustHaveFiveCoefficients) {
  const std::string msg = error_for(replace(replace(paper_text, "   cols: 5", "   cols: 4"),
                                            "0., 0., 0., 0., 0.", "0., 0., 0., 0."));
  EXPECT_THAT(msg, StartsWith((dir / "bad.yaml").string() +
                              ": distortion_coefficients: expected a 1×5 matrix"));
}

TEST_F(CalibrationFile, TEyeCamMustBeRigid) {
  const std::string prefix =
      (dir / "bad.yaml").string() + ": T_eye_cam: expected a rigid transform";
  // Scaled rotation.
  EXPECT_THAT(error_for(replace(paper_text, "1., 0., 0., -121.241", "1.1, 0., 0., -121.241")),
              StartsWith(prefix));
  // Reflection: orthonormal, det −1.
  EXPECT_THAT(error_for(replace(paper_text, "1., 0., 0., -121.241", "-1., 0., 0., -121.241")),
              AllOf(StartsWith(prefix), HasSubstr("det R = -1")));
  // Last row not 0 0 0 1.
  EXPECT_THAT(error_for(replace(paper_text, "0., 0., 0., 1. ]", "0., 0., 0.5, 1. ]")),
              StartsWith(prefix));
  // Wrong size.
  EXPECT_THAT(error_for(replace(paper_text, "   rows: 4\n", "   rows: 3\n")),
              StartsWith((dir / "bad.yaml").string() + ": T_eye_cam: expected a 4×4"));
}

TEST_F(CalibrationFile, ScaleFactorMustBePositive) {
  const std::string prefix = (dir / "bad.yaml").string() + ": scale_factor: expected a number > 0";
  EXPECT_THAT(error_for(replace(paper_text, "scale_factor: 4.71428", "scale_factor: 0")),
              StartsWith(prefix));
  EXPECT_THAT(error_for(replace(paper_text, "scale_factor: 4.71428", "scale_factor: -4.71428")),
              AllOf(StartsWith(prefix), HasSubstr("-4.71428")));
  EXPECT_THAT(error_for(replace(paper_text, "scale_factor: 4.71428", "scale_factor: \"big\"")),
              AllOf(StartsWith(prefix), HasSubstr("got the string \"big\"")));
}

TEST_F(CalibrationFile, SizesAreIntegersWithinWhatACameraAndADisplayCanBe) {
  const std::string bad = (dir / "bad.yaml").string();
  EXPECT_THAT(error_for(replace(paper_text, "display_width: 430", "display_width: 0")),
              StartsWith(bad + ": display_width: expected an integer from 1 to 4096, got 0"));
  EXPECT_THAT(error_for(replace(paper_text, "display_height: 240", "display_height: -240")),
              StartsWith(bad + ": display_height: expected an integer from 1 to 4096, got -240"));
  EXPECT_THAT(error_for(replace(paper_text, "display_width: 430", "display_width: 4097")),
              StartsWith(bad + ": display_width: expected an integer from 1 to 4096, got 4097"));
  EXPECT_THAT(error_for(replace(paper_text, "image_width: 640", "image_width: 640.5")),
              StartsWith(bad + ": image_width: expected an integer from 16 to 8192, got the "
                               "number 640.5"));
  EXPECT_THAT(error_for(replace(paper_text, "image_height: 480", "image_height: 0")),
              StartsWith(bad + ": image_height: expected an integer from 16 to 8192, got 0"));
}

TEST_F(CalibrationFile, UnknownSchemaVersionIsRefused) {
  EXPECT_EQ(error_for(replace(paper_text, "schema_version: 1", "schema_version: 2")),
            (dir / "bad.yaml").string() +
                ": schema_version: unknown version 2 (this ostd reads version 1)");
}

TEST_F(CalibrationFile, UnparseableFilesAreNamedNotCrashed) {
  const std::string bad = (dir / "bad.yaml").string();
  EXPECT_EQ(error_for(""), bad + ": the file is empty (expected an OpenCV YAML calibration)");
  EXPECT_EQ(error_for("this is not yaml at all {{{ ]]]\n"),
            bad + ": expected an OpenCV YAML file, whose first line is %YAML:1.0");
  EXPECT_EQ(error_for("{\"schema_version\": 1}"),
            bad + ": expected an OpenCV YAML file, whose first line is %YAML:1.0");
  EXPECT_EQ(error_for("%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: [1\n"),
            bad +
                ": not a readable OpenCV YAML file (parse error at line 4: Missing , between "
                "the elements)");
  EXPECT_EQ(error_for(std::string("%YAML:1.0\n---\n\0\xff\xfe garbage\n", 25)),
            bad + ": not a text file (expected an OpenCV YAML calibration)");
  // A YAML syntax error inside a matrix of the real file.
  EXPECT_THAT(
      error_for(replace(paper_text, "data: [ 0., 0., 0., 0., 0. ]", "data: [ 0., 0.,, 0. ]")),
      StartsWith(bad + ": not a readable OpenCV YAML file (parse error at line "));
  // A YAML document whose top level is a list, not a mapping of keys.
  EXPECT_EQ(error_for("%YAML:1.0\n---\n- 1\n- 2\n"),
            bad + ": schema_version: missing key (expected an integer)");
  // A matrix claiming a huge size must be refused by the size check, not allocated.
  EXPECT_THAT(error_for(replace(paper_text, "   rows: 4\n   cols: 4",
                                "   rows: 100000000\n   cols: 100000000")),
              StartsWith(bad + ": T_eye_cam: expected a 4×4"));
}

TEST_F(CalibrationFile, EveryTruncationOfTheShippedFileIsRefusedOrLoadsNeverCrashes) {
  // A file cut short at any byte (a failed copy over SSH): load must either throw an
  // ostd::Error naming the file or, for a cut inside the last value's digits (which YAML
  // cannot tell from a shorter number), load; it must never crash or throw anything else.
  const fs::path p = dir / "truncated.yaml";
  size_t loaded = 0;
  for (size_t n = 0; n < paper_text.size(); ++n) {
    write(p, paper_text.substr(0, n));
    try {
      load_calibration(p);
      ++loaded;
    } catch (const Error& e) {
      // "FILE: why" or, where the limits of the YAML text found it, "FILE:LINE: why".
      EXPECT_THAT(e.what(), StartsWith(p.string() + ":")) << "cut at byte " << n;
    }
  }
  // Only cuts inside the trailing "display_height: 240\n" can still load ("24", "2", "240").
  EXPECT_LE(loaded, 3u);
}

// The keys added for the store and SPAAM: display_projection, camera_id, display_id and
// residuals.rms_px.

Eigen::Matrix<double, 3, 4> spaam_like_projection() {
  // K_display [R | t] with awkward decimals, so that a lossy write would show.
  Eigen::Matrix3d K;
  K << 512.123456789, -0.25, 215.3, 0, 509.87654321, 120.7, 0, 0, 1;
  Eigen::Matrix<double, 3, 4> Rt;
  Rt.leftCols<3>() =
      Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix();
  Rt.col(3) = Eigen::Vector3d(-121.241, 2.0144, 380.1 / 3.0);
  return K * Rt;
}

TEST_F(CalibrationFile, RecordRoundTripsEveryNewKeyBitExactly) {
  const fs::path p = dir / "spaam.yaml";
  CalibrationRecord r;
  r.calibration = valid();
  r.calibration.P_display_cam = spaam_like_projection();
  r.method = "spaam";
  r.date = "2026-01-14T09:30:12Z";
  r.camera_id = "v4l2:usb-046d_0825-video-index0";
  r.display_id = "kopin-lcos-430x240";
  r.rms_px = 0.1 + 0.2;  // 0.30000000000000004: needs all 17 digits
  save_calibration_record(p, r);
  const CalibrationRecord back = load_calibration_record(p);
  ASSERT_TRUE(back.calibration.P_display_cam.has_value());
  EXPECT_EQ(*back.calibration.P_display_cam, *r.calibration.P_display_cam);  // bit for bit
  EXPECT_EQ(back.camera_id, r.camera_id);
  EXPECT_EQ(back.display_id, r.display_id);
  EXPECT_EQ(back.rms_px, r.rms_px);
  EXPECT_EQ(back.method, "spaam");
  EXPECT_EQ(back.date, r.date);
  EXPECT_TRUE(same_record(back, r));
  // The model loader sees the projection as well.
  EXPECT_EQ(*load_calibration(p).P_display_cam, *r.calibration.P_display_cam);
}

TEST_F(CalibrationFile, NewKeysAreOptionalWithTheirDefaults) {
  // The shipped file without them (as every file before them was): same meaning as always.
  std::string old = paper_text;
  for (const std::string key : {"camera_id", "display_id"}) {
    const size_t at = old.find("\n" + key + ":");
    if (at != std::string::npos) old.erase(at + 1, old.find('\n', at + 1) - at);
  }
  const fs::path p = dir / "old.yaml";
  write(p, old);
  const CalibrationRecord r = load_calibration_record(p);
  EXPECT_EQ(r.camera_id, "unknown");
  EXPECT_EQ(r.display_id, "unknown");
  EXPECT_FALSE(r.rms_px.has_value());
  EXPECT_FALSE(r.calibration.P_display_cam.has_value());
  EXPECT_EQ(r.method, "paper-table-1");
  // save_calibration (no record) writes "unknown" ids and no residuals.
  save_calibration(dir / "saved.yaml", valid(), "eye");
  const CalibrationRecord saved = load_calibration_record(dir / "saved.yaml");
  EXPECT_EQ(saved.camera_id, "unknown");
  EXPECT_FALSE(saved.rms_px.has_value());
  EXPECT_THAT(saved.date, ::testing::MatchesRegex("[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9:]{8}Z"));
}

TEST_F(CalibrationFile, ShippedPaperDeviceNamesItsCameraAndDisplay) {
  const CalibrationRecord r = load_calibration_record(kPaperDevice);
  EXPECT_EQ(r.camera_id, "logitech-c905");
  EXPECT_EQ(r.display_id, "kopin-lcos-430x240");
  EXPECT_FALSE(r.rms_px.has_value()) << "Table 1 gives no residuals";
}

std::string projection_yaml(const std::string& data) {
  return "display_projection: !!opencv-matrix\n   rows: 3\n   cols: 4\n   dt: d\n   data: [ " +
         data + " ]\ndisplay_width: 430";
}

TEST_F(CalibrationFile, DisplayProjectionMustBeAFiniteRankThreeMatrix) {
  const std::string bad = (dir / "bad.yaml").string();
  const auto with = [&](const std::string& data) {
    return error_for(replace(paper_text, "display_width: 430", projection_yaml(data)));
  };
  EXPECT_EQ(with("500., 0., 215., 0., 0., 500., 120., 0., 0., 0., 1., 0."), "");
  EXPECT_EQ(with("500., 0., 215., 0., 1000., 0., 430., 0., 0., 0., 1., 0."),
            bad +
                ": display_projection: expected a 3×4 matrix of rank 3 (display pixels ← "
                "tracking-camera mm), got rank 2");
  EXPECT_THAT(with("0., 0., 0., 0., 0., 0., 0., 0., 0., 0., 0., 0."), HasSubstr("got rank 0"));
  EXPECT_THAT(with("500., 0., 215., 0., 0., 500., 120., 0., 0., 0., .nan, 0."),
              StartsWith(bad + ": display_projection: expected a 3×4 matrix"));
  EXPECT_THAT(with("500., 0., 215., 0., 0., 500., 120., 0."),
              StartsWith(bad + ": display_projection: expected a 3×4 matrix"));

  CalibrationRecord r;
  r.calibration = valid();
  r.method = "spaam";
  r.calibration.P_display_cam = Eigen::Matrix<double, 3, 4>::Zero();
  EXPECT_THROW(save_calibration_record(dir / "never.yaml", r), Error);
  EXPECT_FALSE(fs::exists(dir / "never.yaml"));
}

TEST_F(CalibrationFile, AProjectionMakesTEyeCamAndScaleOptional) {
  std::string text =
      replace(paper_text, "display_width: 430",
              projection_yaml("500., 0., 215., 0., 0., 500., 120., 0., 0., 0., 1., 0."));
  text = replace(text, "\nT_eye_cam:", "\nx_T_eye_cam:");
  text = replace(text, "\nscale_factor:", "\nx_scale_factor:");
  EXPECT_EQ(error_for(text), "");
  const model::Calibration c = load_calibration(dir / "bad.yaml");
  EXPECT_TRUE(c.T_eye_cam.isIdentity(0.0));
  EXPECT_EQ(c.scale_factor, 1.0);
  ASSERT_TRUE(c.P_display_cam.has_value());
  EXPECT_EQ((*c.P_display_cam)(0, 0), 500.0);
}

TEST_F(CalibrationFile, IdsAndResidualsAreChecked) {
  const std::string bad = (dir / "bad.yaml").string();
  EXPECT_EQ(error_for(replace(paper_text, "camera_id: \"logitech-c905\"", "camera_id: \"\"")),
            bad +
                ": camera_id: expected a non-empty string (or no camera_id key at all), got an "
                "empty string");
  EXPECT_EQ(error_for(replace(paper_text, "display_id: \"kopin-lcos-430x240\"", "display_id: 7")),
            bad +
                ": display_id: expected a non-empty string (or no display_id key at all), got "
                "the integer 7");
  EXPECT_EQ(error_for(replace(paper_text, "display_width: 430",
                              "residuals:\n   rms_px: -0.5\ndisplay_width: 430")),
            bad + ": residuals.rms_px: expected a number >= 0, got -0.5");
  EXPECT_EQ(error_for(replace(paper_text, "display_width: 430",
                              "residuals:\n   rms_px: \"small\"\ndisplay_width: 430")),
            bad + ": residuals.rms_px: expected a number >= 0, got the string \"small\"");
  EXPECT_EQ(
      error_for(replace(paper_text, "display_width: 430", "residuals: 0.4\ndisplay_width: 430")),
      bad + ": residuals: expected a mapping such as {rms_px: 0.4}, got the number 0.4");
  // Other residuals a solver adds are kept out of the way, not refused.
  EXPECT_EQ(error_for(replace(paper_text, "display_width: 430",
                              "residuals:\n   rms_px: 0.25\n   rms_mm: 0.1\ndisplay_width: 430")),
            "");
  EXPECT_EQ(load_calibration_record(dir / "bad.yaml").rms_px, 0.25);
}

// ---- input hardening: limits before OpenCV's parser sees a byte -----------------------

// OpenCV's YAML parser recursed once per level: 40 000 levels (80 KB) overflowed the stack.
TEST_F(CalibrationFile, DeepNestingIsRefusedAtItsLineBeforeOpenCvParsesIt) {
  const std::string bad = (dir / "bad.yaml").string();
  const std::string nested = "%YAML:1.0\n---\nschema_version: 1\nx: " + std::string(40000, '[') +
                             std::string(40000, ']') + "\n";
  EXPECT_EQ(error_for(nested),
            bad +
                ":4: nested more than 16 levels deep (a calibration is four); refused before "
                "parsing");
  std::string dashes = "%YAML:1.0\n---\nx: ";
  for (int i = 0; i < 40000; ++i) dashes += "- ";
  EXPECT_THAT(error_for(dashes + "1\n"), StartsWith(bad + ":3: nested more than 16 levels"));
  std::string keys = "%YAML:1.0\n---\n";
  for (int i = 0; i < 40000; ++i) keys += "a: ";
  EXPECT_THAT(error_for(keys + "1\n"), StartsWith(bad + ":3: nested more than 16 levels"));
  std::string indented = "%YAML:1.0\n---\n";
  for (int i = 0; i < 20; ++i) indented += std::string(i, ' ') + "k" + std::to_string(i) + ":\n";
  EXPECT_THAT(error_for(indented), StartsWith(bad + ":19: nested more than 16 levels"));
  // Flow collections spanning lines count as one nesting.
  EXPECT_THAT(error_for("%YAML:1.0\n---\nx: [\n [ {a: " + std::string(20, '[') + "\n"),
              StartsWith(bad + ":4: nested more than 16 levels"));
}

TEST_F(CalibrationFile, AKeyWrittenTwiceIsRefusedNamingBothLines) {
  const std::string bad = (dir / "bad.yaml").string();
  EXPECT_EQ(error_for(paper_text + "scale_factor: 2.0\n"),
            bad +
                ":42: scale_factor: written twice in one mapping (also on line 39); which one "
                "is meant cannot be told, so neither is taken");
  EXPECT_EQ(error_for(replace(paper_text, "   rows: 3\n", "   rows: 3\n   rows: 3\n")),
            bad +
                ":19: rows: written twice in one mapping (also on line 18); which one is "
                "meant cannot be told, so neither is taken");
  EXPECT_THAT(error_for(replace(paper_text, "display_width: 430",
                                "residuals: {rms_px: 0.5, rms_px: 0.25}\ndisplay_width: 430")),
              StartsWith(bad + ":40: rms_px: written twice in one mapping (also on line 40)"));
  // The same key in two different mappings is not a duplicate: every matrix has rows.
  EXPECT_EQ(error_for(paper_text), "");
}

TEST_F(CalibrationFile, IntegersOutsideIntOrWithALeadingZeroAreRefusedNotWrapped) {
  const std::string bad = (dir / "bad.yaml").string();
  // 4294967297 = 2^32 + 1: OpenCV stores it in an int, where it is 1.
  EXPECT_EQ(error_for(replace(paper_text, "display_width: 430", "display_width: 4294967297")),
            bad +
                ":40: display_width: integer 4294967297 is out of range (-2147483648 to "
                "2147483647)");
  EXPECT_EQ(error_for(replace(paper_text, "   rows: 3", "   rows: -99999999999")),
            bad + ":18: rows: integer -99999999999 is out of range (-2147483648 to 2147483647)");
  EXPECT_EQ(error_for(replace(paper_text, "image_width: 640", "image_width: 0640")),
            bad +
                ":29: image_width: integer 0640 has a leading zero, which OpenCV reads as "
                "octal; write it without");
  EXPECT_EQ(error_for(replace(paper_text, "data: [ 0., 0., 0., 0., 0. ]",
                              "data: [ 0, 0, 0, 0, 99999999999 ]")),
            bad + ":28: data: integer 99999999999 is out of range (-2147483648 to 2147483647)");
}

TEST_F(CalibrationFile, NumbersBeyondAnyCameraOrDisplayAreRefused) {
  const std::string bad = (dir / "bad.yaml").string();
  EXPECT_EQ(error_for(replace(paper_text, "scale_factor: 4.71428", "scale_factor: 1e300")),
            bad + ": scale_factor: expected a number > 0 and at most 1000, got 1e+300");
  EXPECT_EQ(error_for(replace(paper_text, "scale_factor: 4.71428", "scale_factor: 1000")), "");
  EXPECT_THAT(error_for(replace(paper_text, "520.7812, -0.1944", "5.2e7, -0.1944")),
              StartsWith(bad + ": camera_matrix: expected a 3×3 matrix with fx, fy > 0 (every "
                               "entry within ±1000000 px), got fx = 52000000"));
  EXPECT_EQ(error_for(replace(paper_text, "-121.241", "-1.2e6")),
            bad +
                ": T_eye_cam: expected a translation within 100000 mm, got (-1200000, 2.0144, "
                "-20.8211)");
}

// Found by make fuzz: OpenCV's parser dropped keys indented less than the first one
// without a word, looped for ever on "%YAML:1.0\n L:1\n--\n-", and threw a
// std::length_error (not its own exception) on an empty key.
TEST_F(CalibrationFile, AnIndentedTopLevelAndAnEmptyKeyAreRefused) {
  const std::string bad = (dir / "bad.yaml").string();
  EXPECT_EQ(error_for("%YAML:1.0\n L:1\n--\n-"),
            bad +
                ":2: the top level is indented by 1 spaces; it must start at the beginning of "
                "the line");
  EXPECT_EQ(error_for("%YAML:1.\n---A:1\n--\n-"),
            bad + ":2: text after --- on its line; a document's content starts on the next line");
  EXPECT_EQ(error_for(replace(paper_text, "   dt: d\n", "   : d\n")),
            bad + ":20: a key with no name before its ':'");
}

TEST_F(CalibrationFile, TagsOtherThanOpenCvMatricesAreRefused) {
  EXPECT_EQ(error_for(replace(paper_text, "display_width: 430",
                              "blob: !!binary |\n   AAAA\ndisplay_width: 430")),
            (dir / "bad.yaml").string() +
                ":40: tag !!binary is not one a calibration uses (matrices are !!opencv-matrix)");
}

TEST_F(CalibrationFile, OnlyARegularFileWithinTheCapIsRead) {
  const fs::path fifo = dir / "fifo.yaml";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_EQ(load_error(fifo),
            fifo.string() + ": cannot read calibration: not a regular file (a FIFO)");
  EXPECT_EQ(load_error("/dev/zero"),
            "/dev/zero: cannot read calibration: not a regular file (a character device)");
  const fs::path big = dir / "big.yaml";
  write(big, paper_text + "# " + std::string(kMaxCalibrationBytes, 'x') + "\n");
  EXPECT_THAT(load_error(big), StartsWith(big.string() + ": calibration too large: "));
  EXPECT_THAT(load_error(big), HasSubstr("(at most 256 KiB)"));
}

}  // namespace
}  // namespace ostd::calibration

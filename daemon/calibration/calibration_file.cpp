#include "daemon/calibration/calibration_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <vector>

#include <Eigen/SVD>
#include <opencv2/core.hpp>

#include "daemon/calibration/yaml_limits.hpp"
#include "daemon/common/bounded_file.hpp"
#include "daemon/common/error.hpp"
#include "daemon/model/transform.hpp"

namespace ostd::calibration {

namespace fs = std::filesystem;

namespace {

// Bounds of the numbers a calibration holds, beyond being finite: what a camera or a
// display can be. Each is far outside any real device, and keeps what check-config calls
// valid inside what the renderer can draw (a scale factor of 1e300 made the depth of
// Eq. 10 overflow).
constexpr double kMaxPixels = 1e6;                       // |entries of K| in pixels
constexpr double kMaxTranslationMm = 1e5;                // T_eye_cam: 100 m
constexpr double kMaxScaleFactor = 1000;                 // Eq. 8: the paper's device has 4.7
constexpr int kMinImageSide = 16, kMaxImageSide = 8192;  // the bounds of camera.width/height

// Singular values below this fraction of the largest count as zero when checking the
// rank of display_projection: far above double rounding, far below any usable projection
// (whose smallest singular value is about 1e-5 of its largest for the paper's device).
constexpr double kRankTolerance = 1e-12;

std::string format_number(double v) {
  std::ostringstream out;
  out.precision(10);
  out << v;
  return out.str();
}

std::string integer_range(int lo, int hi) {
  return "an integer from " + std::to_string(lo) + " to " + std::to_string(hi);
}

// What a node holds, for "expected X, got Y" messages.
std::string describe(const cv::FileNode& n) {
  if (n.isInt()) return "the integer " + std::to_string(static_cast<int>(n));
  if (n.isReal()) return "the number " + format_number(static_cast<double>(n));
  if (n.isString()) return "the string \"" + static_cast<std::string>(n) + "\"";
  if (n.isSeq()) return "a sequence";
  if (n.isMap()) return "a mapping";
  return "nothing";
}

// Reads the keys of one document, naming `where` (the file) in every message.
class Reader {
 public:
  Reader(const std::string& where, const cv::FileNode& root) : where_(where), root_(root) {}

  [[noreturn]] void fail(std::string_view key, const std::string& what) const {
    throw Error(where_ + ": " + std::string(key) + ": " + what);
  }

  bool has(const char* key) const {
    if (!root_.isMap()) return false;
    const cv::FileNode n = root_[key];
    return !n.empty() && !n.isNone();
  }

  cv::FileNode node(const char* key, const std::string& expected) const {
    // A root that is not a mapping (a bare scalar or list) has no keys at all.
    cv::FileNode n = root_.isMap() ? root_[key] : cv::FileNode();
    if (n.empty() || n.isNone()) fail(key, "missing key (expected " + expected + ")");
    return n;
  }

  int integer(const char* key, const std::string& expected) const {
    const cv::FileNode n = node(key, expected);
    if (!n.isInt()) fail(key, "expected " + expected + ", got " + describe(n));
    return static_cast<int>(n);
  }

  int integer_in(const char* key, int lo, int hi) const {
    const std::string expected = integer_range(lo, hi);
    const int v = integer(key, expected);
    if (v < lo || v > hi) fail(key, "expected " + expected + ", got " + std::to_string(v));
    return v;
  }

  double number(const char* key, const std::string& expected) const {
    const cv::FileNode n = node(key, expected);
    if (!n.isInt() && !n.isReal()) fail(key, "expected " + expected + ", got " + describe(n));
    return static_cast<double>(n);
  }

  std::string string(const char* key) const {
    const std::string expected = "a string";
    const cv::FileNode n = node(key, expected);
    if (!n.isString()) fail(key, "expected " + expected + ", got " + describe(n));
    return static_cast<std::string>(n);
  }

  // An optional string key: `fallback` when the key is absent, never an empty string.
  std::string identifier(const char* key, const std::string& fallback) const {
    if (!has(key)) return fallback;
    const std::string expected = "a non-empty string (or no " + std::string(key) + " key at all)";
    const cv::FileNode n = root_[key];
    if (!n.isString()) fail(key, "expected " + expected + ", got " + describe(n));
    std::string value = static_cast<std::string>(n);
    if (value.empty()) fail(key, "expected " + expected + ", got an empty string");
    return value;
  }

  // residuals: a mapping of the solver's residuals, of which ostd reads rms_px. Other
  // keys a solver adds (rms_mm, per-view errors) are for people and are left alone.
  std::optional<double> rms_px() const {
    if (!has("residuals")) return std::nullopt;
    const cv::FileNode n = root_["residuals"];
    if (!n.isMap()) {
      fail("residuals", "expected a mapping such as {rms_px: 0.4}, got " + describe(n));
    }
    const cv::FileNode rms = n["rms_px"];
    if (rms.empty() || rms.isNone()) return std::nullopt;
    if (!rms.isInt() && !rms.isReal()) {
      fail("residuals.rms_px", "expected a number >= 0, got " + describe(rms));
    }
    return static_cast<double>(rms);
  }

  // An !!opencv-matrix of exactly rows×cols (or cols×rows when `either_way`) single-channel
  // numbers, returned as doubles. The size is checked before OpenCV allocates anything,
  // so a corrupt "rows: 100000000" is a message, not an allocation.
  cv::Mat_<double> matrix(const char* key, int rows, int cols, const std::string& expected,
                          bool either_way = false) const {
    const cv::FileNode n = node(key, expected);
    if (!n.isMap()) fail(key, "expected " + expected + ", got " + describe(n));
    const cv::FileNode r = n["rows"], c = n["cols"], dt = n["dt"], data = n["data"];
    if (!r.isInt() || !c.isInt() || !dt.isString() || !data.isSeq()) {
      fail(key, "expected " + expected + " (an !!opencv-matrix with rows, cols, dt and data)");
    }
    const int got_rows = static_cast<int>(r), got_cols = static_cast<int>(c);
    const bool size_ok = (got_rows == rows && got_cols == cols) ||
                         (either_way && got_rows == cols && got_cols == rows);
    if (!size_ok) {
      fail(key, "expected " + expected + ", got a " + std::to_string(got_rows) + "×" +
                    std::to_string(got_cols) + " matrix");
    }
    const std::string type = static_cast<std::string>(dt);
    if (type != "d" && type != "f") {
      fail(key, "expected " + expected + " of dt d or f (floating point), got dt " + type);
    }
    if (data.size() != static_cast<size_t>(rows) * static_cast<size_t>(cols)) {
      fail(key, "expected " + expected + ", got " + std::to_string(data.size()) +
                    " data values for " + std::to_string(rows * cols) + " entries");
    }
    cv::Mat m;
    n >> m;
    cv::Mat_<double> out;
    m.convertTo(out, CV_64F);
    if (!cv::checkRange(out)) fail(key, "expected " + expected + " of finite numbers");
    return out.reshape(1, got_rows);
  }

 private:
  const std::string& where_;
  cv::FileNode root_;
};

// The rules a calibration must satisfy, whether it comes from a file or is about to be
// written to one. `where` prefixes every message.
void validate(const std::string& where, const model::Calibration& c) {
  const auto fail = [&](std::string_view key, const std::string& what) {
    throw Error(where + ": " + std::string(key) + ": " + what);
  };
  const model::Intrinsics& k = c.camera;
  const auto pixels = [](double v) { return std::isfinite(v) && std::abs(v) <= kMaxPixels; };
  if (!(pixels(k.fx) && pixels(k.fy) && pixels(k.cx) && pixels(k.cy) && pixels(k.skew)) ||
      !(k.fx > 0.0) || !(k.fy > 0.0)) {
    fail("camera_matrix", "expected a 3×3 matrix with fx, fy > 0 (every entry within ±" +
                              format_number(kMaxPixels) + " px), got fx = " + format_number(k.fx) +
                              ", fy = " + format_number(k.fy) + ", cx = " + format_number(k.cx) +
                              ", cy = " + format_number(k.cy) +
                              ", skew = " + format_number(k.skew));
  }
  const model::Distortion& d = c.distortion;
  if (!(std::isfinite(d.k1) && std::isfinite(d.k2) && std::isfinite(d.p1) && std::isfinite(d.p2) &&
        std::isfinite(d.k3))) {
    fail("distortion_coefficients", "expected a 1×5 matrix (k1 k2 p1 p2 k3) of finite numbers");
  }
  const auto in_range = [&](const char* key, int v, int lo, int hi) {
    if (v < lo || v > hi)
      fail(key, "expected " + integer_range(lo, hi) + ", got " + std::to_string(v));
  };
  in_range("image_width", c.image_width, kMinImageSide, kMaxImageSide);
  in_range("image_height", c.image_height, kMinImageSide, kMaxImageSide);
  if (!model::is_rigid(c.T_eye_cam)) {
    const Eigen::Matrix3d R = c.T_eye_cam.topLeftCorner<3, 3>();
    std::ostringstream got;
    got.precision(6);
    got << "max |RᵀR − I| = "
        << ((R.transpose() * R) - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff()
        << ", det R = " << R.determinant() << ", last row = " << c.T_eye_cam.row(3);
    fail("T_eye_cam",
         "expected a rigid transform (R orthonormal, det R = +1, last row 0 0 0 1, within " +
             format_number(model::kRigidTolerance) + "), got " + got.str());
  }
  if (c.T_eye_cam.topRightCorner<3, 1>().cwiseAbs().maxCoeff() > kMaxTranslationMm) {
    fail("T_eye_cam", "expected a translation within " + format_number(kMaxTranslationMm) +
                          " mm, got (" + format_number(c.T_eye_cam(0, 3)) + ", " +
                          format_number(c.T_eye_cam(1, 3)) + ", " +
                          format_number(c.T_eye_cam(2, 3)) + ")");
  }
  if (!(std::isfinite(c.scale_factor) && c.scale_factor > 0.0 &&
        c.scale_factor <= kMaxScaleFactor)) {
    fail("scale_factor", "expected a number > 0 and at most " + format_number(kMaxScaleFactor) +
                             ", got " + format_number(c.scale_factor));
  }
  // The renderer's real limit (GL_MAX_RENDERBUFFER_SIZE) needs a GL context and is
  // checked where the display opens; this bound is what every GL ES 3 device ostd runs on
  // is expected to draw, so that check-config's "valid" holds there too.
  in_range("display_width", c.display_width, 1, kMaxDisplaySide);
  in_range("display_height", c.display_height, 1, kMaxDisplaySide);
  if (c.P_display_cam) {
    const Eigen::Matrix<double, 3, 4>& P = *c.P_display_cam;
    const std::string expected = "a 3×4 matrix of rank 3 (display pixels ← tracking-camera mm)";
    if (!P.allFinite()) fail("display_projection", "expected " + expected + " of finite numbers");
    // A rank-deficient P maps whole lines of space to one pixel: a DLT on degenerate
    // alignments gives one, and drawing with it would collapse the overlay.
    const Eigen::Vector3d sigma = Eigen::JacobiSVD<Eigen::Matrix<double, 3, 4>>(P).singularValues();
    int rank = 0;
    for (int i = 0; i < 3; ++i) rank += sigma(i) > kRankTolerance * sigma(0) ? 1 : 0;
    if (rank < 3) {
      fail("display_projection", "expected " + expected + ", got rank " + std::to_string(rank));
    }
  }
}

// The rules for what the file says besides the model.
void validate_record(const std::string& where, const CalibrationRecord& r) {
  validate(where, r.calibration);
  const auto fail = [&](std::string_view key, const std::string& what) {
    throw Error(where + ": " + std::string(key) + ": " + what);
  };
  if (r.method.empty()) fail("method", "expected a non-empty string");
  if (r.camera_id.empty())
    fail("camera_id", "expected a non-empty string (\"unknown\" if not known)");
  if (r.display_id.empty()) {
    fail("display_id", "expected a non-empty string (\"unknown\" if not known)");
  }
  if (r.rms_px && !(std::isfinite(*r.rms_px) && *r.rms_px >= 0.0)) {
    fail("residuals.rms_px", "expected a number >= 0, got " + format_number(*r.rms_px));
  }
}

// What OpenCV's exception says, in words for the message. Its YAML parser puts the
// location and reason, "(4): Missing , between the elements", where the function name
// usually goes, and the parser's own function name in err.
std::string opencv_reason(const cv::Exception& e) {
  if (e.code == cv::Error::StsParseError) {
    const size_t close = e.func.find("): ");
    if (!e.func.empty() && e.func.front() == '(' && close != std::string::npos) {
      return "parse error at line " + e.func.substr(1, close - 1) + ": " + e.func.substr(close + 3);
    }
    return "parse error: " + e.func;
  }
  return e.err;
}

// Parses and checks one calibration document held in memory.
CalibrationRecord parse(const std::string& where, const std::string& text) {
  // Caught here rather than by OpenCV, whose messages for these cases (an assertion on
  // its buffer, "unsupported format") do not tell the reader what is wrong with the file.
  if (text.empty())
    throw Error(where + ": the file is empty (expected an OpenCV YAML calibration)");
  if (text.find('\0') != std::string::npos) {
    throw Error(where + ": not a text file (expected an OpenCV YAML calibration)");
  }
  if (text.rfind("%YAML", 0) != 0) {
    throw Error(where + ": expected an OpenCV YAML file, whose first line is %YAML:1.0");
  }
  if (text.size() > kMaxCalibrationBytes) {
    throw Error(where + ": calibration too large: " + describe_bytes(text.size()) + " (at most " +
                describe_bytes(kMaxCalibrationBytes) + ")");
  }
  check_yaml_limits(where, text);
  CalibrationRecord record;
  model::Calibration& c = record.calibration;
  try {
    cv::FileStorage storage(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    if (!storage.isOpened()) throw Error(where + ": not an OpenCV YAML file (cannot parse it)");
    const Reader in(where, storage.root());

    const int version = in.integer("schema_version", "an integer");
    if (version != kSchemaVersion) {
      in.fail("schema_version", "unknown version " + std::to_string(version) +
                                    " (this ostd reads version " + std::to_string(kSchemaVersion) +
                                    ")");
    }
    record.method = in.string("method");
    record.date = in.string("date");
    record.camera_id = in.identifier("camera_id", "unknown");
    record.display_id = in.identifier("display_id", "unknown");
    record.rms_px = in.rms_px();

    const std::string k_expected = "a 3×3 matrix with fx, fy > 0";
    const cv::Mat_<double> K = in.matrix("camera_matrix", 3, 3, k_expected);
    // Eq. 3's shape; anything else below the first row is not a pinhole camera matrix.
    if (K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
      in.fail("camera_matrix",
              "expected " + k_expected + " of the form [fx skew cx; 0 fy cy; 0 0 1]");
    }
    c.camera = {K(0, 0), K(1, 1), K(0, 2), K(1, 2), K(0, 1)};

    // 5×1 is accepted as well: OpenCV's calibration functions hand out either.
    const cv::Mat_<double> D = in.matrix("distortion_coefficients", 1, 5,
                                         "a 1×5 matrix (k1 k2 p1 p2 k3)", /*either_way=*/true);
    c.distortion = {D(0), D(1), D(2), D(3), D(4)};

    c.image_width = in.integer_in("image_width", kMinImageSide, kMaxImageSide);
    c.image_height = in.integer_in("image_height", kMinImageSide, kMaxImageSide);

    if (in.has("display_projection")) {
      const cv::Mat_<double> P = in.matrix("display_projection", 3, 4,
                                           "a 3×4 matrix (display pixels ← tracking-camera mm)");
      Eigen::Matrix<double, 3, 4> p;
      for (int r = 0; r < 3; ++r) {
        for (int col = 0; col < 4; ++col) p(r, col) = P(r, col);
      }
      c.P_display_cam = p;
    }
    // A measured projection replaces T_eye_cam and the scale factor for drawing (see
    // model::Calibration), so a file that has one need not carry them.
    const bool geometry_required = !c.P_display_cam.has_value();
    if (geometry_required || in.has("T_eye_cam")) {
      const cv::Mat_<double> T = in.matrix("T_eye_cam", 4, 4, "a 4×4 rigid transform");
      for (int r = 0; r < 4; ++r) {
        for (int col = 0; col < 4; ++col) c.T_eye_cam(r, col) = T(r, col);
      }
    }
    if (geometry_required || in.has("scale_factor")) {
      c.scale_factor = in.number("scale_factor", "a number > 0");
    }
    c.display_width = in.integer_in("display_width", 1, kMaxDisplaySide);
    c.display_height = in.integer_in("display_height", 1, kMaxDisplaySide);
  } catch (const cv::Exception& e) {
    // OpenCV's parser reports truncated or corrupt YAML by throwing; its err text says
    // what it choked on, and the file name makes it actionable.
    throw Error(where + ": not a readable OpenCV YAML file (" + opencv_reason(e) + ")");
  } catch (const std::length_error& e) {
    // The parser has thrown the standard library's errors too, on texts the limits above
    // let through (fuzzing found one); whatever it was, it is a file it cannot read.
    throw Error(where + ": not a readable OpenCV YAML file (its parser failed: " + e.what() + ")");
  }
  validate_record(where, record);
  return record;
}

std::string read_file(const fs::path& path) {
  return read_bounded_file(path, "calibration", kMaxCalibrationBytes);
}

// Writes a matrix row by row, as !!opencv-matrix lays out its data.
template <int Rows, int Cols>
cv::Mat to_mat(const Eigen::Matrix<double, Rows, Cols>& m) {
  cv::Mat out(Rows, Cols, CV_64F);
  for (int r = 0; r < Rows; ++r) {
    for (int c = 0; c < Cols; ++c) out.at<double>(r, c) = m(r, c);
  }
  return out;
}

std::string to_yaml(const CalibrationRecord& record) {
  const model::Calibration& c = record.calibration;
  cv::FileStorage out(
      ".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  out.writeComment(
      "ostd calibration (see config/calibration/README.md). T_eye_cam maps tracking-camera "
      "coordinates into eye coordinates; millimetres, radians, pixels.");
  out << "schema_version" << kSchemaVersion;
  out << "method" << record.method;
  out << "date" << (record.date.empty() ? utc_now_iso() : record.date);
  out << "camera_id" << record.camera_id;
  out << "display_id" << record.display_id;
  if (record.rms_px)
    out << "residuals"
        << "{"
        << "rms_px" << *record.rms_px << "}";
  out << "camera_matrix" << to_mat(c.camera.K());
  const model::Distortion& d = c.distortion;
  out << "distortion_coefficients" << cv::Mat(cv::Matx<double, 1, 5>(d.k1, d.k2, d.p1, d.p2, d.k3));
  out << "image_width" << c.image_width;
  out << "image_height" << c.image_height;
  out << "T_eye_cam" << to_mat(c.T_eye_cam);
  out << "scale_factor" << c.scale_factor;
  if (c.P_display_cam) out << "display_projection" << to_mat(*c.P_display_cam);
  out << "display_width" << c.display_width;
  out << "display_height" << c.display_height;
  return out.releaseAndGetString();
}

void write_all(int fd, const std::string& bytes, const std::string& what) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw Error(what + ": cannot write: " + std::strerror(errno));
    }
    done += static_cast<size_t>(n);
  }
}

void fsync_directory(const fs::path& dir, const std::string& where) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw Error(where + ": cannot open its folder to sync it: " + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) throw Error(where + ": cannot sync its folder: " + std::strerror(err));
}

}  // namespace

bool same_calibration(const model::Calibration& a, const model::Calibration& b) {
  const model::Intrinsics &ka = a.camera, &kb = b.camera;
  const model::Distortion &da = a.distortion, &db = b.distortion;
  return ka.fx == kb.fx && ka.fy == kb.fy && ka.cx == kb.cx && ka.cy == kb.cy &&
         ka.skew == kb.skew && da.k1 == db.k1 && da.k2 == db.k2 && da.p1 == db.p1 &&
         da.p2 == db.p2 && da.k3 == db.k3 && a.image_width == b.image_width &&
         a.image_height == b.image_height && a.T_eye_cam == b.T_eye_cam &&
         a.scale_factor == b.scale_factor && a.display_width == b.display_width &&
         a.display_height == b.display_height && a.P_display_cam == b.P_display_cam;
}

bool same_record(const CalibrationRecord& a, const CalibrationRecord& b) {
  return same_calibration(a.calibration, b.calibration) && a.method == b.method &&
         a.date == b.date && a.camera_id == b.camera_id && a.display_id == b.display_id &&
         a.rms_px == b.rms_px;
}

CalibrationRecord parse_calibration_record(const std::string& where, const std::string& text) {
  return parse(where, text);
}

std::string read_calibration_text(const fs::path& path) {
  return read_file(path);
}

std::string format_calibration_record(const std::string& where, const CalibrationRecord& record) {
  validate_record(where, record);
  std::string text = to_yaml(record);
  // Reading back what is about to be written proves the bytes are a file this code
  // accepts (a method string with odd characters, say, cannot produce an unreadable file).
  parse(where + " (as about to be written)", text);
  return text;
}

model::Calibration load_calibration(const fs::path& path) {
  return parse(path.string(), read_file(path)).calibration;
}

CalibrationRecord load_calibration_record(const fs::path& path) {
  return parse(path.string(), read_file(path));
}

void save_calibration(const fs::path& path, const model::Calibration& calibration,
                      const std::string& method) {
  CalibrationRecord record;
  record.calibration = calibration;
  record.method = method;
  save_calibration_record(path, record);
}

void save_calibration_record(const fs::path& path, const CalibrationRecord& record) {
  write_file_atomically(path, format_calibration_record(path.string(), record));
}

void write_file_atomically(const fs::path& path, const std::string& text) {
  const std::string where = path.string();
  const fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  std::string temp = (dir / ("." + path.filename().string() + ".tmp-XXXXXX")).string();
  std::vector<char> name(temp.begin(), temp.end());
  name.push_back('\0');
  const int fd = ::mkostemp(name.data(), O_CLOEXEC);
  if (fd < 0) {
    throw Error(where + ": cannot create a temporary file in " + dir.string() + ": " +
                std::strerror(errno));
  }
  temp = name.data();
  bool open = true;
  try {
    // mkostemp creates 0600; a calibration is not secret and other tools read it.
    if (::fchmod(fd, 0644) != 0) throw Error(temp + ": cannot chmod: " + std::strerror(errno));
    write_all(fd, text, temp);
    if (::fsync(fd) != 0) throw Error(temp + ": cannot sync: " + std::strerror(errno));
    // Linux releases the descriptor even when close fails, so it is never closed twice
    // (a second close could hit a descriptor another thread has been given meanwhile).
    open = false;
    if (::close(fd) != 0) throw Error(temp + ": cannot close: " + std::strerror(errno));
  } catch (...) {
    if (open) ::close(fd);
    ::unlink(temp.c_str());
    throw;
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(temp.c_str());
    throw Error(where + ": cannot replace it with " + temp + ": " + std::strerror(err));
  }
  // The rename is durable only once the folder's entry is on disk.
  fsync_directory(dir, where);
}

std::string utc_now_iso() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace ostd::calibration

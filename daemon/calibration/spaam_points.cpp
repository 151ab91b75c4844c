#include "daemon/calibration/spaam_points.hpp"

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>

#include "daemon/common/bounded_file.hpp"
#include "daemon/common/error.hpp"

namespace ostd::calibration {
namespace {

constexpr std::array<std::string_view, 5> kColumns = {"x_mm", "y_mm", "z_mm", "u_px", "v_px"};
constexpr std::string_view kHeader = "x_mm,y_mm,z_mm,u_px,v_px";

std::string_view trim(std::string_view s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

// What a message shows of a field: its start, printable.
std::string shown(std::string_view s) {
  constexpr std::size_t kShown = 40;
  std::string out;
  for (const char c : s.substr(0, kShown)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return s.size() > kShown ? out + "..." : out;
}

constexpr double kMaxPointMm = 1e5;
constexpr double kMaxPixel = 1e6;

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(trim(line.substr(start, comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

}  // namespace

std::vector<model::SpaamCorrespondence> parse_spaam_points(std::string_view text,
                                                           const std::string& name) {
  std::array<int, 5> column_of{};  // kColumns[k] is field column_of[k] of a line
  bool have_header = false;
  std::vector<model::SpaamCorrespondence> points;
  std::size_t start = 0;
  for (int line_no = 1; start < text.size(); ++line_no) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view raw = text.substr(start, end - start);
    start = end + 1;
    const std::string where = name + ":" + std::to_string(line_no) + ": ";
    if (raw.find('\0') != std::string_view::npos) throw Error(where + "not a text line");
    const std::string_view line = trim(raw);
    if (line.empty() || line.front() == '#') continue;
    const std::vector<std::string_view> fields = split(line);
    if (!have_header) {
      column_of.fill(-1);
      for (std::size_t f = 0; f < fields.size(); ++f) {
        std::size_t k = 0;
        while (k < kColumns.size() && kColumns[k] != fields[f]) ++k;
        if (k == kColumns.size()) {
          throw Error(where + "unknown column \"" + shown(fields[f]) +
                      "\" in the header (expected " + std::string(kHeader) + ")");
        }
        if (column_of[k] >= 0) {
          throw Error(where + "column " + std::string(kColumns[k]) +
                      " appears twice in the header");
        }
        column_of[k] = static_cast<int>(f);
      }
      for (std::size_t k = 0; k < kColumns.size(); ++k) {
        if (column_of[k] < 0) {
          throw Error(where + "the header has no column " + std::string(kColumns[k]) +
                      " (expected " + std::string(kHeader) + ")");
        }
      }
      have_header = true;
      continue;
    }
    if (fields.size() != kColumns.size()) {
      throw Error(where + "expected 5 values (" + std::string(kHeader) + "), got " +
                  std::to_string(fields.size()));
    }
    if (points.size() >= kMaxSpaamPoints) {
      throw Error(where + "more than " + std::to_string(kMaxSpaamPoints) +
                  " alignments (a calibration takes 25 or so)");
    }
    std::array<double, 5> v{};
    for (std::size_t k = 0; k < kColumns.size(); ++k) {
      const std::string_view field = fields[static_cast<std::size_t>(column_of[k])];
      double value = 0.0;
      const auto [stop, err] = std::from_chars(field.data(), field.data() + field.size(), value);
      if (field.empty() || err != std::errc() || stop != field.data() + field.size() ||
          !std::isfinite(value)) {
        throw Error(where + "column " + std::string(kColumns[k]) + ": expected a number, got \"" +
                    shown(field) + "\"");
      }
      // Millimetres from the camera and display pixels: a value beyond these is a unit
      // mistake or garbage, and would swamp the DLT's normalisation.
      const double limit = k < 3 ? kMaxPointMm : kMaxPixel;
      if (std::abs(value) > limit) {
        throw Error(where + "column " + std::string(kColumns[k]) + ": " + shown(field) +
                    " is beyond " + (k < 3 ? "1e+05 mm" : "1e+06 px"));
      }
      v[k] = value;
    }
    points.push_back({Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector2d(v[3], v[4])});
  }
  if (!have_header) {
    throw Error(name + ":1: the file is empty (expected the header " + std::string(kHeader) + ")");
  }
  return points;
}

std::vector<model::SpaamCorrespondence> read_spaam_points(const std::filesystem::path& file) {
  std::string problem;
  const std::optional<std::string> text =
      try_read_bounded_file(file, "the SPAAM points", kMaxSpaamBytes, problem);
  if (!text) throw Error(file.string() + ": " + problem);
  return parse_spaam_points(*text, file.string());
}

void write_spaam_points(const std::filesystem::path& file,
                        std::span<const model::SpaamCorrespondence> points) {
  std::ofstream out(file);
  if (!out) throw Error(file.string() + ": cannot write: " + std::strerror(errno));
  out.precision(17);
  out << kHeader << '\n';
  for (const model::SpaamCorrespondence& p : points) {
    out << p.p_cam_mm.x() << ',' << p.p_cam_mm.y() << ',' << p.p_cam_mm.z() << ','
        << p.display_px.x() << ',' << p.display_px.y() << '\n';
  }
  out.flush();
  if (!out) throw Error(file.string() + ": cannot write: " + std::strerror(errno));
}

}  // namespace ostd::calibration

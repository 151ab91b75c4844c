#include "daemon/calibration/spaam_points.hpp"

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <string>
#include <string_view>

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

std::vector<model::SpaamCorrespondence> read_spaam_points(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) {
    throw Error(name + ": cannot read the SPAAM points: no such file");
  }
  std::ifstream in(file);
  if (!in) throw Error(name + ": cannot read the SPAAM points: " + std::strerror(errno));

  std::array<int, 5> column_of{};  // kColumns[k] is field column_of[k] of a line
  bool have_header = false;
  std::vector<model::SpaamCorrespondence> points;
  std::string raw;
  for (int line_no = 1; std::getline(in, raw); ++line_no) {
    const std::string where = name + ":" + std::to_string(line_no) + ": ";
    const std::string_view line = trim(raw);
    if (line.empty() || line.front() == '#') continue;
    const std::vector<std::string_view> fields = split(line);
    if (!have_header) {
      column_of.fill(-1);
      for (std::size_t f = 0; f < fields.size(); ++f) {
        std::size_t k = 0;
        while (k < kColumns.size() && kColumns[k] != fields[f]) ++k;
        if (k == kColumns.size()) {
          throw Error(where + "unknown column \"" + std::string(fields[f]) +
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
    std::array<double, 5> v{};
    for (std::size_t k = 0; k < kColumns.size(); ++k) {
      const std::string_view text = fields[static_cast<std::size_t>(column_of[k])];
      double value = 0.0;
      const auto [end, err] = std::from_chars(text.data(), text.data() + text.size(), value);
      if (text.empty() || err != std::errc() || end != text.data() + text.size() ||
          !std::isfinite(value)) {
        throw Error(where + "column " + std::string(kColumns[k]) + ": expected a number, got \"" +
                    std::string(text) + "\"");
      }
      v[k] = value;
    }
    points.push_back({Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector2d(v[3], v[4])});
  }
  if (in.bad()) throw Error(name + ": cannot read the SPAAM points: " + std::strerror(errno));
  if (!have_header) {
    throw Error(name + ":1: the file is empty (expected the header " + std::string(kHeader) + ")");
  }
  return points;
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

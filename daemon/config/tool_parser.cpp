#include "daemon/config/tool_parser.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <utility>

#include "daemon/config/config_parser.hpp"
#include "daemon/config/placement.hpp"
#include "daemon/config/toml_checker.hpp"

namespace ostd::config {
namespace fs = std::filesystem;
using namespace toml_check;  // NOLINT(google-build-using-namespace): this file's vocabulary

namespace {

// A handpiece is a hand's length: its markers and tip lie within a few hundred mm of the
// tool frame's origin; anything beyond a metre is a typo.
const Bounds kToolMm = from_to(-1000, 1000);
const Bounds kAngleDeg = from_to(-360, 360);
constexpr std::array<std::string_view, 3> kXyz = {"x", "y", "z"};

std::optional<std::array<double, 3>> point(Checker& c, const toml::node& n,
                                           const std::string& key) {
  return c.numbers<3>(n, key, {kToolMm, kToolMm, kToolMm}, kXyz);
}

// A direction: three numbers not all zero, returned at unit length.
std::optional<std::array<double, 3>> direction(Checker& c, const toml::node& n,
                                               const std::string& key) {
  auto d = c.numbers<3>(n, key, {kToolMm, kToolMm, kToolMm}, kXyz);
  if (!d) return std::nullopt;
  const double norm = std::hypot((*d)[0], (*d)[1], (*d)[2]);
  if (!(norm > 1e-6)) {
    c.report(line_of(n), key, "a direction must not be [0, 0, 0]");
    return std::nullopt;
  }
  for (double& v : *d) v /= norm;
  return d;
}

void read_tool_marker(Checker& c, const toml::table& table, const std::string& prefix,
                      std::optional<int> dictionary_size, std::map<int64_t, std::string>& ids,
                      LayoutMarker& marker) {
  TableReader t(c, table, prefix);
  const int header = line_of(table);
  t.field("id", [&](const toml::node& n, const std::string& key) {
    const Bounds bounds = dictionary_size ? from_to(0, *dictionary_size - 1) : at_least(0);
    const std::string note =
        dictionary_size ? "the dictionary has " + std::to_string(*dictionary_size) + " markers"
                        : "";
    const auto id = c.integer(n, key, bounds, note);
    if (!id) return;
    if (const auto [it, fresh] = ids.emplace(*id, prefix); !fresh) {
      c.report(line_of(n), key,
               "marker id " + std::to_string(*id) + " is already " + it->second +
                   "; each marker of the tool is one id");
    }
    marker.id = static_cast<int>(*id);
  });
  t.field("size_mm", [&](const toml::node& n, const std::string& key) {
    set(marker.size_mm, c.number(n, key, above_to(0, 1000)));
  });
  for (const char* leaf : {"id", "size_mm"}) {
    if (!t.has(leaf)) {
      c.report(header, prefix + "." + leaf,
               std::string("missing; every tool marker needs ") +
                   (leaf[0] == 'i' ? "its id in tracking.dictionary"
                                   : "the side of its black square in millimetres"));
    }
  }
  std::array<double, 3> position{0, 0, 0}, rotation{0, 0, 0};
  t.field("position_mm",
          [&](const toml::node& n, const std::string& key) { set(position, point(c, n, key)); });
  t.field("rotation_deg", [&](const toml::node& n, const std::string& key) {
    set(rotation,
        c.numbers<3>(n, key, {kAngleDeg, kAngleDeg, kAngleDeg}, {"about x", "about y", "about z"}));
  });
  marker.T_case_marker = marker_from_object(position, rotation);
  t.finish();
}

Tool read_tool(Checker& c, const toml::table& root, std::string_view dictionary) {
  Tool tool;
  tool.file = c.file();
  TableReader top(c, root, "");
  top.field("name", [&](const toml::node& n, const std::string& key) {
    set(tool.name, c.non_empty_string(n, key, "a non-empty string"));
  });
  if (!top.has("name")) c.report(0, "name", "missing; a tool needs name = \"...\"");
  top.field("marker", [&](const toml::node& n, const std::string& key) {
    const toml::array* array = n.as_array();
    if (array == nullptr || array->empty() || !array->is_array_of_tables()) {
      c.expected(n, key, "an array of tables, each written [[marker]] with id and size_mm");
      return;
    }
    const std::optional<int> size =
        dictionary.empty() ? std::nullopt : aruco_dictionary_size(dictionary);
    std::map<int64_t, std::string> ids;
    for (std::size_t i = 0; i < array->size(); ++i) {
      LayoutMarker marker;
      read_tool_marker(c, *(*array)[i].as_table(), Checker::element(key, i), size, ids, marker);
      tool.markers.push_back(marker);
    }
  });
  if (!top.has("marker")) {
    c.report(0, "marker", "missing; a tool needs at least one [[marker]] with id and size_mm");
  }
  const toml::table& geometry = top.table("geometry");
  TableReader g(c, geometry, "geometry");
  g.field("axis", [&](const toml::node& n, const std::string& key) {
    set(tool.axis, direction(c, n, key));
  });
  if (!g.has("axis")) {
    c.report(line_of(geometry), "geometry.axis",
             "missing; the drilling direction in the tool frame, e.g. [0, 0, -1]");
  }
  g.field("tip_mm", [&](const toml::node& n, const std::string& key) {
    if (const auto p = point(c, n, key)) tool.tip_mm = *p;
  });
  g.finish();
  top.finish();
  return tool;
}

ToolCalibration read_tool_calibration(Checker& c, const toml::table& root) {
  ToolCalibration cal;
  cal.file = c.file();
  TableReader t(c, root, "");
  const auto required = [&](std::string_view leaf, std::string_view what, auto&& read) {
    t.field(leaf, read);
    if (!t.has(leaf)) c.report(0, leaf, "missing; " + std::string(what));
  };
  required("schema_version", "the file's format, 1", [&](const toml::node& n, const auto& key) {
    c.integer(n, key, from_to(1, 1), "this ostd reads version 1");
  });
  required("kind", "kind = \"tool-pivot\"", [&](const toml::node& n, const auto& key) {
    c.one_of(n, key, std::array<std::string_view, 1>{"tool-pivot"});
  });
  required("tool", "the tool file's name it was made for",
           [&](const toml::node& n, const auto& key) {
             set(cal.tool, c.non_empty_string(n, key, "a non-empty string"));
           });
  required("method", "how it was made, e.g. \"pivot\"", [&](const toml::node& n, const auto& key) {
    set(cal.method, c.non_empty_string(n, key, "a non-empty string"));
  });
  t.field("date", [&](const toml::node& n, const std::string& key) {
    set(cal.date, c.string(n, key, "a UTC ISO 8601 date"));
  });
  required("tip_mm", "the tip in the tool frame, [x, y, z] mm",
           [&](const toml::node& n, const auto& key) { set(cal.tip_mm, point(c, n, key)); });
  required("axis", "the drilling direction in the tool frame",
           [&](const toml::node& n, const auto& key) { set(cal.axis, direction(c, n, key)); });
  t.field("pivot_mm", [&](const toml::node& n, const std::string& key) {
    const Bounds far = from_to(-10000, 10000);
    set(cal.pivot_mm, c.numbers<3>(n, key, {far, far, far}, kXyz));
  });
  required("rms_mm", "the fit's RMS residual, mm", [&](const toml::node& n, const auto& key) {
    set(cal.rms_mm, c.number(n, key, from_to(0, 1000)));
  });
  t.field("rotation_span_deg", [&](const toml::node& n, const std::string& key) {
    set(cal.rotation_span_deg, c.number(n, key, from_to(0, 360)));
  });
  t.field("frames", [&](const toml::node& n, const std::string& key) {
    set(cal.frames, c.integer(n, key, at_least(0)));
  });
  t.finish();
  return cal;
}

std::string number_text(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  std::string s = buf;
  // TOML tells floats by their point or exponent.
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string triple(const std::array<double, 3>& v) {
  return "[" + number_text(v[0]) + ", " + number_text(v[1]) + ", " + number_text(v[2]) + "]";
}

}  // namespace

Parsed<Tool> parse_tool_text(std::string_view text, const fs::path& file_for_messages,
                             std::string_view dictionary) {
  return parse_text<Tool>(text, file_for_messages, [dictionary](Checker& c, const toml::table& t) {
    return read_tool(c, t, dictionary);
  });
}

Parsed<Tool> parse_tool_file(const fs::path& file, std::string_view dictionary) {
  return parse_file<Tool>(
      file, "tool file", kMaxToolBytes,
      [dictionary](Checker& c, const toml::table& t) { return read_tool(c, t, dictionary); });
}

Parsed<ToolCalibration> parse_tool_calibration_text(std::string_view text,
                                                    const fs::path& file_for_messages) {
  return parse_text<ToolCalibration>(text, file_for_messages, read_tool_calibration);
}

Parsed<ToolCalibration> parse_tool_calibration_file(const fs::path& file) {
  return parse_file<ToolCalibration>(file, "tool calibration file", kMaxToolBytes,
                                     read_tool_calibration);
}

std::string format_tool_calibration(const ToolCalibration& cal) {
  std::ostringstream out;
  out << "# ostd tool calibration: the bur's tip in the tool frame, from a pivot calibration\n"
      << "# (ostd calibrate tool). Written by ostd; keys in the README, \"Tool calibration\".\n"
      << "schema_version = 1\n"
      << "kind = \"tool-pivot\"\n"
      << "tool = " << in_quotes(cal.tool) << "\n"
      << "method = " << in_quotes(cal.method) << "\n"
      << "date = " << in_quotes(cal.date) << "\n"
      << "tip_mm = " << triple(cal.tip_mm) << "\n"
      << "axis = " << triple(cal.axis) << "\n"
      << "pivot_mm = " << triple(cal.pivot_mm) << "\n"
      << "rms_mm = " << number_text(cal.rms_mm) << "\n"
      << "rotation_span_deg = " << number_text(cal.rotation_span_deg) << "\n"
      << "frames = " << cal.frames << "\n";
  return out.str();
}

}  // namespace ostd::config

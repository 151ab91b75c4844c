#include "daemon/config/case_parser.hpp"

#include <array>
#include <map>
#include <utility>

#include "daemon/config/config_parser.hpp"
#include "daemon/config/placement.hpp"
#include "daemon/config/toml_checker.hpp"

namespace ostd::config {
namespace fs = std::filesystem;
using namespace toml_check;  // NOLINT(google-build-using-namespace): this file's vocabulary

namespace {

// Placements are geometry: a position a kilometre away or a rotation of 1e300 degrees
// is a typo, never a case, and would reach the renderer as a matrix of lost precision.
// The marker, the jaw model and the camera are within a metre of one another.
const Bounds kPositionMm = from_to(-10000, 10000);
const Bounds kRotationDeg = from_to(-360, 360);

// position_mm and rotation_deg of an object or a marker → its placement matrix.
std::array<double, 16> read_placement(Checker& c, TableReader& t) {
  std::array<double, 3> position{0, 0, 0}, rotation{0, 0, 0};
  t.field("position_mm", [&](const toml::node& n, const std::string& key) {
    set(position, c.numbers<3>(n, key, {kPositionMm, kPositionMm, kPositionMm}, {"x", "y", "z"}));
  });
  t.field("rotation_deg", [&](const toml::node& n, const std::string& key) {
    set(rotation, c.numbers<3>(n, key, {kRotationDeg, kRotationDeg, kRotationDeg},
                               {"about x", "about y", "about z"}));
  });
  return marker_from_object(position, rotation);
}

void read_object(Checker& c, const toml::table& table, const std::string& prefix,
                 std::map<std::string, std::string>& names, CaseObject& object) {
  TableReader t(c, table, prefix);
  const int header_line = line_of(table);

  t.field("name", [&](const toml::node& n, const std::string& key) {
    const auto s = c.non_empty_string(n, key, "a non-empty string");
    if (!s) return;
    const auto [it, inserted] = names.emplace(*s, prefix);
    if (!inserted) {
      c.report(line_of(n), key,
               in_quotes(*s) + " is already the name of " + it->second +
                   "; names must be unique within a case");
    }
    object.name = *s;
  });
  if (!t.has("name")) c.report(header_line, prefix + ".name", "missing; every object needs a name");

  t.field("mesh", [&](const toml::node& n, const std::string& key) {
    const auto s = c.non_empty_string(n, key, "a mesh file path (a non-empty string)");
    if (!s) return;
    const fs::path mesh = resolve(c.file(), *s);
    std::error_code ec;
    if (!fs::exists(mesh, ec)) {
      c.report(line_of(n), key, "mesh file " + mesh.string() + " does not exist");
    } else if (!fs::is_regular_file(mesh, ec)) {
      c.report(line_of(n), key, "mesh " + mesh.string() + " is not a regular file");
    }
    object.mesh = mesh;
  });
  if (!t.has("mesh"))
    c.report(header_line, prefix + ".mesh", "missing; every object needs a mesh file");

  t.field("color", [&](const toml::node& n, const std::string& key) {
    const Bounds unit = from_to(0, 1);
    set(object.rgba, c.numbers<4>(n, key, {unit, unit, unit, unit}, {"r", "g", "b", "alpha"}));
  });
  t.field("lit",
          [&](const toml::node& n, const std::string& key) { set(object.lit, c.boolean(n, key)); });
  object.T_marker_object = read_placement(c, t);
  t.finish();
}

void read_marker(Checker& c, const toml::table& table, const std::string& prefix,
                 std::optional<int> dictionary_size, std::string_view dictionary,
                 std::map<int64_t, std::string>& ids, LayoutMarker& marker) {
  TableReader t(c, table, prefix);
  const int header_line = line_of(table);
  t.field("id", [&](const toml::node& n, const std::string& key) {
    Bounds bounds = at_least(0);
    std::string note;
    if (dictionary_size) {
      bounds = from_to(0, *dictionary_size - 1);
      note = std::string(dictionary) + " has " + std::to_string(*dictionary_size) + " markers";
    }
    const auto id = c.integer(n, key, bounds, note);
    if (!id) return;
    const auto [it, inserted] = ids.emplace(*id, prefix);
    if (!inserted) {
      c.report(line_of(n), key,
               "marker id " + std::to_string(*id) + " is already " + it->second +
                   "; each marker of the layout is one id");
    }
    marker.id = static_cast<int>(*id);
  });
  if (!t.has("id")) c.report(header_line, prefix + ".id", "missing; every marker needs its id");
  t.field("size_mm", [&](const toml::node& n, const std::string& key) {
    set(marker.size_mm, c.number(n, key, above_to(0, 1000)));
  });
  if (!t.has("size_mm")) {
    c.report(header_line, prefix + ".size_mm",
             "missing; every marker needs the side of its black square in millimetres");
  }
  marker.T_case_marker = read_placement(c, t);
  t.finish();
}

Case read_case(Checker& c, const toml::table& root, std::string_view dictionary) {
  Case result;
  result.file = c.file();
  TableReader top(c, root, "");
  top.field("name", [&](const toml::node& n, const std::string& key) {
    set(result.name, c.non_empty_string(n, key, "a non-empty string"));
  });
  if (!top.has("name")) c.report(0, "name", "missing; a case needs name = \"...\"");

  constexpr std::string_view kNoObjects =
      "the case has no objects; add at least one [[object]] table with a name and a mesh";
  top.field("object", [&](const toml::node& n, const std::string& key) {
    const toml::array* array = n.as_array();
    if (array != nullptr && array->empty()) {
      c.report(line_of(n), key, std::string(kNoObjects));
      return;
    }
    if (array == nullptr || !array->is_array_of_tables()) {
      c.expected(n, key, "an array of tables, each written [[object]]");
      return;
    }
    std::map<std::string, std::string> names;
    for (std::size_t i = 0; i < array->size(); ++i) {
      CaseObject object;
      read_object(c, *(*array)[i].as_table(), Checker::element(key, i), names, object);
      result.objects.push_back(std::move(object));
    }
  });
  if (!top.has("object")) c.report(0, "", std::string(kNoObjects));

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
      read_marker(c, *(*array)[i].as_table(), Checker::element(key, i), size, dictionary, ids,
                  marker);
      result.markers.push_back(marker);
    }
  });
  top.finish();
  return result;
}

}  // namespace

Parsed<Case> parse_case_text(std::string_view text, const fs::path& file_for_messages,
                             std::string_view dictionary) {
  return parse_text<Case>(text, file_for_messages, [dictionary](Checker& c, const toml::table& t) {
    return read_case(c, t, dictionary);
  });
}

Parsed<Case> parse_case_file(const fs::path& file, std::string_view dictionary) {
  return parse_file<Case>(
      file, "case file", kMaxCaseBytes,
      [dictionary](Checker& c, const toml::table& t) { return read_case(c, t, dictionary); });
}

}  // namespace ostd::config

#include "daemon/config/case_parser.hpp"

#include <algorithm>
#include <array>
#include <cmath>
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
// A plan's entry and apex closer than this give no axis to drill along.
constexpr double kMinPlanDepthMm = 1.0;
// length_mm and |apex − entry| are the same depth written twice; a planning tool prints
// them to a few decimals, so they agree to far better than this unless one is wrong.
constexpr double kPlanLengthToleranceMm = 0.05;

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

// The transfer presets of overlay/volume_renderer.hpp, here so that a case can be checked
// without GL; test_scan_case renders each through `ostd render`.
constexpr auto kTransferPresets = std::to_array<std::string_view>({"bone", "soft-tissue", "canal"});

void read_fiducials(Checker& c, const toml::node& n, const std::string& key,
                    std::vector<ScanFiducial>& out) {
  const toml::array* array = n.as_array();
  if (array == nullptr || !array->is_array_of_tables()) {
    c.expected(n, key,
               "an array of tables, each written [[volume.fiducial]] with scan_mm and case_mm");
    return;
  }
  for (std::size_t i = 0; i < array->size(); ++i) {
    const toml::table& table = *(*array)[i].as_table();
    const std::string prefix = Checker::element(key, i);
    TableReader t(c, table, prefix);
    ScanFiducial f;
    for (const auto& [leaf, target] :
         {std::pair{"scan_mm", &f.scan_mm}, std::pair{"case_mm", &f.case_mm}}) {
      std::array<double, 3>* point = target;  // a lambda may not capture a binding (clang 14)
      t.field(leaf, [&](const toml::node& v, const std::string& k) {
        set(*point, c.numbers<3>(v, k, {kPositionMm, kPositionMm, kPositionMm}, {"x", "y", "z"}));
      });
      if (!t.has(leaf)) {
        c.report(line_of(table), prefix + "." + leaf,
                 "missing; a fiducial is a point in the scan (scan_mm) and the same point on "
                 "the model (case_mm)");
      }
    }
    t.finish();
    out.push_back(f);
  }
}

void read_rigid_transform(Checker& c, const toml::node& n, const std::string& key,
                          std::optional<std::array<double, 16>>& out) {
  const toml::array* array = n.as_array();
  if (array == nullptr || array->size() != 16) {
    c.expected(n, key, "16 numbers: a rigid 4×4 transform, row by row");
    return;
  }
  std::array<double, 16> m{};
  for (std::size_t i = 0; i < 16; ++i) {
    const auto v = c.number((*array)[i], Checker::element(key, i), from_to(-10000, 10000));
    if (!v) return;
    m[i] = *v;
  }
  // Rotation part orthonormal with determinant +1 (to 1e-4, what 5 decimals of a
  // printed matrix keep), last row 0 0 0 1.
  double worst = std::abs(m[12]) + std::abs(m[13]) + std::abs(m[14]) + std::abs(m[15] - 1);
  for (std::size_t a = 0; a < 3; ++a) {
    for (std::size_t b = 0; b < 3; ++b) {
      double dot = 0;
      for (std::size_t r = 0; r < 3; ++r) dot += m[4 * r + a] * m[4 * r + b];
      worst = std::max(worst, std::abs(dot - (a == b ? 1.0 : 0.0)));
    }
  }
  const double det = m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
                     m[2] * (m[4] * m[9] - m[5] * m[8]);
  if (worst > 1e-4 || det < 0) {
    c.report(line_of(n), key,
             "not a rigid transform: its rotation must be orthonormal with determinant +1 and "
             "its last row 0 0 0 1 (a scaled or mirrored scan is not one the case can place)");
    return;
  }
  out = m;
}

void read_volume(Checker& c, const toml::table& table, CaseVolume& v) {
  TableReader t(c, table, "volume");
  const int header_line = line_of(table);
  t.field("path", [&](const toml::node& n, const std::string& key) {
    const auto s = c.non_empty_string(
        n, key, "a DICOM series' folder or a NIfTI file (.nii, .nii.gz), relative to the case");
    if (!s) return;
    const fs::path path = resolve(c.file(), *s).lexically_normal();
    std::error_code ec;
    if (!fs::exists(path, ec)) {
      c.report(line_of(n), key, "scan " + path.string() + " does not exist");
    } else if (!fs::is_directory(path, ec) && !fs::is_regular_file(path, ec)) {
      c.report(line_of(n), key, "scan " + path.string() + " is neither a folder nor a file");
    }
    v.path = path;
  });
  if (!t.has("path")) {
    c.report(header_line, "volume.path", "missing; a DICOM series' folder or a NIfTI file");
  }
  t.field("series_uid", [&](const toml::node& n, const std::string& key) {
    set(v.series_uid, c.string(n, key, "a DICOM SeriesInstanceUID (\"\" = the only series)"));
  });
  const bool by_parts = t.has("position_mm") || t.has("rotation_deg");
  const std::array<double, 16> placement = read_placement(c, t);
  if (by_parts) v.T_case_patient = placement;
  // The matrix a registration tool wrote: rigid, row-major, patient (mm) → case (mm).
  t.field("transform", [&](const toml::node& n, const std::string& key) {
    read_rigid_transform(c, n, key, v.T_case_patient);
  });
  const bool placed = by_parts || t.has("transform");
  t.field("fiducial", [&](const toml::node& n, const std::string& key) {
    read_fiducials(c, n, key, v.fiducials);
  });
  if ((by_parts && t.has("transform")) || (placed && t.has("fiducial"))) {
    c.report(header_line, "volume",
             "placed twice: give position_mm/rotation_deg, a transform or [[volume.fiducial]], "
             "only one of them");
  } else if (!placed && !t.has("fiducial")) {
    c.report(header_line, "volume",
             "not placed: give the scan's position_mm and rotation_deg in the case frame, its "
             "transform, or at least 3 [[volume.fiducial]] pairs");
  } else if (!placed && v.fiducials.size() < 3) {
    c.report(header_line, "volume.fiducial",
             std::to_string(v.fiducials.size()) +
                 " given; a rigid fit needs at least 3 fiducials not on one line");
  }
  t.field("max_fre_mm", [&](const toml::node& n, const std::string& key) {
    set(v.max_fre_mm, c.number(n, key, above_to(0, 100)));
  });
  t.field("transfer", [&](const toml::node& n, const std::string& key) {
    set(v.transfer, c.one_of(n, key, kTransferPresets));
  });
  t.field("transfer_points", [&](const toml::node& n, const std::string& key) {
    const toml::array* array = n.as_array();
    if (array == nullptr || array->size() < 2) {
      c.expected(n, key, "an array of at least 2 points [value, r, g, b, opacity]");
      return;
    }
    const Bounds unit = from_to(0, 1);
    for (std::size_t i = 0; i < array->size(); ++i) {
      const auto point = c.numbers<5>((*array)[i], Checker::element(key, i),
                                      {from_to(-100000, 100000), unit, unit, unit, from_to(0, 100)},
                                      {"value (HU)", "r", "g", "b", "opacity per mm"});
      if (!point) return;
      if (!v.transfer_points.empty() && (*point)[0] <= v.transfer_points.back()[0]) {
        c.report(line_of((*array)[i]), Checker::element(key, i),
                 "values must increase from point to point");
        return;
      }
      v.transfer_points.push_back(*point);
    }
  });
  if (t.has("transfer") && t.has("transfer_points")) {
    c.report(header_line, "volume.transfer_points",
             "give a preset (transfer) or points of your own (transfer_points), not both");
  }
  t.field("max_gradient_per_mm", [&](const toml::node& n, const std::string& key) {
    set(v.max_gradient_per_mm, c.number(n, key, from_to(0, 100000), "HU/mm; 0 = any"));
  });
  t.field("window", [&](const toml::node& n, const std::string& key) {
    set(v.window, c.number(n, key, from_to(0, 100000), "HU; 0 = the preset's own range"));
  });
  t.field("level", [&](const toml::node& n, const std::string& key) {
    set(v.level, c.number(n, key, from_to(-100000, 100000), "HU"));
  });
  t.field("step_voxels", [&](const toml::node& n, const std::string& key) {
    set(v.step_voxels, c.number(n, key, from_to(0.1, 4)));
  });
  t.field("resolution_scale", [&](const toml::node& n, const std::string& key) {
    set(v.resolution_scale, c.number(n, key, from_to(0.25, 1)));
  });
  t.field("shading",
          [&](const toml::node& n, const std::string& key) { set(v.shading, c.boolean(n, key)); });
  for (const auto& [leaf, target] :
       {std::pair{"roi_min_mm", &v.roi_min_mm}, std::pair{"roi_max_mm", &v.roi_max_mm}}) {
    std::optional<std::array<double, 3>>* corner = target;  // not a binding: clang 14
    t.field(leaf, [&](const toml::node& n, const std::string& key) {
      if (auto p = c.numbers<3>(n, key, {kPositionMm, kPositionMm, kPositionMm}, {"x", "y", "z"}))
        *corner = *p;
    });
  }
  if (v.roi_min_mm.has_value() != v.roi_max_mm.has_value()) {
    c.report(header_line, "volume.roi_min_mm",
             "the region of interest needs both roi_min_mm and roi_max_mm");
  } else if (v.roi_min_mm) {
    for (int i = 0; i < 3; ++i) {
      if ((*v.roi_min_mm)[static_cast<std::size_t>(i)] >=
          (*v.roi_max_mm)[static_cast<std::size_t>(i)]) {
        c.report(header_line, "volume.roi_max_mm",
                 std::string("must be above roi_min_mm along ") + "xyz"[i]);
        break;
      }
    }
  }
  t.field("clip_plane", [&](const toml::node& n, const std::string& key) {
    const auto p =
        c.numbers<4>(n, key, {from_to(-1, 1), from_to(-1, 1), from_to(-1, 1), kPositionMm},
                     {"nx", "ny", "nz", "d (mm)"});
    if (!p) return;
    if (std::hypot((*p)[0], (*p)[1], (*p)[2]) < 1e-6) {
      c.report(line_of(n), key, "the normal [nx, ny, nz] must not be zero");
      return;
    }
    v.clip_plane = p;
  });
  t.field("max_side", [&](const toml::node& n, const std::string& key) {
    set(v.max_side, c.integer(n, key, from_to(16, 2048), "voxels per side after reduction"));
  });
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

// The [plan] table: the pilot hole from entry_mm to apex_mm, the implant's diameter and
// length, and what the drill must keep from the nerve. Read after the objects, so that
// nerve_object can be checked against their names.
void read_plan(Checker& c, const toml::table& table, const std::vector<CaseObject>& objects,
               CasePlan& plan) {
  TableReader t(c, table, "plan");
  const int header_line = line_of(table);
  int points_read = 0;  // entry_mm and apex_mm that were there and good
  for (const auto& [leaf, target] :
       {std::pair{"entry_mm", &plan.entry_mm}, std::pair{"apex_mm", &plan.apex_mm}}) {
    std::array<double, 3>* point = target;  // a lambda may not capture a binding (clang 14)
    t.field(leaf, [&](const toml::node& n, const std::string& key) {
      const auto p = c.numbers<3>(n, key, {kPositionMm, kPositionMm, kPositionMm}, {"x", "y", "z"});
      if (p) ++points_read;
      set(*point, p);
    });
  }
  if (!t.has("entry_mm")) {
    c.report(header_line, "plan.entry_mm",
             "missing; the plan needs the point where the drill meets the bone, [x, y, z] in "
             "the case frame (mm)");
  }
  if (!t.has("apex_mm")) {
    c.report(header_line, "plan.apex_mm",
             "missing; the plan needs the hole's deepest point, [x, y, z] in the case frame "
             "(mm)");
  }
  t.field("diameter_mm", [&](const toml::node& n, const std::string& key) {
    set(plan.diameter_mm, c.number(n, key, above_to(0, 20), "the implant's"));
  });
  if (!t.has("diameter_mm")) {
    c.report(header_line, "plan.diameter_mm", "missing; the plan needs the implant's diameter");
  }
  const double depth =
      std::hypot(plan.apex_mm[0] - plan.entry_mm[0], plan.apex_mm[1] - plan.entry_mm[1],
                 plan.apex_mm[2] - plan.entry_mm[2]);
  const bool have_points = points_read == 2;
  if (have_points && depth < kMinPlanDepthMm) {
    c.report(line_of(*table.get("apex_mm")), "plan.apex_mm",
             "is " + shortest(depth) +
                 " mm from entry_mm; the hole needs an axis: apex_mm at "
                 "least " +
                 shortest(kMinPlanDepthMm) + " mm from entry_mm");
  }
  t.field("length_mm", [&](const toml::node& n, const std::string& key) {
    const auto length = c.number(n, key, above_to(0, 100), "the implant's");
    if (!length) return;
    if (have_points && std::abs(*length - depth) > kPlanLengthToleranceMm) {
      c.report(line_of(n), key,
               shortest(*length) + " mm, but |apex_mm − entry_mm| is " +
                   shortest(std::round(depth * 1000) / 1000) +
                   " mm; the hole runs from entry to apex, so they must agree to " +
                   shortest(kPlanLengthToleranceMm) + " mm");
      return;
    }
    plan.length_mm = *length;
  });
  if (!t.has("length_mm")) plan.length_mm = depth;  // the hole's own depth
  t.field("safety_margin_mm", [&](const toml::node& n, const std::string& key) {
    set(plan.safety_margin_mm,
        c.number(n, key, above_to(0, 20), "the closest the drill tip may come to the nerve"));
  });
  t.field("nerve_object", [&](const toml::node& n, const std::string& key) {
    set(plan.nerve_object, c.non_empty_string(n, key, "the name of one of the case's objects"));
  });
  const bool is_object = std::any_of(objects.begin(), objects.end(), [&](const CaseObject& o) {
    return o.name == plan.nerve_object;
  });
  if (!is_object) {
    std::vector<std::string> names;
    names.reserve(objects.size());
    for (const CaseObject& o : objects) names.push_back(o.name);
    std::string message = in_quotes(plan.nerve_object) +
                          (t.has("nerve_object") ? "" : " (the default)") +
                          " is not an object of the case" +
                          (names.empty() ? std::string(", which has none; the nerve is a mesh")
                                         : ", whose objects are " + join(names));
    const std::string hint = Checker::did_you_mean(plan.nerve_object, names);
    if (!hint.empty()) message += "; " + hint;
    const toml::node* node = table.get("nerve_object");
    c.report(node != nullptr ? line_of(*node) : header_line, "plan.nerve_object",
             std::move(message));
  }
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
      "the case has no objects; add at least one [[object]] table with a name and a mesh, "
      "or a [volume]";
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
  // A scan alone is a case too (a CT to look into); otherwise there must be something to draw.
  if (!top.has("object") && !top.has("volume")) c.report(0, "", std::string(kNoObjects));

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
  top.field("volume", [&](const toml::node& n, const std::string& key) {
    const toml::table* table = n.as_table();
    if (table == nullptr) {
      c.expected(n, key, "a table, written [volume]");
      return;
    }
    CaseVolume v;
    read_volume(c, *table, v);
    result.volume = std::move(v);
  });
  top.field("plan", [&](const toml::node& n, const std::string& key) {
    const toml::table* table = n.as_table();
    if (table == nullptr) {
      c.expected(n, key, "a table, written [plan]");
      return;
    }
    CasePlan plan;
    read_plan(c, *table, result.objects, plan);
    result.plan = std::move(plan);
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

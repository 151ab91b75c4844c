// The tool file (config/tools/handpiece.toml) and the tool calibration file: the shipped
// example, what a good file gives, each kind of mistake reported with its file, line, key
// and what was expected, and a calibration written and read back to the same values.
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "daemon/config/config_parser.hpp"
#include "daemon/config/tool_parser.hpp"
#include "tests/config/temp_dir.hpp"

namespace ostd::config {
namespace {

const std::filesystem::path kSourceDir = OSTD_SOURCE_DIR;

std::vector<std::string> problems_of(std::string_view text) {
  std::vector<std::string> out;
  for (const Diagnostic& d : parse_tool_text(text, "tool.toml", "DICT_4X4_50").problems)
    out.push_back(d.to_string());
  return out;
}

std::string only_problem(std::string_view text) {
  const std::vector<std::string> problems = problems_of(text);
  EXPECT_EQ(problems.size(), 1u) << testing::PrintToString(problems);
  return problems.empty() ? "" : problems.front();
}

constexpr std::string_view kGood = R"(name = "handpiece"
[[marker]]
id = 10
size_mm = 25.0
position_mm = [-21.0, 0.0, 0.0]
[[marker]]
id = 11
size_mm = 25
position_mm = [21.0, 0.0, 0.0]
rotation_deg = [0, 0, 90]
[geometry]
axis = [0.0, 0.0, -2.0]
tip_mm = [0.0, 40.0, -90.0]
)";

TEST(ToolFile, TheShippedExampleIsValid) {
  const Parsed<Tool> parsed =
      parse_tool_file(kSourceDir / "config" / "tools" / "handpiece.toml", "DICT_4X4_50");
  ASSERT_TRUE(parsed.value.has_value()) << parsed.problems.front().to_string();
  EXPECT_EQ(parsed.value->markers.size(), 2u);
  ASSERT_TRUE(parsed.value->tip_mm.has_value());
}

TEST(ToolFile, ReadsMarkersAndGeometry) {
  const Parsed<Tool> parsed = parse_tool_text(kGood, "/etc/ostd/tools/t.toml", "DICT_4X4_50");
  ASSERT_TRUE(parsed.value.has_value()) << parsed.problems.front().to_string();
  const Tool& tool = *parsed.value;
  EXPECT_EQ(tool.name, "handpiece");
  ASSERT_EQ(tool.markers.size(), 2u);
  EXPECT_EQ(tool.markers[1].id, 11);
  EXPECT_EQ(tool.markers[1].size_mm, 25.0);
  // T_tool_marker = Trans(21, 0, 0) · Rz(90°), row-major.
  EXPECT_NEAR(tool.markers[1].T_case_marker[0], 0, 1e-12);
  EXPECT_NEAR(tool.markers[1].T_case_marker[1], -1, 1e-12);
  EXPECT_NEAR(tool.markers[1].T_case_marker[3], 21, 1e-12);
  // The axis comes back at unit length.
  EXPECT_EQ(tool.axis, (std::array<double, 3>{0, 0, -1}));
  EXPECT_EQ(tool.tip_mm, (std::array<double, 3>{0, 40, -90}));
}

TEST(ToolFile, TipIsOptional) {
  const Parsed<Tool> parsed = parse_tool_text(
      "name = \"t\"\n[[marker]]\nid = 3\nsize_mm = 20\n[geometry]\naxis = [1, 0, 0]\n", "t.toml");
  ASSERT_TRUE(parsed.value.has_value());
  EXPECT_FALSE(parsed.value->tip_mm.has_value());
}

TEST(ToolFileErrors, EachMistakeNamesFileLineKeyAndWhatWasExpected) {
  EXPECT_EQ(only_problem("[[marker]]\nid = 1\nsize_mm = 20\n[geometry]\naxis = [0, 0, 1]\n"),
            "tool.toml: name: missing; a tool needs name = \"...\"");
  EXPECT_EQ(only_problem("name = \"t\"\n[geometry]\naxis = [0, 0, 1]\n"),
            "tool.toml: marker: missing; a tool needs at least one [[marker]] with id and "
            "size_mm");
  EXPECT_EQ(only_problem("name = \"t\"\n[[marker]]\nid = 50\nsize_mm = 20\n[geometry]\n"
                         "axis = [0, 0, 1]\n"),
            "tool.toml:3: marker[0].id: expected an integer from 0 to 49 (the dictionary has 50 "
            "markers), got 50");
  EXPECT_EQ(only_problem("name = \"t\"\n[[marker]]\nid = 1\n[geometry]\naxis = [0, 0, 1]\n"),
            "tool.toml:2: marker[0].size_mm: missing; every tool marker needs the side of its "
            "black square in millimetres");
  EXPECT_EQ(only_problem("name = \"t\"\n[[marker]]\nid = 1\nsize_mm = 20\n[[marker]]\nid = 1\n"
                         "size_mm = 20\n[geometry]\naxis = [0, 0, 1]\n"),
            "tool.toml:6: marker[1].id: marker id 1 is already marker[0]; each marker of the tool "
            "is one id");
  EXPECT_EQ(only_problem("name = \"t\"\n[[marker]]\nid = 1\nsize_mm = 20\n"),
            "tool.toml: geometry.axis: missing; the drilling direction in the tool frame, e.g. "
            "[0, 0, -1]");
  EXPECT_EQ(only_problem("name = \"t\"\n[[marker]]\nid = 1\nsize_mm = 20\n[geometry]\n"
                         "axis = [0, 0, 0]\n"),
            "tool.toml:6: geometry.axis: a direction must not be [0, 0, 0]");
  EXPECT_EQ(only_problem("name = \"t\"\n[[marker]]\nid = 1\nsize_mm = 20\n[geometry]\n"
                         "axis = [0, 0, 1]\ntip_mm = [0, 0]\n"),
            "tool.toml:7: geometry.tip_mm: expected an array of 3 numbers [x, y, z], got [0, 0]");
  EXPECT_EQ(only_problem("name = \"t\"\n[[marker]]\nid = 1\nsize_mm = 20\nposition = [0, 0, 0]\n"
                         "[geometry]\naxis = [0, 0, 1]\n"),
            "tool.toml:5: marker[0].position: unknown key; allowed here: id, size_mm, position_mm, "
            "rotation_deg");
  EXPECT_EQ(only_problem("name = \"t\"\n[[marker]]\nid = 1\nsize_mm = 20\n[geometry]\n"
                         "axis = [0, 0, 1]\ntip = [0, 0, 1]\n"),
            "tool.toml:7: geometry.tip: unknown key; allowed here: axis, tip_mm");
}

TEST(ToolFileErrors, AMissingFileIsNamed) {
  const Parsed<Tool> parsed = parse_tool_file("/nonexistent/tool.toml");
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_EQ(parsed.problems[0].to_string().rfind("/nonexistent/tool.toml: ", 0), 0u);
  EXPECT_NE(parsed.problems[0].message.find("tool file"), std::string::npos);
}

TEST(ToolConfig, ResolvesTheToolFileAndItsCalibrationBesideIt) {
  const Parsed<Config> parsed =
      parse_config_text("[tool]\nfile = \"tools/hp.toml\"\n", "/etc/ostd/ostd.toml");
  ASSERT_TRUE(parsed.value.has_value());
  EXPECT_EQ(parsed.value->tool.file, "/etc/ostd/tools/hp.toml");
  EXPECT_EQ(parsed.value->tool.calibration, "/etc/ostd/tools/hp-calibration.toml");
  const Parsed<Config> named = parse_config_text(
      "[tool]\nfile = \"tools/hp.toml\"\ncalibration = \"/var/lib/ostd/tip.toml\"\n"
      "max_rms_mm = 0.5\nmin_rotation_deg = 20\n",
      "/etc/ostd/ostd.toml");
  ASSERT_TRUE(named.value.has_value());
  EXPECT_EQ(named.value->tool.calibration, "/var/lib/ostd/tip.toml");
  EXPECT_EQ(named.value->tool.max_rms_mm, 0.5);
  EXPECT_EQ(named.value->tool.min_rotation_deg, 20.0);
  const Parsed<Config> none = parse_config_text("", "/etc/ostd/ostd.toml");
  ASSERT_TRUE(none.value.has_value());
  EXPECT_TRUE(none.value->tool.file.empty());
  EXPECT_TRUE(none.value->tool.calibration.empty());
}

TEST(ToolConfig, BadValuesAreNamed) {
  const Parsed<Config> parsed =
      parse_config_text("[tool]\nmax_rms_mm = 0\nmin_rotation_deg = 100\n", "box.toml");
  ASSERT_EQ(parsed.problems.size(), 2u);
  EXPECT_EQ(parsed.problems[0].to_string(),
            "box.toml:2: tool.max_rms_mm: expected a number greater than 0 and at most 100, got 0");
  EXPECT_EQ(parsed.problems[1].to_string(),
            "box.toml:3: tool.min_rotation_deg: expected a number greater than 0 and at most 90, "
            "got 100");
  const Parsed<Config> sim =
      parse_config_text("[sim]\ndrill_waypoint_mm = [1, 2]\nswing_deg = 0\n", "box.toml");
  ASSERT_EQ(sim.problems.size(), 2u);
  EXPECT_EQ(sim.problems[0].to_string(),
            "box.toml:2: sim.drill_waypoint_mm: expected an array of 3 numbers [x, y, z], got "
            "[1, 2]");
}

TEST(ToolCalibrationFile, WritesAndReadsBackTheSameValues) {
  ToolCalibration cal;
  cal.tool = "handpiece \"A\"";
  cal.method = "pivot";
  cal.date = "2026-01-14T09:30:12Z";
  cal.tip_mm = {0.1234567890123, -40.000000001, -90};
  cal.axis = {0, 0, -1};
  cal.pivot_mm = {40, -60, 400.5};
  cal.rms_mm = 0.31;
  cal.rotation_span_deg = 38.5;
  cal.frames = 240;
  const std::string text = format_tool_calibration(cal);
  const Parsed<ToolCalibration> parsed = parse_tool_calibration_text(text, "cal.toml");
  ASSERT_TRUE(parsed.value.has_value()) << parsed.problems.front().to_string() << "\n" << text;
  ToolCalibration expected = cal;
  expected.file = "cal.toml";
  EXPECT_EQ(*parsed.value, expected);
}

TEST(ToolCalibrationFile, RefusesWhatIsNotOne) {
  const Parsed<ToolCalibration> parsed =
      parse_tool_calibration_text("schema_version = 2\nkind = \"tool-pivot\"\n", "cal.toml");
  std::vector<std::string> problems;
  for (const Diagnostic& d : parsed.problems) problems.push_back(d.to_string());
  ASSERT_FALSE(problems.empty());
  EXPECT_EQ(problems[0], "cal.toml: tool: missing; the tool file's name it was made for");
  EXPECT_NE(std::find(problems.begin(), problems.end(),
                      "cal.toml:1: schema_version: expected an integer from 1 to 1 (this ostd "
                      "reads version 1), got 2"),
            problems.end())
      << testing::PrintToString(problems);
}

}  // namespace
}  // namespace ostd::config

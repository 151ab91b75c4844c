// The case parser: a good case gives its objects with resolved meshes and placements, each
// mistake is reported with FILE:LINE and the object's key, and the placement matrix is
// T = Trans · Rz · Ry · Rx (daemon/config/placement.hpp).
#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "daemon/config/config_parser.hpp"
#include "tests/config/temp_dir.hpp"

namespace ostd::config {
namespace {

namespace fs = std::filesystem;
using Vec4 = std::array<double, 4>;

std::vector<std::string> messages(const std::vector<Diagnostic>& problems) {
  std::vector<std::string> out;
  out.reserve(problems.size());
  for (const Diagnostic& d : problems) out.push_back(d.to_string());
  return out;
}

Vec4 apply(const std::array<double, 16>& T, const Vec4& v) {
  Vec4 out{};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out[r] += T[r * 4 + c] * v[c];
  return out;
}

void expect_near(const Vec4& got, const Vec4& want) {
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(got[i], want[i], 1e-12) << "component " << i;
}

// A case folder with two dummy meshes: the parser checks only that they exist.
class CaseFile : public ::testing::Test {
 protected:
  CaseFile() {
    dir_.write("jaw.ply", "ply\n");
    dir_.write("meshes/nerve.ply", "ply\n");
  }

  Parsed<Case> parse(std::string_view text) { return parse_case_file(write(text)); }
  fs::path write(std::string_view text) { return dir_.write("case.toml", text); }
  std::string file() const { return (dir_.path() / "case.toml").string(); }

  // The single problem of a case text; fails the test if there is not exactly one.
  std::string only_problem(std::string_view text) {
    const std::vector<std::string> all = messages(parse(text).problems);
    EXPECT_EQ(all.size(), 1u) << ::testing::PrintToString(all);
    return all.empty() ? std::string() : all.front();
  }

  test_support::TempDir dir_;
};

TEST_F(CaseFile, GoodCaseGivesItsObjectsInOrder) {
  const Parsed<Case> parsed = parse(R"(
name = "Lower jaw"
[[object]]
name = "jaw"
mesh = "jaw.ply"
color = [0.85, 0.82, 0.75, 0.35]
lit = false
position_mm = [0.0, -45.0, 0.0]
[[object]]
name = "nerve_canal"
mesh = "meshes/nerve.ply"
)");
  ASSERT_TRUE(parsed.value.has_value()) << ::testing::PrintToString(messages(parsed.problems));
  const Case& c = *parsed.value;
  EXPECT_EQ(c.file, dir_.path() / "case.toml");
  EXPECT_EQ(c.name, "Lower jaw");
  ASSERT_EQ(c.objects.size(), 2u);

  EXPECT_EQ(c.objects[0].name, "jaw");
  EXPECT_EQ(c.objects[0].mesh, dir_.path() / "jaw.ply");
  EXPECT_EQ(c.objects[0].rgba, (std::array<double, 4>{0.85, 0.82, 0.75, 0.35}));
  EXPECT_FALSE(c.objects[0].lit);
  EXPECT_EQ(c.objects[0].T_marker_object,
            (std::array<double, 16>{1, 0, 0, 0, 0, 1, 0, -45, 0, 0, 1, 0, 0, 0, 0, 1}));

  // Left-out keys take the defaults of case.hpp.
  const CaseObject defaults;
  EXPECT_EQ(c.objects[1].name, "nerve_canal");
  EXPECT_EQ(c.objects[1].mesh, dir_.path() / "meshes/nerve.ply");
  EXPECT_EQ(c.objects[1].rgba, defaults.rgba);
  EXPECT_TRUE(c.objects[1].lit);
  EXPECT_EQ(c.objects[1].T_marker_object, defaults.T_marker_object);
}

TEST_F(CaseFile, AbsoluteMeshPathIsKept) {
  const fs::path mesh = dir_.path() / "jaw.ply";
  const Parsed<Case> parsed =
      parse("name = \"c\"\n[[object]]\nname = \"a\"\nmesh = \"" + mesh.string() + "\"\n");
  ASSERT_TRUE(parsed.value.has_value()) << ::testing::PrintToString(messages(parsed.problems));
  EXPECT_EQ(parsed.value->objects[0].mesh, mesh);
}

TEST_F(CaseFile, MissingMeshNamesTheResolvedPath) {
  EXPECT_EQ(only_problem("name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"gone/jaw.ply\"\n"),
            file() + ":4: object[0].mesh: mesh file " + (dir_.path() / "gone/jaw.ply").string() +
                " does not exist");
}

TEST_F(CaseFile, MeshThatIsAFolder) {
  EXPECT_EQ(only_problem("name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"meshes\"\n"),
            file() + ":4: object[0].mesh: mesh " + (dir_.path() / "meshes").string() +
                " is not a regular file");
}

TEST_F(CaseFile, BadColour) {
  EXPECT_EQ(only_problem("name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n"
                         "color = [1.2, 0, 0, 1]\n"),
            file() + ":5: object[0].color[0]: expected a number from 0 to 1 (r), got 1.2");
  EXPECT_EQ(only_problem("name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n"
                         "color = [1, 1, 1]\n"),
            file() +
                ":5: object[0].color: expected an array of 4 numbers [r, g, b, alpha], "
                "got [1, 1, 1]");
}

TEST_F(CaseFile, UnknownKeyInAnObject) {
  EXPECT_EQ(only_problem("name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n"
                         "colour = [1, 1, 1, 1]\n"),
            file() + ":5: object[0].colour: unknown key; did you mean object[0].color?");
}

TEST_F(CaseFile, UnknownTopLevelKeyOrTable) {
  EXPECT_EQ(
      only_problem("name = \"c\"\nauthor = \"x\"\n[[object]]\nname = \"jaw\"\n"
                   "mesh = \"jaw.ply\"\n"),
      file() +
          ":2: author: unknown key; allowed at the top level: name, object, marker, volume, plan");
  // A misspelt [[objects]] is unknown, and then the case has no objects at all.
  EXPECT_EQ(
      messages(parse("name = \"c\"\n[[objects]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n").problems),
      (std::vector<std::string>{
          file() + ": the case has no objects; add at least one [[object]] table with a "
                   "name and a mesh, or a [volume]",
          file() + ":2: objects: unknown table; did you mean object?"}));
}

TEST_F(CaseFile, NoObjects) {
  EXPECT_EQ(only_problem("name = \"empty\"\n"),
            file() +
                ": the case has no objects; add at least one [[object]] table with a name "
                "and a mesh, or a [volume]");
  EXPECT_EQ(only_problem("name = \"empty\"\nobject = []\n"),
            file() +
                ":2: object: the case has no objects; add at least one [[object]] table "
                "with a name and a mesh, or a [volume]");
  EXPECT_EQ(only_problem("name = \"c\"\n[object]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n"),
            file() +
                ":2: object: expected an array of tables, each written [[object]], got a "
                "table");
}

constexpr std::string_view kOneObject =
    "name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n";

TEST_F(CaseFile, AMarkerLayoutGivesEachMarkerItsIdSizeAndPlacement) {
  const Parsed<Case> parsed = parse(std::string(kOneObject) + R"(
[[marker]]
id = 0
size_mm = 50.0
[[marker]]
id = 7
size_mm = 30
position_mm = [-60.0, -45.0, 0.0]
rotation_deg = [0.0, 0.0, 90.0]
)");
  ASSERT_TRUE(parsed.value.has_value()) << ::testing::PrintToString(messages(parsed.problems));
  const std::vector<LayoutMarker>& m = parsed.value->markers;
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0].id, 0);
  EXPECT_EQ(m[0].size_mm, 50.0);
  expect_near(apply(m[0].T_case_marker, {1, 2, 3, 1}), {1, 2, 3, 1});
  EXPECT_EQ(m[1].id, 7);
  EXPECT_EQ(m[1].size_mm, 30.0);
  // Turned 90° about z, then moved: the marker's x axis is the case's y axis.
  expect_near(apply(m[1].T_case_marker, {1, 0, 0, 1}), {-60, -44, 0, 1});
}

TEST_F(CaseFile, ACaseWithoutLayoutHasNoMarkers) {
  const Parsed<Case> parsed = parse(kOneObject);
  ASSERT_TRUE(parsed.value.has_value());
  EXPECT_TRUE(parsed.value->markers.empty());
}

TEST_F(CaseFile, LayoutMistakesNameTheMarker) {
  const std::string base(kOneObject);  // 4 lines
  EXPECT_EQ(messages(parse(base + "[[marker]]\nposition_mm = [0, 0, 0]\n").problems),
            (std::vector<std::string>{
                file() + ":5: marker[0].id: missing; every marker needs its id",
                file() + ":5: marker[0].size_mm: missing; every marker needs the side of its "
                         "black square in millimetres"}));
  EXPECT_EQ(only_problem(base + "[[marker]]\nid = 3\nsize_mm = 50\n[[marker]]\nid = 3\n"
                                "size_mm = 30\n"),
            file() +
                ":9: marker[1].id: marker id 3 is already marker[0]; each marker of the layout "
                "is one id");
  EXPECT_EQ(only_problem(base + "[[marker]]\nid = 1\nsize_mm = 0\n"),
            file() +
                ":7: marker[0].size_mm: expected a number greater than 0 and at most 1000, "
                "got 0");
  EXPECT_EQ(only_problem("marker = []\n" + base),
            file() +
                ":1: marker: expected an array of tables, each written [[marker]] with id and "
                "size_mm, got []");
}

TEST_F(CaseFile, LayoutIdsAreCheckedAgainstTheDictionaryWhenGiven) {
  const fs::path f = write(std::string(kOneObject) + "[[marker]]\nid = 50\nsize_mm = 50\n");
  EXPECT_TRUE(parse_case_file(f).problems.empty());
  EXPECT_EQ(messages(parse_case_file(f, "DICT_4X4_50").problems),
            (std::vector<std::string>{
                file() + ":6: marker[0].id: expected an integer from 0 to 49 (DICT_4X4_50 has "
                         "50 markers), got 50"}));
}

TEST_F(CaseFile, DuplicateObjectNames) {
  EXPECT_EQ(only_problem("name = \"c\"\n"
                         "[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n"
                         "[[object]]\nname = \"jaw\"\nmesh = \"meshes/nerve.ply\"\n"),
            file() +
                ":6: object[1].name: \"jaw\" is already the name of object[0]; names must "
                "be unique within a case");
}

TEST_F(CaseFile, MissingRequiredKeysNameTheObjectHeader) {
  EXPECT_EQ(messages(parse("[[object]]\nlit = true\n").problems),
            (std::vector<std::string>{
                file() + ": name: missing; a case needs name = \"...\"",
                file() + ":1: object[0].name: missing; every object needs a name",
                file() + ":1: object[0].mesh: missing; every object needs a mesh file"}));
}

TEST_F(CaseFile, SeveralProblemsAreAllReportedInLineOrder) {
  EXPECT_EQ(messages(parse(R"(name = "c"
[[object]]
name = "jaw"
mesh = "jaw.ply"
lit = "yes"
[[object]]
name = "jaw"
mesh = "nerve.ply"
rotation_deg = [0, 0]
)")
                         .problems),
            (std::vector<std::string>{
                file() + ":5: object[0].lit: expected true or false, got \"yes\"",
                file() + ":7: object[1].name: \"jaw\" is already the name of object[0]; names "
                         "must be unique within a case",
                file() + ":8: object[1].mesh: mesh file " + (dir_.path() / "nerve.ply").string() +
                    " does not exist",
                file() + ":9: object[1].rotation_deg: expected an array of 3 numbers [about x, "
                         "about y, about z], got [0, 0]"}));
}

TEST_F(CaseFile, SyntaxErrorGivesItsLine) {
  const std::string problem = only_problem("name = \"c\"\n[[object]\n");
  EXPECT_EQ(problem.rfind(file() + ":2: TOML syntax error: ", 0), 0u) << problem;
}

TEST(CaseFileMissing, NamesTheFileAndTheOsError) {
  const test_support::TempDir dir;
  const Parsed<Case> parsed = parse_case_file(dir.path() / "case.toml");
  EXPECT_FALSE(parsed.value.has_value());
  EXPECT_EQ(messages(parsed.problems),
            std::vector<std::string>{(dir.path() / "case.toml").string() +
                                     ": cannot read case file: No such file or directory"});
}

// ---- input hardening ------------------------------------------------------------------

TEST_F(CaseFile, PlacementsAreBoundedLikeTheGeometryTheyAre) {
  const std::string base = "name = \"c\"\n[[object]]\nname = \"a\"\nmesh = \"jaw.ply\"\n";
  EXPECT_EQ(only_problem(base + "position_mm = [0, 1e300, 0]\n"),
            file() +
                ":5: object[0].position_mm[1]: expected a number from -10000 to 10000 (y), "
                "got 1e+300");
  EXPECT_EQ(only_problem(base + "rotation_deg = [0, 0, -720]\n"),
            file() +
                ":5: object[0].rotation_deg[2]: expected a number from -360 to 360 "
                "(about z), got -720");
  EXPECT_EQ(only_problem(base + "[[marker]]\nid = 0\nsize_mm = 50\nposition_mm = [nan, 0, 0]\n"),
            file() +
                ":8: marker[0].position_mm[0]: expected a finite number from -10000 to "
                "10000 (x), got nan");
  EXPECT_TRUE(parse(base + "position_mm = [-10000, 10000, 0]\nrotation_deg = [360, -360, 0]\n")
                  .problems.empty());
}

TEST(CaseFileHardening, AFifoOrADeviceIsRefusedWithoutBeingRead) {
  const test_support::TempDir dir;
  const fs::path fifo = dir.path() / "case.toml";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_EQ(messages(parse_case_file(fifo).problems),
            std::vector<std::string>{fifo.string() +
                                     ": cannot read case file: not a regular file (a FIFO)"});
  EXPECT_EQ(messages(parse_case_file("/dev/zero").problems),
            std::vector<std::string>{
                "/dev/zero: cannot read case file: not a regular file (a character device)"});
}

TEST(CaseFileHardening, AFileOverTheCapIsRefusedBeforeParsing) {
  const test_support::TempDir dir;
  const fs::path file = dir.write("case.toml", std::string(kMaxCaseBytes + 1, '#'));
  EXPECT_EQ(messages(parse_case_file(file).problems),
            std::vector<std::string>{file.string() +
                                     ": case file too large: 1048577 bytes (at most 1 MiB)"});
}

TEST(ShippedExampleCase, ParsesWithoutProblemsIfPresent) {
  const fs::path example = fs::path(OSTD_SOURCE_DIR) / "config/cases/example/case.toml";
  if (!fs::exists(example)) GTEST_SKIP() << example << " is not in the tree yet";
  const Parsed<Case> parsed = parse_case_file(example);
  EXPECT_EQ(messages(parsed.problems), std::vector<std::string>{});
  ASSERT_TRUE(parsed.value.has_value());
  EXPECT_FALSE(parsed.value->objects.empty());
}

TEST(ShippedExampleCase, ItsPlanIsTheImplantsAxisFromPlatformToApex) {
  // make_example_case puts the implant's platform at [17.011, -45.171, 20.5] (case.toml's
  // implant position) with its axis along z and its apex 10 mm down it.
  const Parsed<Case> parsed =
      parse_case_file(fs::path(OSTD_SOURCE_DIR) / "config/cases/example/case.toml");
  ASSERT_TRUE(parsed.value.has_value()) << ::testing::PrintToString(messages(parsed.problems));
  ASSERT_TRUE(parsed.value->plan.has_value());
  const CasePlan& plan = *parsed.value->plan;
  EXPECT_EQ(plan.entry_mm, (std::array<double, 3>{17.011, -45.171, 20.5}));
  EXPECT_EQ(plan.apex_mm, (std::array<double, 3>{17.011, -45.171, 10.5}));
  EXPECT_EQ(plan.diameter_mm, 4.0);
  EXPECT_EQ(plan.length_mm, 10.0);
  EXPECT_EQ(plan.safety_margin_mm, 2.0);
  EXPECT_EQ(plan.nerve_object, "nerve_canal");
  const auto implant = std::find_if(parsed.value->objects.begin(), parsed.value->objects.end(),
                                    [](const CaseObject& o) { return o.name == "implant"; });
  ASSERT_NE(implant, parsed.value->objects.end());
  // The implant's platform (its frame's origin) is the entry, its apex (0, 0, -10) the apex.
  expect_near(apply(implant->T_marker_object, {0, 0, 0, 1}), {17.011, -45.171, 20.5, 1});
  expect_near(apply(implant->T_marker_object, {0, 0, -10, 1}), {17.011, -45.171, 10.5, 1});
}

// ---- the drilling plan: [plan] -------------------------------------------------------

constexpr std::string_view kTwoObjects =
    "name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n"
    "[[object]]\nname = \"nerve_canal\"\nmesh = \"meshes/nerve.ply\"\n";  // lines 1-7

TEST_F(CaseFile, APlanGivesItsPointsSizesAndDefaults) {
  const Parsed<Case> parsed = parse(std::string(kTwoObjects) +
                                    "[plan]\nentry_mm = [1, 2, 20]\napex_mm = [1, 2, 8]\n"
                                    "diameter_mm = 3.5\n");
  ASSERT_TRUE(parsed.value.has_value()) << ::testing::PrintToString(messages(parsed.problems));
  ASSERT_TRUE(parsed.value->plan.has_value());
  const CasePlan& plan = *parsed.value->plan;
  EXPECT_EQ(plan.entry_mm, (std::array<double, 3>{1, 2, 20}));
  EXPECT_EQ(plan.apex_mm, (std::array<double, 3>{1, 2, 8}));
  EXPECT_EQ(plan.diameter_mm, 3.5);
  EXPECT_EQ(plan.length_mm, 12.0) << "without length_mm, the hole's own depth";
  EXPECT_EQ(plan.safety_margin_mm, 2.0);
  EXPECT_EQ(plan.nerve_object, "nerve_canal");
  EXPECT_FALSE(parse(kTwoObjects).value->plan.has_value()) << "no [plan]: nothing to drill";
}

TEST_F(CaseFile, PlanMistakesNameTheKeyAndWhatWasExpected) {
  const std::string head = std::string(kTwoObjects) + "[plan]\n";  // [plan] on line 8
  const std::string points = "entry_mm = [0, 0, 20]\napex_mm = [0, 0, 10]\ndiameter_mm = 4\n";
  // A length that is not the hole's depth.
  EXPECT_EQ(only_problem(head + points + "length_mm = 11.5\n"),
            file() +
                ":12: plan.length_mm: 11.5 mm, but |apex_mm − entry_mm| is 10 mm; the hole "
                "runs from entry to apex, so they must agree to 0.05 mm");
  EXPECT_TRUE(parse(head + points + "length_mm = 10.04\n").value.has_value())
      << "within 0.05 mm is the same depth printed to fewer decimals";
  // A nerve that is not an object, with a suggestion; the default named as such.
  EXPECT_EQ(only_problem(head + points + "nerve_object = \"nerve_canl\"\n"),
            file() +
                ":12: plan.nerve_object: \"nerve_canl\" is not an object of the case, whose "
                "objects are jaw, nerve_canal; did you mean \"nerve_canal\"?");
  EXPECT_EQ(only_problem("name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n[plan]\n" +
                         points),
            file() +
                ":5: plan.nerve_object: \"nerve_canal\" (the default) is not an object of the "
                "case, whose objects are jaw");
  // A margin that keeps nothing.
  EXPECT_EQ(only_problem(head + points + "safety_margin_mm = 0\n"),
            file() +
                ":12: plan.safety_margin_mm: expected a number greater than 0 and at most 20 "
                "(the closest the drill tip may come to the nerve), got 0");
  EXPECT_EQ(only_problem(head + points + "safety_margin_mm = -1.5\n"),
            file() +
                ":12: plan.safety_margin_mm: expected a number greater than 0 and at most 20 "
                "(the closest the drill tip may come to the nerve), got -1.5");
  // No axis.
  EXPECT_EQ(only_problem(head + "entry_mm = [0, 0, 20]\napex_mm = [0, 0.5, 20]\ndiameter_mm = 4\n"),
            file() +
                ":10: plan.apex_mm: is 0.5 mm from entry_mm; the hole needs an axis: apex_mm at "
                "least 1 mm from entry_mm");
  // Missing keys, at the header.
  EXPECT_EQ(messages(parse(head + "diameter_mm = 4\n").problems),
            (std::vector<std::string>{
                file() + ":8: plan.entry_mm: missing; the plan needs the point where the drill "
                         "meets the bone, [x, y, z] in the case frame (mm)",
                file() + ":8: plan.apex_mm: missing; the plan needs the hole's deepest point, "
                         "[x, y, z] in the case frame (mm)"}));
  EXPECT_EQ(only_problem(head + "entry_mm = [0, 0, 20]\napex_mm = [0, 0, 10]\n"),
            file() + ":8: plan.diameter_mm: missing; the plan needs the implant's diameter");
  // Types and unknown keys as everywhere else.
  EXPECT_EQ(only_problem(head + "entry_mm = [0, 0]\napex_mm = [0, 0, 10]\ndiameter_mm = 4\n"),
            file() + ":9: plan.entry_mm: expected an array of 3 numbers [x, y, z], got [0, 0]");
  EXPECT_EQ(only_problem(head + points + "margin_mm = 3\n"),
            file() +
                ":12: plan.margin_mm: unknown key; allowed here: entry_mm, apex_mm, "
                "diameter_mm, length_mm, safety_margin_mm, nerve_object");
  EXPECT_EQ(only_problem("plan = 3\n" + std::string(kTwoObjects)),
            file() + ":1: plan: expected a table, written [plan], got 3");
}

// ---- the placement matrix ------------------------------------------------------------

TEST(MarkerFromObject, NoRotationNoTranslationIsIdentity) {
  EXPECT_EQ(marker_from_object({0, 0, 0}, {0, 0, 0}), CaseObject{}.T_marker_object);
}

TEST(MarkerFromObject, NinetyAboutXMapsYToZ) {
  const auto T = marker_from_object({0, 0, 0}, {90, 0, 0});
  expect_near(apply(T, {0, 1, 0, 0}), {0, 0, 1, 0});
  expect_near(apply(T, {0, 0, 1, 0}), {0, -1, 0, 0});
  expect_near(apply(T, {1, 0, 0, 0}), {1, 0, 0, 0});
}

TEST(MarkerFromObject, NinetyAboutYMapsZToXAndAboutZMapsXToY) {
  expect_near(apply(marker_from_object({0, 0, 0}, {0, 90, 0}), {0, 0, 1, 0}), {1, 0, 0, 0});
  expect_near(apply(marker_from_object({0, 0, 0}, {0, 0, 90}), {1, 0, 0, 0}), {0, 1, 0, 0});
}

TEST(MarkerFromObject, RotatesAboutXFirstThenYThenZ) {
  // With T = Ry(90)·Rx(90): y → z (Rx) → x (Ry). The other order, Rx·Ry, would give z.
  const auto T = marker_from_object({0, 0, 0}, {90, 90, 0});
  expect_near(apply(T, {0, 1, 0, 0}), {1, 0, 0, 0});
  expect_near(apply(T, {1, 0, 0, 0}), {0, 0, -1, 0});
  // All three: x → x (Rx 90) → -z (Ry 90) → -z (Rz 90 leaves z).
  const auto U = marker_from_object({0, 0, 0}, {90, 90, 90});
  expect_near(apply(U, {1, 0, 0, 0}), {0, 0, -1, 0});
  // y → z → x → y.
  expect_near(apply(U, {0, 1, 0, 0}), {0, 1, 0, 0});
}

TEST(MarkerFromObject, TranslatesAfterRotating) {
  const auto T = marker_from_object({10, 20, 30}, {0, 0, 90});
  expect_near(apply(T, {1, 0, 0, 1}), {10, 21, 30, 1});  // a point: rotated, then moved
  expect_near(apply(T, {1, 0, 0, 0}), {0, 1, 0, 0});     // a direction: rotated only
  EXPECT_EQ(T[3], 10.0);
  EXPECT_EQ(T[7], 20.0);
  EXPECT_EQ(T[11], 30.0);
}

TEST_F(CaseFile, PlacementKeysGiveTheComposedMatrix) {
  const Parsed<Case> parsed = parse(
      "name = \"c\"\n[[object]]\nname = \"a\"\nmesh = \"jaw.ply\"\n"
      "position_mm = [1, 2, 3]\nrotation_deg = [90, 0, 0]\n");
  ASSERT_TRUE(parsed.value.has_value()) << ::testing::PrintToString(messages(parsed.problems));
  EXPECT_EQ(parsed.value->objects[0].T_marker_object, marker_from_object({1, 2, 3}, {90, 0, 0}));
}

}  // namespace
}  // namespace ostd::config

namespace ostd::config {
namespace {

// [volume]: the case's scan. The parser checks the keys and that the path is there; reading
// the scan itself is the session's (test_scan_case drives that end to end).
class VolumeTable : public CaseFile {
 protected:
  VolumeTable() { dir_.write("ct/slice1.dcm", "not read by the parser"); }
  std::string with_volume(const std::string& volume) {
    return "name = \"c\"\n[[object]]\nname = \"jaw\"\nmesh = \"jaw.ply\"\n[volume]\n" + volume;
  }
  static constexpr const char* kFiducials =
      "[[volume.fiducial]]\nscan_mm = [1, 2, 3]\ncase_mm = [4, 5, 6]\n"
      "[[volume.fiducial]]\nscan_mm = [10, 2, 3]\ncase_mm = [13, 5, 6]\n"
      "[[volume.fiducial]]\nscan_mm = [1, 20, 3]\ncase_mm = [4, 23, 6]\n";
};

TEST_F(VolumeTable, EveryKeyIsRead) {
  const Parsed<Case> parsed = parse(
      with_volume("path = \"ct\"\nseries_uid = \"1.2.3\"\nmax_fre_mm = 0.5\ntransfer = \"canal\"\n"
                  "window = 1200\nlevel = 300\nstep_voxels = 0.75\nresolution_scale = 0.5\n"
                  "shading = false\nroi_min_mm = [-30, -60, 0]\nroi_max_mm = [30, -20, 40]\n"
                  "clip_plane = [0, 0, 1, -20]\nmax_side = 192\n" +
                  std::string(kFiducials)));
  ASSERT_TRUE(parsed.value) << ::testing::PrintToString(messages(parsed.problems));
  ASSERT_TRUE(parsed.value->volume);
  const CaseVolume& v = *parsed.value->volume;
  EXPECT_EQ(v.path, dir_.path() / "ct");
  EXPECT_EQ(v.series_uid, "1.2.3");
  EXPECT_FALSE(v.T_case_patient);
  ASSERT_EQ(v.fiducials.size(), 3u);
  EXPECT_EQ(v.fiducials[1].scan_mm, (std::array<double, 3>{10, 2, 3}));
  EXPECT_EQ(v.fiducials[2].case_mm, (std::array<double, 3>{4, 23, 6}));
  EXPECT_EQ(v.max_fre_mm, 0.5);
  EXPECT_EQ(v.transfer, "canal");
  EXPECT_EQ(v.window, 1200);
  EXPECT_EQ(v.level, 300);
  EXPECT_EQ(v.step_voxels, 0.75);
  EXPECT_EQ(v.resolution_scale, 0.5);
  EXPECT_FALSE(v.shading);
  EXPECT_EQ(*v.roi_min_mm, (std::array<double, 3>{-30, -60, 0}));
  EXPECT_EQ(*v.roi_max_mm, (std::array<double, 3>{30, -20, 40}));
  EXPECT_EQ(*v.clip_plane, (std::array<double, 4>{0, 0, 1, -20}));
  EXPECT_EQ(v.max_side, 192);
}

TEST_F(VolumeTable, TransferPointsOfTheCase) {
  const Parsed<Case> parsed =
      parse(with_volume("path = \"ct\"\ntransfer_points = [[-100, 0, 1, 0, 0], [50, 0, 1, 0, 0.5], "
                        "[300, 1, 1, 1, 0]]\nmax_gradient_per_mm = 800\n" +
                        std::string(kFiducials)));
  ASSERT_TRUE(parsed.value) << ::testing::PrintToString(messages(parsed.problems));
  const CaseVolume& v = *parsed.value->volume;
  ASSERT_EQ(v.transfer_points.size(), 3u);
  EXPECT_EQ(v.transfer_points[1], (std::array<double, 5>{50, 0, 1, 0, 0.5}));
  EXPECT_EQ(v.max_gradient_per_mm, 800);
  EXPECT_EQ(only_problem(with_volume("path = \"ct\"\ntransfer_points = [[10, 0, 1, 0, 0], "
                                     "[5, 0, 1, 0, 1]]\n" +
                                     std::string(kFiducials))),
            file() + ":7: volume.transfer_points[1]: values must increase from point to point");
  EXPECT_EQ(only_problem(with_volume("path = \"ct\"\ntransfer = \"bone\"\n"
                                     "transfer_points = [[0, 0, 1, 0, 0], [5, 0, 1, 0, 1]]\n" +
                                     std::string(kFiducials))),
            file() +
                ":5: volume.transfer_points: give a preset (transfer) or points of your own "
                "(transfer_points), not both");
  EXPECT_EQ(only_problem(with_volume("path = \"ct\"\ntransfer_points = [[0, 0, 2, 0, 0], "
                                     "[5, 0, 1, 0, 1]]\n" +
                                     std::string(kFiducials))),
            file() + ":7: volume.transfer_points[0][2]: expected a number from 0 to 1 (g), got 2");
}

TEST_F(VolumeTable, APlacementInsteadOfFiducialsAndAScanAlone) {
  const Parsed<Case> parsed =
      parse("name = \"ct only\"\n[volume]\npath = \"ct\"\nposition_mm = [5, 0, 0]\n");
  ASSERT_TRUE(parsed.value) << ::testing::PrintToString(messages(parsed.problems));
  EXPECT_TRUE(parsed.value->objects.empty());
  ASSERT_TRUE(parsed.value->volume && parsed.value->volume->T_case_patient);
  EXPECT_EQ((*parsed.value->volume->T_case_patient)[3], 5.0);
  EXPECT_EQ(parsed.value->volume->transfer, "bone") << "the default preset";
}

TEST_F(VolumeTable, ARigidTransformPlacesTheScanAndAnythingElseIsRefused) {
  // 90° about z, then 10 mm along x.
  const Parsed<Case> parsed =
      parse(with_volume("path = \"ct\"\ntransform = [0, -1, 0, 10, 1, 0, 0, 0, 0, 0, 1, 0, "
                        "0, 0, 0, 1]\n"));
  ASSERT_TRUE(parsed.value) << ::testing::PrintToString(messages(parsed.problems));
  const std::array<double, 16> T = *parsed.value->volume->T_case_patient;
  expect_near(apply(T, {1, 0, 0, 1}), {10, 1, 0, 1});
  const std::string rigid = "rotation must be orthonormal with determinant +1";
  for (const char* bad : {"[2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1]",     // scaled
                          "[-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]",    // mirrored
                          "[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1]"}) {  // projective
    EXPECT_NE(only_problem(with_volume("path = \"ct\"\ntransform = " + std::string(bad) + "\n"))
                  .find(rigid),
              std::string::npos)
        << bad;
  }
  EXPECT_EQ(only_problem(with_volume("path = \"ct\"\ntransform = [1, 0, 0]\n")),
            file() +
                ":7: volume.transform: expected 16 numbers: a rigid 4×4 transform, row by "
                "row, got [1, 0, 0]");
}

TEST_F(VolumeTable, EachMistakeIsNamedWithItsLine) {
  EXPECT_EQ(only_problem(with_volume("position_mm = [0, 0, 0]\n")),
            file() + ":5: volume.path: missing; a DICOM series' folder or a NIfTI file");
  EXPECT_EQ(
      only_problem(with_volume("path = \"scans/ct\"\nposition_mm = [0, 0, 0]\n")),
      file() + ":6: volume.path: scan " + (dir_.path() / "scans/ct").string() + " does not exist");
  EXPECT_EQ(only_problem(with_volume("path = \"ct\"\n")),
            file() +
                ":5: volume: not placed: give the scan's position_mm and rotation_deg in the "
                "case frame, its transform, or at least 3 [[volume.fiducial]] pairs");
  EXPECT_EQ(only_problem(
                with_volume("path = \"ct\"\nposition_mm = [0, 0, 0]\n" + std::string(kFiducials))),
            file() +
                ":5: volume: placed twice: give position_mm/rotation_deg, a transform or "
                "[[volume.fiducial]], only one of them");
  EXPECT_EQ(only_problem(with_volume("path = \"ct\"\n[[volume.fiducial]]\nscan_mm = [1, 2, 3]\n"
                                     "case_mm = [4, 5, 6]\n")),
            file() +
                ":5: volume.fiducial: 1 given; a rigid fit needs at least 3 fiducials not on "
                "one line");
  EXPECT_EQ(only_problem(with_volume("path = \"ct\"\n[[volume.fiducial]]\nscan_mm = [1, 2, 3]\n" +
                                     std::string(kFiducials).substr(60))),
            file() +
                ":7: volume.fiducial[0].case_mm: missing; a fiducial is a point in the scan "
                "(scan_mm) and the same point on the model (case_mm)");
  EXPECT_EQ(
      only_problem(with_volume("path = \"ct\"\ntransfer = \"bones\"\n" + std::string(kFiducials))),
      file() +
          ":7: volume.transfer: expected one of bone, soft-tissue, canal, got "
          "\"bones\" (did you mean \"bone\"?)");
  EXPECT_EQ(only_problem(
                with_volume("path = \"ct\"\nroi_min_mm = [0, 0, 0]\n" + std::string(kFiducials))),
            file() +
                ":5: volume.roi_min_mm: the region of interest needs both roi_min_mm and "
                "roi_max_mm");
  EXPECT_EQ(only_problem(with_volume("path = \"ct\"\nroi_min_mm = [0, 0, 0]\n"
                                     "roi_max_mm = [10, 0, 10]\n" +
                                     std::string(kFiducials))),
            file() + ":5: volume.roi_max_mm: must be above roi_min_mm along y");
  EXPECT_EQ(only_problem(with_volume("path = \"ct\"\nclip_plane = [0, 0, 0, 5]\n" +
                                     std::string(kFiducials))),
            file() + ":7: volume.clip_plane: the normal [nx, ny, nz] must not be zero");
  EXPECT_EQ(
      only_problem(with_volume("path = \"ct\"\nresolution_scale = 2\n" + std::string(kFiducials))),
      file() + ":7: volume.resolution_scale: expected a number from 0.25 to 1, got 2");
}

}  // namespace
}  // namespace ostd::config

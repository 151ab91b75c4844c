// `ostd bench soak` as `make bench` calls it: the figures are all there and consistent
// with one another. Never timing and never a growth bound: those are figures for the
// benchmark's reader, and a test that depended on them would fail on a busy machine.
#include <gtest/gtest.h>

#include <cstdint>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;

// The number after `label` on its own line of `out`, e.g. "peak RSS:   123456 KiB".
double figure(const std::string& out, const std::string& label) {
  const std::regex line("(^|\n)" + label + " +([-+]?[0-9]+(\\.[0-9]+)?)");
  std::smatch m;
  if (!std::regex_search(out, m, line)) {
    ADD_FAILURE() << "no \"" << label << "\" line in:\n" << out;
    return -1.0;
  }
  return std::stod(m[2].str());
}

TEST(SoakCli, PrintsTheSampleTableAndTheFigures) {
  const std::string config = (source_config_dir() / "ostd.toml").string();
  const ProcessResult r =
      run_ostd({"bench", "soak", "--config", config, "--frames", "300", "--every", "50"}, 300);
  ASSERT_EQ(r.status, 0) << r.out << r.err;

  EXPECT_NE(r.out.find("ostd bench soak: 300 frames of sim:"), std::string::npos) << r.out;

  // One row per 50 frames: the frame count and the RSS and peak in KiB.
  const std::regex row("^ *([0-9]+) +([0-9]+) +([0-9]+)$");
  std::istringstream lines(r.out);
  std::string line;
  std::vector<uint64_t> frames, rss, peak;
  while (std::getline(lines, line)) {
    std::smatch m;
    if (!std::regex_match(line, m, row)) continue;
    frames.push_back(std::stoull(m[1].str()));
    rss.push_back(std::stoull(m[2].str()));
    peak.push_back(std::stoull(m[3].str()));
  }
  ASSERT_EQ(frames.size(), 6u) << r.out;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i], 50 * (i + 1)) << r.out;
    EXPECT_GT(rss[i], 0u) << r.out;
    EXPECT_GE(peak[i], rss[i]) << r.out;
  }

  // Not that each sample's peak is at least the one before: the kernel updates its
  // high-water mark lazily, and a later reading can be a few pages lower. The summary's
  // peak is the highest of all readings.
  const double peak_kib = figure(r.out, "peak RSS:");
  EXPECT_GT(peak_kib, 0.0);
  for (const uint64_t p : peak) EXPECT_GE(peak_kib, static_cast<double>(p)) << r.out;
  for (const char* label : {"RSS before loop:", "RSS after warm-up:", "RSS at end:"}) {
    const double v = figure(r.out, label);
    EXPECT_GT(v, 0.0) << label;
    EXPECT_LE(v, peak_kib) << label << "\n" << r.out;
  }
  // 300 frames, a warm-up of 30: all six samples are fitted, so there is a slope (its
  // value is the benchmark's business, not the test's).
  figure(r.out, "growth:");
  EXPECT_NE(r.out.find("fit over 6 samples"), std::string::npos) << r.out;
  EXPECT_GT(figure(r.out, "frames per second:"), 0.0);
  EXPECT_NE(r.out.find("(300 frames in"), std::string::npos) << r.out;
}

TEST(SoakCli, MissingConfigExits1NamingTheFile) {
  const fs::path dir = make_temp_dir("SoakCliMissingConfig");
  const fs::path missing = dir / "no-such-ostd.toml";
  const ProcessResult r = run_ostd({"bench", "soak", "--config", missing.string()});
  fs::remove_all(dir);
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.err.find(missing.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("ostd bench soak"), std::string::npos) << r.err;
}

TEST(SoakCli, EveryLargerThanFramesIsRefused) {
  const std::string config = (source_config_dir() / "ostd.toml").string();
  const ProcessResult r =
      run_ostd({"bench", "soak", "--config", config, "--frames", "10", "--every", "20"});
  EXPECT_EQ(r.status, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("--every"), std::string::npos) << r.err;
}

TEST(SoakCli, HelpAndUsageErrors) {
  const ProcessResult help = run_ostd({"bench", "soak", "--help"});
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("--every"), std::string::npos) << help.out;
  EXPECT_EQ(run_ostd({"bench", "soak", "--frames", "0"}).status, 2);
  EXPECT_EQ(run_ostd({"bench", "soak", "--every", "x"}).status, 2);
}

}  // namespace
}  // namespace ostd::test

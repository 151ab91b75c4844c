// The fuzz targets in `make test`: every reader on its seeds (which it must take), on
// cuts and byte changes of them made the same way every run, and on every input `make
// fuzz` ever found (tests/fuzz/regressions/<target>/, each a file that once crashed,
// hung, went over budget or broke a rule). Each must be taken, or refused with an
// ostd::Error naming the file; a crash ends this test, and anything else fails it.
#include <filesystem>
#include <fstream>
#include <ostream>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/fuzz/fuzz_targets.hpp"

namespace ostd::fuzz {
namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// What a fuzzer tries first: the input cut short, a byte changed, a byte gone, a byte
// doubled, each at positions spread over the input and drawn from a fixed seed.
std::vector<std::string> mutations(const std::string& seed) {
  std::vector<std::string> out;
  std::mt19937 random(20260114);
  const std::size_t n = seed.size();
  for (std::size_t k = 0; k < 64 && n > 0; ++k) out.push_back(seed.substr(0, n * k / 64));
  std::uniform_int_distribution<std::size_t> at(0, n == 0 ? 0 : n - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int k = 0; k < 192 && n > 0; ++k) {
    std::string m = seed;
    const std::size_t i = at(random);
    switch (k % 3) {
      case 0:
        m[i] = static_cast<char>(byte(random));
        break;
      case 1:
        m.erase(i, 1);
        break;
      default:
        m.insert(i, 1, m[i]);
    }
    out.push_back(std::move(m));
  }
  return out;
}

class FuzzTarget : public ::testing::TestWithParam<Target> {};

}  // namespace

// A target by its name in test output.
void PrintTo(const Target& target, std::ostream* os) {
  *os << target.name;
}

namespace {

TEST_P(FuzzTarget, TakesEverySeed) {
  const std::vector<std::string> all = seeds(GetParam().name);
  ASSERT_GE(all.size(), 2u) << "a target needs seeds of more than one kind of file";
  for (std::size_t i = 0; i < all.size(); ++i) {
    bool taken = false;
    EXPECT_NO_THROW(taken = GetParam().run(all[i])) << "seed " << i;
    EXPECT_TRUE(taken) << "seed " << i << " is refused, so fuzzing would start shallow";
  }
}

TEST_P(FuzzTarget, TakesOrRefusesByNameEveryCutAndChangeOfItsSeeds) {
  int refused = 0, total = 0;
  for (const std::string& seed : seeds(GetParam().name)) {
    for (const std::string& input : mutations(seed)) {
      bool taken = true;
      EXPECT_NO_THROW(taken = GetParam().run(input)) << "mutation " << total;
      refused += taken ? 0 : 1;
      ++total;
    }
  }
  EXPECT_GT(refused, 0) << "no mutation refused: the target checks nothing";
}

TEST_P(FuzzTarget, EveryInputMakeFuzzFoundStaysFixed) {
  const fs::path dir = fs::path(OSTD_FUZZ_REGRESSIONS_DIR) / std::string(GetParam().name);
  if (!fs::is_directory(dir)) GTEST_SKIP() << "no findings kept for this target";
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
    EXPECT_NO_THROW(GetParam().run(read(e.path()))) << e.path();
  }
}

INSTANTIATE_TEST_SUITE_P(EveryReader, FuzzTarget,
                         ::testing::ValuesIn(targets().begin(), targets().end()),
                         [](const ::testing::TestParamInfo<Target>& info) {
                           return std::string(info.param.name);
                         });

// make fuzz builds one binary per name of tests/fuzz/CMakeLists.txt; each must be a target,
// and each target must be built, or a reader would silently go unfuzzed.
TEST(FuzzTargets, TheBuildFuzzesEveryTarget) {
  std::set<std::string> built;
  std::istringstream names(OSTD_FUZZ_TARGET_NAMES);
  for (std::string name; std::getline(names, name, ';');) built.insert(name);
  std::set<std::string> defined;
  for (const Target& t : targets()) defined.insert(std::string(t.name));
  EXPECT_EQ(built, defined);
  for (const fs::directory_entry& e : fs::directory_iterator(OSTD_FUZZ_REGRESSIONS_DIR)) {
    if (e.is_directory()) {
      EXPECT_TRUE(defined.count(e.path().filename().string())) << e.path() << " names no target";
    }
  }
}

}  // namespace
}  // namespace ostd::fuzz

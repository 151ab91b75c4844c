// read_bounded_file: what the box is pushed is read only if it is a regular file within
// its kind's cap. A FIFO must not block (this test would hang if it did), /dev/zero must
// not be read until memory runs out, and each refusal names the file and why.
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "daemon/common/bounded_file.hpp"
#include "daemon/common/error.hpp"

namespace ostd {
namespace {

namespace fs = std::filesystem;

class BoundedFile : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = (fs::temp_directory_path() / "ostd-bounded-XXXXXX").string();
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& bytes) const {
    fs::path file = dir_ / name;
    std::ofstream(file, std::ios::binary) << bytes;
    return file;
  }

  static std::string error_of(const fs::path& file, std::uintmax_t max_bytes) {
    try {
      read_bounded_file(file, "test file", max_bytes);
    } catch (const Error& e) {
      return e.what();
    }
    return "no error";
  }

  fs::path dir_;
};

TEST_F(BoundedFile, ReadsARegularFileWholeUpToItsCap) {
  const std::string bytes("a\0b\nc", 5);
  const fs::path file = write("f.txt", bytes);
  EXPECT_EQ(read_bounded_file(file, "test file", 5), bytes);
  EXPECT_EQ(read_bounded_file(write("empty", ""), "test file", 5), "");
}

TEST_F(BoundedFile, ReadsThroughASymlinkToARegularFile) {
  const fs::path file = write("target", "content");
  fs::create_symlink(file, dir_ / "link");
  EXPECT_EQ(read_bounded_file(dir_ / "link", "test file", 100), "content");
}

TEST_F(BoundedFile, RefusesAFileOverItsCapNamingBothSizes) {
  const fs::path file = write("big", std::string(2048, 'x'));
  EXPECT_EQ(error_of(file, 2047),
            file.string() + ": test file too large: 2 KiB (at most 2047 bytes)");
  EXPECT_EQ(error_of(file, 1024), file.string() + ": test file too large: 2 KiB (at most 1 KiB)");
  EXPECT_NO_THROW(read_bounded_file(file, "test file", 2048));
}

TEST_F(BoundedFile, RefusesAMissingFileAndAFolder) {
  EXPECT_EQ(error_of(dir_ / "nope", 100),
            (dir_ / "nope").string() + ": cannot read test file: No such file or directory");
  EXPECT_EQ(error_of(dir_, 100), dir_.string() + ": cannot read test file: Is a directory");
}

TEST_F(BoundedFile, RefusesAFifoWithoutWaitingForAWriter) {
  const fs::path fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_EQ(error_of(fifo, 100),
            fifo.string() + ": cannot read test file: not a regular file (a FIFO)");
  EXPECT_EQ(bounded_file_problem(fifo, "test file", 100),
            "cannot read test file: not a regular file (a FIFO)");
}

TEST_F(BoundedFile, RefusesACharacterDeviceInsteadOfReadingItForEver) {
  EXPECT_EQ(error_of("/dev/zero", 1 << 20),
            "/dev/zero: cannot read test file: not a regular file (a character device)");
  EXPECT_EQ(error_of("/dev/null", 1 << 20),
            "/dev/null: cannot read test file: not a regular file (a character device)");
}

TEST_F(BoundedFile, TheTryFormGivesTheProblemWithoutThePath) {
  std::string problem;
  EXPECT_FALSE(try_read_bounded_file("/dev/zero", "config file", 10, problem).has_value());
  EXPECT_EQ(problem, "cannot read config file: not a regular file (a character device)");
}

TEST_F(BoundedFile, CheckWithoutReadingAppliesTheSameRules) {
  const fs::path file = write("video", std::string(100, 'v'));
  EXPECT_EQ(bounded_file_problem(file, "video", 100), "");
  EXPECT_EQ(bounded_file_problem(file, "video", 99),
            "video too large: 100 bytes (at most 99 bytes)");
  EXPECT_EQ(bounded_file_problem(dir_ / "missing", "video", 99),
            "cannot read video: No such file or directory");
}

TEST(DescribeBytes, UsesWholeUnitsOrExactBytes) {
  EXPECT_EQ(describe_bytes(0), "0 bytes");
  EXPECT_EQ(describe_bytes(1023), "1023 bytes");
  EXPECT_EQ(describe_bytes(1024), "1 KiB");
  EXPECT_EQ(describe_bytes(256 * 1024), "256 KiB");
  EXPECT_EQ(describe_bytes(1025), "1025 bytes");
  EXPECT_EQ(describe_bytes(3 * 1024 * 1024 + 512 * 1024), "3584 KiB");
  EXPECT_EQ(describe_bytes((1 << 20) + 1), "1048577 bytes");
  EXPECT_EQ(describe_bytes(std::uintmax_t{4} << 30), "4 GiB");
}

}  // namespace
}  // namespace ostd

#pragma once
// Small file helpers the calibration tests share: whole-file reads and writes, and the
// shipped calibration of the paper's device.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace ostd::calibration::test {

inline std::string read(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void write(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
}

#ifdef OSTD_SOURCE_DIR
// config/calibration/paper-device.yaml of the source tree: Table 1.
inline const std::filesystem::path kPaperDevice =
    std::filesystem::path(OSTD_SOURCE_DIR) / "config/calibration/paper-device.yaml";
#endif

}  // namespace ostd::calibration::test

#pragma once
// What the config and case parsers hand back: the value, or every problem found, each
// as FILE:LINE and what was expected, so that one look at the journal fixes the file.
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace ostd::config {

struct Diagnostic {
  std::filesystem::path file;
  int line = 0;  // 1-based; 0 = about the file as a whole (unreadable, nothing in it)
  std::string message;
  // "FILE:LINE: message", or "FILE: message" when line is 0, as compilers print them.
  std::string to_string() const;
};

// value is set exactly when problems is empty: a half-checked configuration is never
// handed to the rest of the daemon.
template <class T>
struct Parsed {
  std::optional<T> value;
  std::vector<Diagnostic> problems;  // in the order of their lines in the file
  // The line of every key the file wrote, by full key ("calibration", "camera.width"),
  // so that a problem found later in what a key names (the calibration file, say) is
  // reported at the line that named it.
  std::map<std::string, int> key_lines;

  int line_of(const std::string& key) const {
    const auto it = key_lines.find(key);
    return it == key_lines.end() ? 0 : it->second;
  }
};

}  // namespace ostd::config

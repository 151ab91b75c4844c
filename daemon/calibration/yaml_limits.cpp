#include "daemon/calibration/yaml_limits.hpp"

#include <cerrno>
#include <climits>
#include <cstdlib>
#include <map>
#include <vector>

#include "daemon/common/error.hpp"

namespace ostd::calibration {
namespace {

bool is_digit(char c) {
  return c >= '0' && c <= '9';
}
bool is_alnum(char c) {
  return is_digit(c) || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z');
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  return s;
}

// What a message shows of a key or value from the file: its start, printable.
std::string shown(std::string_view s) {
  constexpr std::size_t kShown = 40;
  std::string out;
  for (const char c : s.substr(0, kShown)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return s.size() > kShown ? out + "..." : out;
}

class Scanner {
 public:
  Scanner(const std::string& where, std::string_view text) : where_(where), text_(text) {}

  void run() {
    std::size_t start = 0;
    while (start <= text_.size()) {
      std::size_t end = text_.find('\n', start);
      if (end == std::string_view::npos) end = text_.size();
      std::string_view line = text_.substr(start, end - start);
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      ++line_;
      scan_line(line);
      start = end + 1;
    }
  }

 private:
  // A mapping or a sequence that is open at the current line: a block one at the column
  // of its keys or dashes, or a flow one ([...] or {...}), which may span lines.
  struct Collection {
    int indent = -1;
    bool is_map = false;
    bool expect_key = false;          // flow mappings: the next token is a key
    std::map<std::string, int> keys;  // mappings: each key and the line it is on
  };

  [[noreturn]] void fail(const std::string& what) const {
    throw Error(where_ + ":" + std::to_string(line_) + ": " + what);
  }

  void push(std::vector<Collection>& stack, int indent, bool is_map) {
    if (static_cast<int>(blocks_.size() + flows_.size()) >= kMaxYamlDepth) {
      fail("nested more than " + std::to_string(kMaxYamlDepth) +
           " levels deep (a calibration is four); refused before parsing");
    }
    stack.push_back({indent, is_map, is_map, {}});
  }

  void add_key(Collection& map, std::string_view key) {
    const std::string k(trim(key));
    // OpenCV's parser builds a string of negative length from some of these (a
    // std::length_error, not its own exception); none names anything.
    if (k.empty()) fail("a key with no name before its ':'");
    const auto [it, inserted] = map.keys.emplace(k, line_);
    if (!inserted) {
      fail(shown(k) + ": written twice in one mapping (also on line " + std::to_string(it->second) +
           "); which one is meant cannot be told, so neither is taken");
    }
    last_key_ = k;
  }

  // OpenCV's test for a number (persistence_yml.cpp, parseValue).
  static bool number_like(std::string_view s) {
    if (s.empty()) return false;
    const char c = s[0], d = s.size() > 1 ? s[1] : '\0';
    return is_digit(c) || ((c == '-' || c == '+') && (is_digit(d) || d == '.')) ||
           (c == '.' && is_alnum(d));
  }

  // A scalar value: an integer must fit the int OpenCV stores it in, and be decimal.
  void scalar(std::string_view token) {
    token = trim(token);
    if (!number_like(token)) return;
    std::size_t i = (token[0] == '-' || token[0] == '+') ? 1 : 0;
    const std::size_t digits_start = i;
    while (i < token.size() && is_digit(token[i])) ++i;
    if (i < token.size() && (token[i] == '.' || token[i] == 'e' || token[i] == 'E')) return;
    const std::string_view key = last_key_.empty() ? "value" : std::string_view(last_key_);
    if (i - digits_start > 1 && token[digits_start] == '0') {
      fail(shown(key) + ": integer " + shown(token) +
           " has a leading zero, which OpenCV reads as octal; write it without");
    }
    const std::string text(token);
    errno = 0;
    char* end = nullptr;
    const long long v = std::strtoll(text.c_str(), &end, 0);
    if (errno == ERANGE || v < INT_MIN || v > INT_MAX) {
      fail(shown(key) + ": integer " + shown(token) + " is out of range (" +
           std::to_string(INT_MIN) + " to " + std::to_string(INT_MAX) + ")");
    }
  }

  // A tag at `pos`; returns the position after it and its spaces.
  std::size_t tag(std::string_view line, std::size_t pos) {
    std::size_t end = line.find(' ', pos);
    if (end == std::string_view::npos) end = line.size();
    const std::string_view name = line.substr(pos, end - pos);
    static constexpr std::string_view kAllowed[] = {"!!opencv-matrix", "!!int", "!!float",
                                                    "!!str",           "!!seq", "!!map"};
    bool ok = false;
    for (const std::string_view a : kAllowed) ok = ok || name == a;
    if (!ok) {
      fail("tag " + shown(name) + " is not one a calibration uses (matrices are !!opencv-matrix)");
    }
    return skip_spaces(line, end);
  }

  static std::size_t skip_spaces(std::string_view line, std::size_t pos) {
    while (pos < line.size() && line[pos] == ' ') ++pos;
    return pos;
  }

  // The end of a quoted string starting at `pos` (the position after its closing quote,
  // or the end of the line).
  static std::size_t skip_quoted(std::string_view line, std::size_t pos) {
    const char quote = line[pos++];
    while (pos < line.size()) {
      if (quote == '"' && line[pos] == '\\') {
        pos += 2;
      } else if (line[pos] == quote) {
        if (quote == '\'' && pos + 1 < line.size() && line[pos + 1] == '\'') {
          pos += 2;  // '' is a quote inside '...'
        } else {
          return pos + 1;
        }
      } else {
        ++pos;
      }
    }
    return line.size();
  }

  // Flow collections from `pos` to the end of the line or the close of the outermost one.
  void scan_flow(std::string_view line, std::size_t pos) {
    while (pos < line.size() && !flows_.empty()) {
      const char c = line[pos];
      Collection& top = flows_.back();
      if (c == ' ') {
        ++pos;
      } else if (c == '#') {
        return;  // OpenCV skips a comment wherever a token may start
      } else if (c == ']' || c == '}') {
        flows_.pop_back();
        ++pos;
      } else if (c == ',') {
        if (top.is_map) top.expect_key = true;
        ++pos;
      } else if (top.is_map && top.expect_key) {
        const std::size_t colon = line.find(':', pos);
        if (colon == std::string_view::npos) return;  // OpenCV's "Missing ':'"
        top.expect_key = false;
        add_key(top, line.substr(pos, colon - pos));
        pos = colon + 1;
      } else if (c == '[' || c == '{') {
        push(flows_, -1, c == '{');
        ++pos;
      } else if (c == '!') {
        pos = tag(line, pos);
      } else if (c == '"' || c == '\'') {
        pos = skip_quoted(line, pos);
      } else {
        std::size_t end = line.find_first_of(",]}", pos);
        if (end == std::string_view::npos) end = line.size();
        scalar(line.substr(pos, end - pos));
        pos = end;
      }
    }
  }

  // A line outside any flow collection, from its first character: dashes of sequences,
  // keys of mappings and a value, several of them on one line as OpenCV allows
  // ("a: b: c", "- - x").
  void scan_block(std::string_view line, std::size_t pos) {
    while (pos < line.size() && line[pos] != '#') {
      const char c = line[pos];
      const int column = static_cast<int>(pos);
      Collection* top = blocks_.empty() ? nullptr : &blocks_.back();
      if (c == '-' && (pos + 1 == line.size() || line[pos + 1] == ' ')) {
        if (top == nullptr || top->indent != column || top->is_map) push(blocks_, column, false);
        pos = skip_spaces(line, pos + 1);
        continue;
      }
      if (top != nullptr && top->indent == column && top->is_map) {  // a key of this mapping
        const std::size_t colon = line.find(':', pos);
        if (colon == std::string_view::npos) return;  // OpenCV's "Missing ':'"
        add_key(*top, line.substr(pos, colon - pos));
        pos = skip_spaces(line, colon + 1);
        continue;
      }
      // A value: a tag, a flow collection, a quoted string, a number, or plain text,
      // which OpenCV takes as the first key of a new mapping when it holds a ':'.
      if (c == '!') {
        pos = tag(line, pos);
        continue;
      }
      if (c == '[' || c == '{') {
        push(flows_, -1, c == '{');
        scan_flow(line, pos + 1);
        return;
      }
      if (c == '"' || c == '\'') return;
      if (number_like(line.substr(pos))) {
        std::size_t end = line.find_first_of(" #", pos);
        if (end == std::string_view::npos) end = line.size();
        scalar(line.substr(pos, end - pos));
        return;
      }
      const std::size_t colon = line.find(':', pos);
      if (colon == std::string_view::npos) return;  // a string
      push(blocks_, column, true);
      add_key(blocks_.back(), line.substr(pos, colon - pos));
      pos = skip_spaces(line, colon + 1);
    }
  }

  void scan_line(std::string_view line) {
    if (!flows_.empty()) {
      scan_flow(line, 0);
      return;
    }
    const std::size_t pos = skip_spaces(line, 0);
    if (pos == line.size() || line[pos] == '#') return;
    if (pos == 0 && line[0] == '%') return;  // a directive: %YAML:1.0
    if (pos == 0 && (line.substr(0, 3) == "---" || line.substr(0, 3) == "...")) {
      // A document starts or ends. OpenCV reads on after "---" on the same line, so
      // "---a: 1" would put the top level at column 3 (see below; found by make fuzz).
      const std::size_t rest = skip_spaces(line, 3);
      if (rest < line.size() && line[rest] != '#') {
        fail("text after " + std::string(line.substr(0, 3)) +
             " on its line; a document's content starts on the next line");
      }
      blocks_.clear();
      last_key_.clear();
      return;
    }
    // OpenCV takes the first line's indent as the top level's and silently ignores a
    // later line indented less (a key dropped without a word), or loops for ever on one
    // (found by make fuzz); files OpenCV and ROS write start their top level at column 0.
    if (blocks_.empty() && pos > 0) {
      fail("the top level is indented by " + std::to_string(pos) +
           " spaces; it must start at the beginning of the line");
    }
    while (!blocks_.empty() && blocks_.back().indent > static_cast<int>(pos)) blocks_.pop_back();
    scan_block(line, pos);
  }

  const std::string& where_;
  std::string_view text_;
  int line_ = 0;
  std::vector<Collection> blocks_, flows_;
  std::string last_key_;
};

}  // namespace

void check_yaml_limits(const std::string& where, std::string_view text) {
  Scanner(where, text).run();
}

}  // namespace ostd::calibration

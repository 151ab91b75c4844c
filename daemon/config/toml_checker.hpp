#pragma once
// The generic part of the config and case parsers: typed readers of toml++ nodes that
// say what was expected and what was found, bounds on numbers, the collection of
// unknown keys with suggestions, and the driver that reads a file with its limits,
// parses it and checks it. Internal to daemon/config: nothing outside sees TOML.
#include <algorithm>
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <toml++/toml.h>

#include "daemon/common/bounded_file.hpp"
#include "daemon/config/diagnostic.hpp"

namespace ostd::config::toml_check {

// ---- text ------------------------------------------------------------------------------

// Optimal string alignment distance, case-insensitive: a swapped pair of letters counts
// as one edit, because "widht" is the typo people make.
std::size_t edit_distance(std::string_view a, std::string_view b);

// The candidate a typo most likely meant, if any is close enough to be a typo rather
// than a different word.
template <class Range>
std::optional<std::string> closest(std::string_view got, const Range& candidates) {
  const std::size_t limit = got.size() <= 3 ? 1 : got.size() <= 8 ? 2 : 3;
  std::optional<std::string> best;
  std::size_t best_distance = limit + 1;
  for (const auto& candidate : candidates) {
    const std::size_t distance = edit_distance(got, candidate);
    if (distance < best_distance) {
      best_distance = distance;
      best = std::string(candidate);
    }
  }
  return best;
}

template <class Range>
std::string join(const Range& items, std::string_view separator = ", ") {
  std::string out;
  for (const auto& item : items) {
    if (!out.empty()) out += separator;
    out += item;
  }
  return out;
}

// Shortest text that reads back as the same double: 16, 0.5, 1000.
std::string shortest(double value);
// A string in double quotes with quotes, backslashes and control characters escaped.
std::string in_quotes(std::string_view s);
// A value as it is written in TOML, so that the quotes of a string or the decimal point
// of a float show which type was found; long values are cut short.
std::string render(const toml::node& node);

int line_of(const toml::source_region& source);
int line_of(const toml::node& node);

// ---- bounds of a number, and their wording in messages ---------------------------------

struct Bounds {
  std::optional<double> lo, hi;
  bool lo_open = false, hi_open = false;

  bool contains(double v) const;  // never for nan or ±inf
  std::string describe() const;   // " from 16 to 8192", " greater than 0", ...
};

Bounds any();  // any finite number
Bounds from_to(double lo, double hi);
Bounds at_least(double lo);
Bounds above(double lo);
Bounds above_to(double lo, double hi);
Bounds between(double lo, double hi);

// ---- the checker -----------------------------------------------------------------------

// Typed readers that report what was expected and found, and the collection of unknown
// keys, which are reported at the end so that a suggestion can point into any table (a
// key written under the wrong header is as common as a misspelt one).
class Checker {
 public:
  explicit Checker(std::filesystem::path file) : file_(std::move(file)) {}

  const std::filesystem::path& file() const { return file_; }

  void report(int line, std::string_view key, std::string message);
  void expected(const toml::node& node, std::string_view key, std::string_view what,
                std::string_view hint = {});

  // An integer, range-checked on the 64-bit value TOML holds, so nothing wraps. Keys
  // without an upper bound still stop at the range of int, which is what a struct holds.
  std::optional<int64_t> integer(const toml::node& node, std::string_view key, Bounds bounds,
                                 std::string_view note = {});
  // A finite number; an integer is accepted, as TOML writes 30 and 30.0 differently but
  // a person means the same.
  std::optional<double> number(const toml::node& node, std::string_view key, Bounds bounds,
                               std::string_view note = {});
  std::optional<bool> boolean(const toml::node& node, std::string_view key);
  std::optional<std::string> string(const toml::node& node, std::string_view key,
                                    std::string_view what = "a string");
  std::optional<std::string> non_empty_string(const toml::node& node, std::string_view key,
                                              std::string_view what);

  template <std::size_t N>
  std::optional<std::string> one_of(const toml::node& node, std::string_view key,
                                    const std::array<std::string_view, N>& allowed) {
    const std::string what = "one of " + join(allowed);
    auto s = string(node, key, what);
    if (!s) return std::nullopt;
    if (std::find(allowed.begin(), allowed.end(), *s) != allowed.end()) return s;
    expected(node, key, what, did_you_mean(*s, allowed));
    return std::nullopt;
  }

  // Exactly N numbers, each within its bounds; `names` says what each one is.
  template <std::size_t N>
  std::optional<std::array<double, N>> numbers(const toml::node& node, std::string_view key,
                                               const std::array<Bounds, N>& bounds,
                                               const std::array<std::string_view, N>& names) {
    const toml::array* array = node.as_array();
    if (array == nullptr || array->size() != N) {
      expected(node, key, "an array of " + std::to_string(N) + " numbers [" + join(names) + "]");
      return std::nullopt;
    }
    std::array<double, N> out{};
    bool ok = true;
    for (std::size_t i = 0; i < N; ++i) {
      const auto v = number((*array)[i], element(key, i), bounds[i], names[i]);
      if (v) out[i] = *v;
      ok = ok && v.has_value();
    }
    return ok ? std::optional(out) : std::nullopt;
  }

  // Bookkeeping of TableReader.
  void known(std::string prefix, std::string leaf);
  void unknown(int line, std::string prefix, std::string leaf, bool is_table);
  void present(std::string full_key, int line) { key_lines_.emplace(std::move(full_key), line); }

  // Every key asked for, tables included, as full keys in the order they were asked.
  std::vector<std::string> known_keys() const;
  // All problems, unknown keys included, in the order of their lines in the file.
  std::vector<Diagnostic> finish();
  std::map<std::string, int> take_key_lines() { return std::move(key_lines_); }

  static std::string element(std::string_view key, std::size_t i);

  template <class Range>
  static std::string did_you_mean(std::string_view got, const Range& candidates) {
    const auto best = closest(got, candidates);
    return best ? "did you mean " + in_quotes(*best) + "?" : "";
  }

 private:
  struct Key {
    std::string prefix, leaf;
    std::string full() const { return prefix.empty() ? leaf : prefix + "." + leaf; }
  };
  struct Unknown {
    int line;
    std::string prefix, leaf;
    bool is_table;
  };

  static std::string type_hint(const toml::node& node, bool want_integer);
  void report_unknown(const Unknown& u);

  std::filesystem::path file_;
  std::vector<Diagnostic> problems_;
  std::vector<Key> known_;
  std::vector<Unknown> unknown_;
  std::map<std::string, int> key_lines_;
};

// Reads the keys of one table. Every key asked for is a known key; whatever else the
// table holds is reported as unknown by finish().
class TableReader {
 public:
  TableReader(Checker& checker, const toml::table& table, std::string prefix)
      : checker_(checker), table_(table), prefix_(std::move(prefix)) {}

  std::string key(std::string_view leaf) const {
    return prefix_.empty() ? std::string(leaf) : prefix_ + "." + std::string(leaf);
  }

  bool has(std::string_view leaf) const { return table_.contains(leaf); }

  // Calls read(node, full_key) if the key is present.
  template <class Read>
  void field(std::string_view leaf, Read&& read) {
    checker_.known(prefix_, std::string(leaf));
    names_.emplace_back(leaf);
    if (const toml::node* node = table_.get(leaf)) {
      checker_.present(key(leaf), line_of(*node));
      read(*node, key(leaf));
    }
  }

  // A sub-table; an empty one when absent, so that its keys are still known (for the
  // suggestions) and its defaults apply.
  const toml::table& table(std::string_view leaf);

  void finish();

 private:
  Checker& checker_;
  const toml::table& table_;
  std::string prefix_;
  std::vector<std::string> names_;
};

template <class T, class U>
void set(T& out, const std::optional<U>& value) {
  if (value) out = static_cast<T>(*value);
}

// `path` as written in the file at `base_file`: relative paths are relative to its folder.
std::filesystem::path resolve(const std::filesystem::path& base_file,
                              const std::filesystem::path& path);

// ---- the driver: read, parse, check ----------------------------------------------------

// Parses `text` as TOML and hands the root table to read(checker, root), which returns
// the value; the value is kept only if no problem was found.
// toml++ builds one table per part of a dotted key or header and frees them by
// recursion: `a.a.a...` with a few hundred thousand parts, well under any size cap,
// overflows the stack. No key of ostd's has more than two parts, so 32 is generous.
inline constexpr int kMaxKeyParts = 32;
// The first line holding a key (a header's, a dotted key's, or one inside an inline
// table) of more than kMaxKeyParts parts, or 0.
int line_of_overlong_key(std::string_view text);

template <class T, class Read>
Parsed<T> parse_text(std::string_view text, const std::filesystem::path& file, Read&& read) {
  Checker checker(file);
  Parsed<T> parsed;
  if (const int line = line_of_overlong_key(text); line > 0) {
    checker.report(line, "",
                   "a key of more than " + std::to_string(kMaxKeyParts) +
                       " dotted parts (no key here has more than two); refused before parsing");
    parsed.problems = checker.finish();
    return parsed;
  }
  try {
    const toml::table root = toml::parse(text, file.string());
    T value = read(checker, root);
    parsed.problems = checker.finish();
    parsed.key_lines = checker.take_key_lines();
    if (parsed.problems.empty()) parsed.value = std::move(value);
  } catch (const toml::parse_error& e) {
    // toml++ stops at the first syntax error, so this is the only problem reported.
    checker.report(line_of(e.source()), "", "TOML syntax error: " + std::string(e.description()));
    parsed.problems = checker.finish();
  }
  return parsed;
}

// Reads `file` (a regular file of at most max_bytes: see daemon/common/bounded_file.hpp),
// then parse_text. `what` names the kind of file in the message when it cannot be read.
template <class T, class Read>
Parsed<T> parse_file(const std::filesystem::path& file, std::string_view what,
                     std::uintmax_t max_bytes, Read&& read) {
  std::string problem;
  const std::optional<std::string> text = try_read_bounded_file(file, what, max_bytes, problem);
  if (!text) {
    Parsed<T> parsed;
    parsed.problems.push_back({file, 0, problem});
    return parsed;
  }
  return parse_text<T>(*text, file, std::forward<Read>(read));
}

}  // namespace ostd::config::toml_check

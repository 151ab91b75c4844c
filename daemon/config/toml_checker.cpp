#include "daemon/config/toml_checker.hpp"

#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdio>
#include <system_error>

#include "daemon/common/bounded_file.hpp"

namespace ostd::config {

std::string Diagnostic::to_string() const {
  std::string out = file.string();
  if (line > 0) out += ":" + std::to_string(line);
  out += ": ";
  out += message;
  return out;
}

namespace toml_check {
namespace fs = std::filesystem;

namespace {

char lower(char c) {
  return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
}

std::string parenthesised(std::string_view note) {
  return note.empty() ? "" : " (" + std::string(note) + ")";
}

}  // namespace

// A small lexer: it knows strings (so that dots and brackets inside them do not count)
// and whether a position is a key or a value (after `=`; an array's elements), which is
// all that is needed to count the dots of keys only, so that `x = [1.5, 2.5]` is not
// mistaken for one.
int line_of_overlong_key(std::string_view text) {
  enum class Where { kKey, kValue };
  std::vector<char> brackets;  // '[' or '{' of the open arrays and inline tables
  int line = 1;
  std::size_t i = 0;
  const auto at = [&](std::string_view s) { return text.substr(i, s.size()) == s; };
  while (i < text.size()) {
    // The start of a line outside any open value: a key, or a header's key.
    Where where =
        brackets.empty() ? Where::kKey : (brackets.back() == '[' ? Where::kValue : Where::kKey);
    int parts = 1;
    bool in_header = false;
    while (i < text.size() && text[i] != '\n') {
      const char c = text[i];
      if (at("\"\"\"") || at("'''")) {  // a multi-line string: skip to its end
        const std::string_view close = text.substr(i, 3);
        const std::size_t end = text.find(close, i + 3);
        const std::size_t stop = end == std::string_view::npos ? text.size() : end + 3;
        for (std::size_t k = i; k < stop; ++k) line += text[k] == '\n' ? 1 : 0;
        i = stop;
        continue;
      }
      if (c == '"' || c == '\'') {  // a one-line string, with escapes in "..." only
        ++i;
        while (i < text.size() && text[i] != c && text[i] != '\n')
          i += (c == '"' && text[i] == '\\') ? 2 : 1;
        if (i < text.size() && text[i] == c) ++i;
        continue;
      }
      if (c == '#') {
        while (i < text.size() && text[i] != '\n') ++i;
        break;
      }
      if (where == Where::kKey) {
        if (c == '.') {
          if (++parts > kMaxKeyParts) return line;
        } else if (c == '=') {
          where = Where::kValue;
          parts = 1;
        } else if (c == '[' && brackets.empty() && !in_header) {
          in_header = true;  // [table] or [[array of tables]]
        } else if (c == ']' && in_header) {
          in_header = false;
          parts = 1;
        } else if (c == '}' && !brackets.empty()) {
          brackets.pop_back();
          where = Where::kValue;
        }
      } else if (c == '[' || c == '{') {
        brackets.push_back(c);
        where = c == '{' ? Where::kKey : Where::kValue;
        parts = 1;
      } else if ((c == ']' || c == '}') && !brackets.empty()) {
        brackets.pop_back();
      } else if (c == ',' && !brackets.empty() && brackets.back() == '{') {
        where = Where::kKey;
        parts = 1;
      }
      ++i;
    }
    if (i < text.size()) {
      ++i;
      ++line;
    }
  }
  return 0;
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<std::size_t>> d(n + 1, std::vector<std::size_t>(m + 1));
  for (std::size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    for (std::size_t j = 1; j <= m; ++j) {
      const std::size_t cost = lower(a[i - 1]) == lower(b[j - 1]) ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && lower(a[i - 1]) == lower(b[j - 2]) &&
          lower(a[i - 2]) == lower(b[j - 1])) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[n][m];
}

std::string shortest(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

std::string in_quotes(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char escape[8];
      std::snprintf(escape, sizeof escape, "\\u%04x", static_cast<unsigned>(c));
      out += escape;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string render(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: {
      // A pushed file can hold a string of any length; a message shows its start.
      constexpr std::size_t kShown = 80;
      const std::string& s = node.as_string()->get();
      if (s.size() <= kShown) return in_quotes(s);
      return in_quotes(std::string_view(s).substr(0, kShown)) + "... (" + std::to_string(s.size()) +
             " characters)";
    }
    case toml::node_type::integer:
      return std::to_string(node.as_integer()->get());
    case toml::node_type::floating_point: {
      const double v = node.as_floating_point()->get();
      if (std::isnan(v)) return "nan";
      if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
      std::string s = shortest(v);
      if (s.find_first_of(".e") == std::string::npos) s += ".0";
      return s;
    }
    case toml::node_type::boolean:
      return node.as_boolean()->get() ? "true" : "false";
    case toml::node_type::array: {
      const toml::array& array = *node.as_array();
      std::string s = "[";
      for (std::size_t i = 0; i < array.size(); ++i) {
        if (i > 0) s += ", ";
        if (s.size() > 60) {
          s += "...";
          break;
        }
        s += render(array[i]);
      }
      return s + "]";
    }
    case toml::node_type::table:
      return "a table";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    case toml::node_type::none:
      break;
  }
  return "nothing";
}

int line_of(const toml::source_region& source) {
  return static_cast<int>(source.begin.line);
}
int line_of(const toml::node& node) {
  return line_of(node.source());
}

// ---- bounds ----------------------------------------------------------------------------

bool Bounds::contains(double v) const {
  if (!std::isfinite(v)) return false;
  if (lo && (lo_open ? v <= *lo : v < *lo)) return false;
  if (hi && (hi_open ? v >= *hi : v > *hi)) return false;
  return true;
}

std::string Bounds::describe() const {
  if (lo && hi && !lo_open && !hi_open) return " from " + shortest(*lo) + " to " + shortest(*hi);
  std::vector<std::string> parts;
  if (lo) parts.push_back((lo_open ? "greater than " : "of at least ") + shortest(*lo));
  if (hi) parts.push_back((hi_open ? "less than " : "at most ") + shortest(*hi));
  return parts.empty() ? "" : " " + join(parts, " and ");
}

Bounds any() {
  return {};
}
Bounds from_to(double lo, double hi) {
  return {lo, hi, false, false};
}
Bounds at_least(double lo) {
  return {lo, std::nullopt, false, false};
}
Bounds above(double lo) {
  return {lo, std::nullopt, true, false};
}
Bounds above_to(double lo, double hi) {
  return {lo, hi, true, false};
}
Bounds between(double lo, double hi) {
  return {lo, hi, true, true};
}

// ---- the checker -----------------------------------------------------------------------

void Checker::report(int line, std::string_view key, std::string message) {
  if (!key.empty()) message = std::string(key) + ": " + message;
  problems_.push_back({file_, line, std::move(message)});
}

void Checker::expected(const toml::node& node, std::string_view key, std::string_view what,
                       std::string_view hint) {
  std::string message = "expected " + std::string(what) + ", got " + render(node);
  if (!hint.empty()) message += " (" + std::string(hint) + ")";
  report(line_of(node), key, std::move(message));
}

std::optional<int64_t> Checker::integer(const toml::node& node, std::string_view key, Bounds bounds,
                                        std::string_view note) {
  const std::string what = "an integer" + bounds.describe() + parenthesised(note);
  const auto* value = node.as_integer();
  if (value == nullptr) {
    expected(node, key, what, type_hint(node, /*want_integer=*/true));
    return std::nullopt;
  }
  const int64_t v = value->get();
  if (!bounds.contains(static_cast<double>(v))) {
    expected(node, key, what);
    return std::nullopt;
  }
  const int64_t lo = bounds.lo ? INT64_MIN : INT_MIN, hi = bounds.hi ? INT64_MAX : INT_MAX;
  if (v < lo || v > hi) {
    expected(node, key, what, "too large for this key");
    return std::nullopt;
  }
  return v;
}

std::optional<double> Checker::number(const toml::node& node, std::string_view key, Bounds bounds,
                                      std::string_view note) {
  std::string what = "a number" + bounds.describe() + parenthesised(note);
  double v = 0;
  if (const auto* i = node.as_integer()) {
    v = static_cast<double>(i->get());
  } else if (const auto* f = node.as_floating_point()) {
    v = f->get();
    if (!std::isfinite(v)) what = "a finite number" + bounds.describe() + parenthesised(note);
  } else {
    expected(node, key, what, type_hint(node, /*want_integer=*/false));
    return std::nullopt;
  }
  if (!bounds.contains(v)) {
    expected(node, key, what);
    return std::nullopt;
  }
  return v;
}

std::optional<bool> Checker::boolean(const toml::node& node, std::string_view key) {
  if (const auto* b = node.as_boolean()) return b->get();
  expected(node, key, "true or false", type_hint(node, false));
  return std::nullopt;
}

std::optional<std::string> Checker::string(const toml::node& node, std::string_view key,
                                           std::string_view what) {
  if (const auto* s = node.as_string()) return s->get();
  expected(node, key, what);
  return std::nullopt;
}

std::optional<std::string> Checker::non_empty_string(const toml::node& node, std::string_view key,
                                                     std::string_view what) {
  auto s = string(node, key, what);
  if (s && s->empty()) {
    expected(node, key, what);
    return std::nullopt;
  }
  return s;
}

void Checker::known(std::string prefix, std::string leaf) {
  known_.push_back({std::move(prefix), std::move(leaf)});
}

void Checker::unknown(int line, std::string prefix, std::string leaf, bool is_table) {
  unknown_.push_back({line, std::move(prefix), std::move(leaf), is_table});
}

std::vector<std::string> Checker::known_keys() const {
  std::vector<std::string> keys;
  keys.reserve(known_.size());
  for (const Key& k : known_) keys.push_back(k.full());
  return keys;
}

std::vector<Diagnostic> Checker::finish() {
  for (const Unknown& u : unknown_) report_unknown(u);
  unknown_.clear();
  std::stable_sort(problems_.begin(), problems_.end(),
                   [](const Diagnostic& a, const Diagnostic& b) { return a.line < b.line; });
  return std::move(problems_);
}

std::string Checker::element(std::string_view key, std::size_t i) {
  return std::string(key) + "[" + std::to_string(i) + "]";
}

// Names the likely slip when a value has the right content but the wrong TOML type.
std::string Checker::type_hint(const toml::node& node, bool want_integer) {
  if (const auto* s = node.as_string()) {
    const std::string& text = s->get();
    double parsed = 0;
    const auto result = std::from_chars(text.data(), text.data() + text.size(), parsed);
    if (!text.empty() && result.ec == std::errc() && result.ptr == text.data() + text.size())
      return "a string; write the number without quotes";
    if (text == "true" || text == "false") return "a string; write true or false without quotes";
    return "";
  }
  if (const auto* f = node.as_floating_point(); f != nullptr && want_integer) {
    const double v = f->get();
    if (std::isfinite(v) && v == std::floor(v)) return "a float; write it without a decimal point";
    return "a float";
  }
  return "";
}

void Checker::report_unknown(const Unknown& u) {
  const Key key{u.prefix, u.leaf};
  std::string message = u.is_table ? "unknown table" : "unknown key";
  std::optional<std::string> suggestion;
  // The same name in another table: a key written under the wrong header.
  for (const Key& k : known_) {
    if (k.leaf == u.leaf && k.prefix != u.prefix) {
      suggestion = k.full();
      break;
    }
  }
  std::vector<std::string> siblings;
  for (const Key& k : known_)
    if (k.prefix == u.prefix) siblings.push_back(k.leaf);
  // An unknown key of a pushed file can be of any length; the suggestion's edit distance
  // costs its length times each candidate's, so only a key of a plausible length gets one.
  constexpr std::size_t kLongestTypo = 64;
  if (!suggestion && u.leaf.size() <= kLongestTypo) {
    if (auto leaf = closest(u.leaf, siblings)) suggestion = Key{u.prefix, *leaf}.full();
  }
  if (suggestion) {
    message += "; did you mean " + *suggestion + "?";
  } else if (!siblings.empty()) {
    message += "; allowed " + std::string(u.prefix.empty() ? "at the top level" : "here") + ": " +
               join(siblings);
  }
  std::string shown = key.full();
  if (shown.size() > kLongestTypo) {
    shown.resize(kLongestTypo);
    shown += "...";
  }
  report(u.line, shown, std::move(message));
}

const toml::table& TableReader::table(std::string_view leaf) {
  static const toml::table empty;
  const toml::table* found = &empty;
  field(leaf, [&](const toml::node& node, const std::string& full) {
    if (const toml::table* t = node.as_table()) {
      found = t;
    } else {
      checker_.expected(node, full, "a table [" + full + "]");
    }
  });
  return *found;
}

void TableReader::finish() {
  for (auto&& [k, node] : table_) {
    if (std::find(names_.begin(), names_.end(), k.str()) != names_.end()) continue;
    checker_.unknown(line_of(k.source()), prefix_, std::string(k.str()),
                     node.is_table() || node.is_array_of_tables());
  }
}

fs::path resolve(const fs::path& base_file, const fs::path& path) {
  return path.is_absolute() ? path : base_file.parent_path() / path;
}

}  // namespace toml_check
}  // namespace ostd::config

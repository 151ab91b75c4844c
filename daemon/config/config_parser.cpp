#include "daemon/config/config_parser.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <numbers>
#include <span>
#include <system_error>
#include <utility>

#include <toml++/toml.h>

namespace ostd::config {
namespace fs = std::filesystem;

std::string Diagnostic::to_string() const {
  std::string out = file.string();
  if (line > 0) out += ":" + std::to_string(line);
  out += ": ";
  out += message;
  return out;
}

namespace {

// ---------------------------------------------------------------------------------------
// Tables of allowed values. Each is the single place to extend when a back-end arrives.

constexpr std::string_view kSources = "sim:, v4l2:/dev/videoN, images:DIR or video:FILE";
constexpr auto kPixelFormats =
    std::to_array<std::string_view>({"YUYV", "UYVY", "GREY", "NV12", "YU12", "MJPEG"});
constexpr auto kDisplayBackends = std::to_array<std::string_view>({"offscreen", "drm"});
constexpr auto kSimPaths = std::to_array<std::string_view>({"xy-table", "static"});

// OpenCV's predefined ArUco dictionaries and how many markers each holds, copied here so
// that the configuration can be checked without linking OpenCV (test_config checks this
// table against OpenCV itself).
struct DictionaryInfo {
  std::string_view name;
  int size;
};
constexpr std::array<DictionaryInfo, 21> kDictionaries = {{
    {"DICT_4X4_50", 50},        {"DICT_4X4_100", 100},         {"DICT_4X4_250", 250},
    {"DICT_4X4_1000", 1000},    {"DICT_5X5_50", 50},           {"DICT_5X5_100", 100},
    {"DICT_5X5_250", 250},      {"DICT_5X5_1000", 1000},       {"DICT_6X6_50", 50},
    {"DICT_6X6_100", 100},      {"DICT_6X6_250", 250},         {"DICT_6X6_1000", 1000},
    {"DICT_7X7_50", 50},        {"DICT_7X7_100", 100},         {"DICT_7X7_250", 250},
    {"DICT_7X7_1000", 1000},    {"DICT_ARUCO_ORIGINAL", 1024}, {"DICT_APRILTAG_16h5", 30},
    {"DICT_APRILTAG_25h9", 35}, {"DICT_APRILTAG_36h10", 2320}, {"DICT_APRILTAG_36h11", 587},
}};
constexpr std::string_view kDictionaryForms =
    "an OpenCV dictionary name: DICT_{4X4,5X5,6X6,7X7}_{50,100,250,1000}, "
    "DICT_ARUCO_ORIGINAL or DICT_APRILTAG_{16h5,25h9,36h10,36h11}";

// ---------------------------------------------------------------------------------------
// Text helpers.

char lower(char c) {
  return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
}

// Optimal string alignment distance, case-insensitive: a swapped pair of letters counts
// as one edit, because "widht" is the typo people make.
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

// A value as it is written in TOML, so that the quotes of a string or the decimal point
// of a float show which type was found.
std::string render(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string:
      return in_quotes(node.as_string()->get());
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

// ---------------------------------------------------------------------------------------
// Bounds of a number, and their wording in messages.

struct Bounds {
  std::optional<double> lo, hi;
  bool lo_open = false, hi_open = false;

  bool contains(double v) const {
    if (!std::isfinite(v)) return false;
    if (lo && (lo_open ? v <= *lo : v < *lo)) return false;
    if (hi && (hi_open ? v >= *hi : v > *hi)) return false;
    return true;
  }
  std::string describe() const {
    if (lo && hi && !lo_open && !hi_open) return " from " + shortest(*lo) + " to " + shortest(*hi);
    std::vector<std::string> parts;
    if (lo) parts.push_back((lo_open ? "greater than " : "of at least ") + shortest(*lo));
    if (hi) parts.push_back((hi_open ? "less than " : "at most ") + shortest(*hi));
    return parts.empty() ? "" : " " + join(parts, " and ");
  }
};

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

// ---------------------------------------------------------------------------------------
// The checker: typed readers that report what was expected and found, and the collection
// of unknown keys, which are reported at the end so that a suggestion can point into any
// table (a key written under the wrong header is as common as a misspelt one).

class Checker {
 public:
  explicit Checker(fs::path file) : file_(std::move(file)) {}

  const fs::path& file() const { return file_; }

  void report(int line, std::string_view key, std::string message) {
    if (!key.empty()) message = std::string(key) + ": " + message;
    problems_.push_back({file_, line, std::move(message)});
  }

  void expected(const toml::node& node, std::string_view key, std::string_view what,
                std::string_view hint = {}) {
    std::string message = "expected " + std::string(what) + ", got " + render(node);
    if (!hint.empty()) message += " (" + std::string(hint) + ")";
    report(line_of(node), key, std::move(message));
  }

  // An integer. Keys without an upper bound still stop at the range of int, which is what
  // the struct holds.
  std::optional<int64_t> integer(const toml::node& node, std::string_view key, Bounds bounds,
                                 std::string_view note = {}) {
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

  // A number; an integer is accepted, as TOML writes 30 and 30.0 differently but a person
  // means the same.
  std::optional<double> number(const toml::node& node, std::string_view key, Bounds bounds,
                               std::string_view note = {}) {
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

  std::optional<bool> boolean(const toml::node& node, std::string_view key) {
    if (const auto* b = node.as_boolean()) return b->get();
    expected(node, key, "true or false", type_hint(node, false));
    return std::nullopt;
  }

  std::optional<std::string> string(const toml::node& node, std::string_view key,
                                    std::string_view what = "a string") {
    if (const auto* s = node.as_string()) return s->get();
    expected(node, key, what);
    return std::nullopt;
  }

  std::optional<std::string> non_empty_string(const toml::node& node, std::string_view key,
                                              std::string_view what) {
    auto s = string(node, key, what);
    if (s && s->empty()) {
      expected(node, key, what);
      return std::nullopt;
    }
    return s;
  }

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

  void known(std::string prefix, std::string leaf) {
    known_.push_back({std::move(prefix), std::move(leaf)});
  }
  void unknown(int line, std::string prefix, std::string leaf, bool is_table) {
    unknown_.push_back({line, std::move(prefix), std::move(leaf), is_table});
  }

  // All problems, in the order of their lines in the file.
  std::vector<std::string> known_keys() const {
    std::vector<std::string> keys;
    for (const Key& k : known_) keys.push_back(k.full());
    return keys;
  }

  std::vector<Diagnostic> finish() {
    for (const Unknown& u : unknown_) report_unknown(u);
    unknown_.clear();
    std::stable_sort(problems_.begin(), problems_.end(),
                     [](const Diagnostic& a, const Diagnostic& b) { return a.line < b.line; });
    return std::move(problems_);
  }

  static std::string element(std::string_view key, std::size_t i) {
    return std::string(key) + "[" + std::to_string(i) + "]";
  }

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

  static std::string parenthesised(std::string_view note) {
    return note.empty() ? "" : " (" + std::string(note) + ")";
  }

  // Names the likely slip when a value has the right content but the wrong TOML type.
  static std::string type_hint(const toml::node& node, bool want_integer) {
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
      if (std::isfinite(v) && v == std::floor(v))
        return "a float; write it without a decimal point";
      return "a float";
    }
    return "";
  }

  void report_unknown(const Unknown& u) {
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
    if (!suggestion) {
      if (auto leaf = closest(u.leaf, siblings)) suggestion = Key{u.prefix, *leaf}.full();
    }
    if (suggestion) {
      message += "; did you mean " + *suggestion + "?";
    } else if (!siblings.empty()) {
      message += "; allowed " + std::string(u.prefix.empty() ? "at the top level" : "here") + ": " +
                 join(siblings);
    }
    report(u.line, key.full(), std::move(message));
  }

  fs::path file_;
  std::vector<Diagnostic> problems_;
  std::vector<Key> known_;
  std::vector<Unknown> unknown_;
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
    if (const toml::node* node = table_.get(leaf)) read(*node, key(leaf));
  }

  // A sub-table; an empty one when absent, so that its keys are still known (for the
  // suggestions) and its defaults apply.
  const toml::table& table(std::string_view leaf) {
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

  void finish() {
    for (auto&& [k, node] : table_) {
      if (std::find(names_.begin(), names_.end(), k.str()) != names_.end()) continue;
      checker_.unknown(line_of(k.source()), prefix_, std::string(k.str()),
                       node.is_table() || node.is_array_of_tables());
    }
  }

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

fs::path resolve(const fs::path& base_file, const fs::path& path) {
  return path.is_absolute() ? path : base_file.parent_path() / path;
}

// ---------------------------------------------------------------------------------------
// The configuration file.

// Checks the form of a camera URI only: whether the device or folder exists is for the
// capture layer to say when it opens it, since a camera may be plugged in later.
std::string source_problem(std::string_view uri) {
  auto after = [&](std::string_view scheme) { return uri.substr(scheme.size()); };
  if (uri == "sim:") return {};
  if (uri.starts_with("sim:")) return "sim: takes nothing after the colon; set it up in [sim]";
  if (uri.starts_with("v4l2:")) {
    const std::string_view device = after("v4l2:");
    if (device.starts_with("/dev/") && device.size() > 5) return {};
    return "v4l2: needs a device path under /dev/, e.g. v4l2:/dev/video0";
  }
  if (uri.starts_with("images:"))
    return after("images:").empty() ? "images: needs a folder, e.g. images:frames" : "";
  if (uri.starts_with("video:"))
    return after("video:").empty() ? "video: needs a file, e.g. video:run.mp4" : "";
  return "unknown scheme";
}

void read_camera(Checker& c, TableReader t, CameraConfig& cam) {
  t.field("source", [&](const toml::node& n, const std::string& key) {
    const auto s = c.string(n, key, kSources);
    if (!s) return;
    if (const std::string problem = source_problem(*s); !problem.empty()) {
      c.expected(n, key, kSources, problem);
    } else {
      cam.source = *s;
    }
  });
  t.field("width", [&](const toml::node& n, const std::string& key) {
    set(cam.width, c.integer(n, key, from_to(16, 8192)));
  });
  t.field("height", [&](const toml::node& n, const std::string& key) {
    set(cam.height, c.integer(n, key, from_to(16, 8192)));
  });
  t.field("fps", [&](const toml::node& n, const std::string& key) {
    set(cam.fps, c.number(n, key, above_to(0, 240)));
  });
  t.field("pixel_format", [&](const toml::node& n, const std::string& key) {
    set(cam.pixel_format, c.one_of(n, key, kPixelFormats));
  });
  t.field("loop",
          [&](const toml::node& n, const std::string& key) { set(cam.loop, c.boolean(n, key)); });
  t.finish();
}

void read_tracking(Checker& c, TableReader t, TrackingConfig& tracking) {
  // The dictionary is read first whatever the order in the file, because it bounds the
  // marker ids.
  std::optional<int> dictionary_size = aruco_dictionary_size(tracking.dictionary);
  t.field("dictionary", [&](const toml::node& n, const std::string& key) {
    dictionary_size.reset();
    const auto s = c.string(n, key, kDictionaryForms);
    if (!s) return;
    dictionary_size = aruco_dictionary_size(*s);
    if (dictionary_size) {
      tracking.dictionary = *s;
      return;
    }
    std::vector<std::string_view> names;
    names.reserve(kDictionaries.size());
    for (const DictionaryInfo& d : kDictionaries) names.push_back(d.name);
    std::string hint = Checker::did_you_mean(*s, names);
    if (hint.empty()) hint = Checker::did_you_mean("DICT_" + *s, names);
    c.expected(n, key, kDictionaryForms, hint);
  });
  t.field("marker_ids", [&](const toml::node& n, const std::string& key) {
    const toml::array* array = n.as_array();
    if (array == nullptr || array->empty()) {
      c.expected(n, key, "a non-empty array of marker ids, e.g. [0]");
      return;
    }
    Bounds bounds = at_least(0);
    std::string note;
    if (dictionary_size) {
      bounds = from_to(0, *dictionary_size - 1);
      note = tracking.dictionary + " has " + std::to_string(*dictionary_size) + " markers";
    }
    std::vector<int> ids;
    std::map<int64_t, std::size_t> first_index;
    bool ok = true;
    for (std::size_t i = 0; i < array->size(); ++i) {
      const std::string element = Checker::element(key, i);
      const auto id = c.integer((*array)[i], element, bounds, note);
      if (!id) {
        ok = false;
        continue;
      }
      const auto [it, inserted] = first_index.emplace(*id, i);
      if (!inserted) {
        c.report(line_of((*array)[i]), element,
                 "marker id " + std::to_string(*id) + " is listed twice (also " +
                     Checker::element(key, it->second) + "); each marker is one id");
        ok = false;
        continue;
      }
      ids.push_back(static_cast<int>(*id));
    }
    if (ok) tracking.marker_ids = std::move(ids);
  });
  t.field("marker_size_mm", [&](const toml::node& n, const std::string& key) {
    set(tracking.marker_size_mm, c.number(n, key, above_to(0, 1000)));
  });
  t.field("roi_search", [&](const toml::node& n, const std::string& key) {
    set(tracking.roi_search, c.boolean(n, key));
  });
  t.field("detect_scale", [&](const toml::node& n, const std::string& key) {
    set(tracking.detect_scale, c.number(n, key, above_to(0, 1)));
  });
  t.finish();
}

void read_filter(Checker& c, TableReader t, FilterConfig& filter) {
  t.field("enabled", [&](const toml::node& n, const std::string& key) {
    set(filter.enabled, c.boolean(n, key));
  });
  t.field("min_cutoff_hz", [&](const toml::node& n, const std::string& key) {
    set(filter.min_cutoff_hz, c.number(n, key, above_to(0, 1000)));
  });
  t.field("beta_translation", [&](const toml::node& n, const std::string& key) {
    set(filter.beta_translation, c.number(n, key, from_to(0, 1000)));
  });
  t.field("beta_rotation", [&](const toml::node& n, const std::string& key) {
    set(filter.beta_rotation, c.number(n, key, from_to(0, 1000)));
  });
  t.field("d_cutoff_hz", [&](const toml::node& n, const std::string& key) {
    set(filter.d_cutoff_hz, c.number(n, key, above_to(0, 1000)));
  });
  t.field("max_prediction_ms", [&](const toml::node& n, const std::string& key) {
    set(filter.max_prediction_ms, c.number(n, key, from_to(0, 200)));
  });
  t.field("reset_after_ms", [&](const toml::node& n, const std::string& key) {
    set(filter.reset_after_ms, c.number(n, key, above_to(0, 10000)));
  });
  t.finish();
}

void read_display(Checker& c, TableReader t, DisplayConfig& display) {
  t.field("backend", [&](const toml::node& n, const std::string& key) {
    set(display.backend, c.one_of(n, key, kDisplayBackends));
  });
  t.field("png", [&](const toml::node& n, const std::string& key) {
    // Kept as written, relative to the working directory: it names an output the
    // person running the daemon chose, not a part of the installed configuration.
    set(display.png, c.string(n, key, "a file path (a string; \"\" = write no picture)"));
  });
  t.field("png_every", [&](const toml::node& n, const std::string& key) {
    set(display.png_every, c.integer(n, key, at_least(0)));
  });
  t.field("brightness", [&](const toml::node& n, const std::string& key) {
    set(display.brightness, c.number(n, key, from_to(0, 1)));
  });
  t.finish();
}

void read_sim(Checker& c, TableReader t, SimConfig& sim) {
  t.field("intrinsics", [&](const toml::node& n, const std::string& key) {
    set(sim.intrinsics, c.numbers<5>(n, key, {above(0), any(), any(), above(0), any()},
                                     {"fx", "skew", "cx", "fy", "cy"}));
  });
  t.field("distortion", [&](const toml::node& n, const std::string& key) {
    set(sim.distortion,
        c.numbers<5>(n, key, {any(), any(), any(), any(), any()}, {"k1", "k2", "p1", "p2", "k3"}));
  });
  t.field("noise_sigma", [&](const toml::node& n, const std::string& key) {
    set(sim.noise_sigma, c.number(n, key, at_least(0)));
  });
  t.field("blur_sigma_px", [&](const toml::node& n, const std::string& key) {
    set(sim.blur_sigma_px, c.number(n, key, from_to(0, 20)));
  });
  t.field("exposure", [&](const toml::node& n, const std::string& key) {
    set(sim.exposure, c.number(n, key, above_to(0, 10)));
  });
  t.field("path", [&](const toml::node& n, const std::string& key) {
    set(sim.path, c.one_of(n, key, kSimPaths));
  });
  t.field("distance_mm", [&](const toml::node& n, const std::string& key) {
    set(sim.distance_mm, c.number(n, key, above(0)));
  });
  t.field("center_mm", [&](const toml::node& n, const std::string& key) {
    set(sim.center_mm, c.numbers<2>(n, key, {any(), any()}, {"x", "y"}));
  });
  t.field("step_mm", [&](const toml::node& n, const std::string& key) {
    set(sim.step_mm, c.number(n, key, at_least(0)));
  });
  t.field("steps", [&](const toml::node& n, const std::string& key) {
    set(sim.steps, c.integer(n, key, from_to(0, 100)));
  });
  t.field("frames_per_step", [&](const toml::node& n, const std::string& key) {
    set(sim.frames_per_step, c.integer(n, key, at_least(1)));
  });
  t.field("tilt_deg", [&](const toml::node& n, const std::string& key) {
    const Bounds tilt = between(-90, 90);
    set(sim.tilt_deg, c.numbers<3>(n, key, {tilt, tilt, tilt}, {"about x", "about y", "about z"}));
  });
  t.field("seed", [&](const toml::node& n, const std::string& key) {
    set(sim.seed, c.integer(n, key, from_to(0, std::numeric_limits<unsigned>::max())));
  });
  t.finish();
}

void read_run(Checker& c, TableReader t, RunConfig& run) {
  t.field("frames", [&](const toml::node& n, const std::string& key) {
    set(run.frames, c.integer(n, key, at_least(0)));
  });
  t.field("status_interval_s", [&](const toml::node& n, const std::string& key) {
    set(run.status_interval_s, c.number(n, key, above(0)));
  });
  t.finish();
}

// ---------------------------------------------------------------------------------------
// The box's devices (issue 10): [recovery], [exposure], [buttons], [brightness]. Kept
// together so that the device keys are found, and moved, in one place.

constexpr auto kExposureModes = std::to_array<std::string_view>({"marker", "manual", "camera"});
constexpr auto kBiases =
    std::to_array<std::string_view>({"pull-up", "pull-down", "disabled", "as-is"});

void read_recovery(Checker& c, TableReader t, RecoveryConfig& recovery) {
  t.field("attempts", [&](const toml::node& n, const std::string& key) {
    set(recovery.attempts, c.integer(n, key, from_to(1, 1000)));
  });
  t.field("interval_s", [&](const toml::node& n, const std::string& key) {
    const auto v =
        c.numbers<2>(n, key, {above_to(0, 3600), above_to(0, 3600)}, {"first", "longest"});
    if (v && (*v)[1] < (*v)[0]) {
      c.expected(n, key, "[first, longest] with longest >= first");
      return;
    }
    set(recovery.interval_s, v);
  });
  t.field("timeout_ms", [&](const toml::node& n, const std::string& key) {
    set(recovery.timeout_ms, c.integer(n, key, from_to(0, 600000), "0 = automatic"));
  });
  t.finish();
}

void read_exposure(Checker& c, TableReader t, ExposureConfig& exposure) {
  t.field("mode", [&](const toml::node& n, const std::string& key) {
    set(exposure.mode, c.one_of(n, key, kExposureModes));
  });
  t.field("exposure_us", [&](const toml::node& n, const std::string& key) {
    set(exposure.exposure_us, c.number(n, key, from_to(0, 10e6), "0 = as the camera is"));
  });
  t.field("gain", [&](const toml::node& n, const std::string& key) {
    set(exposure.gain, c.number(n, key, at_least(0), "0 = as the camera is"));
  });
  t.field("max_exposure_us", [&](const toml::node& n, const std::string& key) {
    set(exposure.max_exposure_us, c.number(n, key, above_to(0, 10e6)));
  });
  t.field("white_target", [&](const toml::node& n, const std::string& key) {
    set(exposure.white_target, c.number(n, key, between(0, 255)));
  });
  t.field("white_limit", [&](const toml::node& n, const std::string& key) {
    set(exposure.white_limit, c.number(n, key, above_to(0, 255)));
  });
  t.field("noise_floor", [&](const toml::node& n, const std::string& key) {
    set(exposure.noise_floor, c.number(n, key, from_to(0, 128)));
  });
  t.finish();
  if (exposure.white_target >= exposure.white_limit) {
    c.report(0, "exposure.white_target",
             "must be below exposure.white_limit (" + shortest(exposure.white_limit) + ")");
  }
}

void read_buttons(Checker& c, TableReader t, ButtonsConfig& buttons) {
  constexpr std::string_view kLine =
      "a GPIO line name, or CHIP:OFFSET like \"gpiochip0:17\" (\"\" = no button)";
  for (auto [leaf, out] : {std::pair{"brightness_up", &buttons.brightness_up},
                           std::pair{"brightness_down", &buttons.brightness_down},
                           std::pair{"recalibrate", &buttons.recalibrate}}) {
    t.field(leaf, [&, out = out](const toml::node& n, const std::string& key) {
      set(*out, c.string(n, key, kLine));
    });
  }
  t.field("active_low", [&](const toml::node& n, const std::string& key) {
    set(buttons.active_low, c.boolean(n, key));
  });
  t.field("bias", [&](const toml::node& n, const std::string& key) {
    set(buttons.bias, c.one_of(n, key, kBiases));
  });
  t.field("debounce_ms", [&](const toml::node& n, const std::string& key) {
    set(buttons.debounce_ms, c.integer(n, key, from_to(0, 1000)));
  });
  t.field("long_press_ms", [&](const toml::node& n, const std::string& key) {
    set(buttons.long_press_ms, c.integer(n, key, from_to(100, 10000)));
  });
  t.finish();
}

void read_brightness(Checker& c, TableReader t, BrightnessConfig& brightness) {
  t.field("steps", [&](const toml::node& n, const std::string& key) {
    set(brightness.steps, c.integer(n, key, from_to(1, 100)));
  });
  t.field("backlight", [&](const toml::node& n, const std::string& key) {
    const auto s = c.non_empty_string(
        n, key, "\"none\", \"auto\" or the name of a device in /sys/class/backlight");
    if (s && s->find('/') != std::string::npos) {
      c.expected(n, key, "a device name in /sys/class/backlight, not a path");
      return;
    }
    set(brightness.backlight, s);
  });
  t.field("state_dir", [&](const toml::node& n, const std::string& key) {
    // Kept as written: an absolute folder of the box (a relative one would depend on the
    // daemon's working directory).
    const auto s = c.string(n, key, "an absolute folder (\"\" = $STATE_DIRECTORY)");
    if (s && !s->empty() && !fs::path(*s).is_absolute()) {
      c.expected(n, key, "an absolute folder (\"\" = $STATE_DIRECTORY)");
      return;
    }
    set(brightness.state_dir, s);
  });
  t.finish();
}

void read_drm(Checker& c, TableReader t, DisplayConfig& display) {
  t.field("driver", [&](const toml::node& n, const std::string& key) {
    set(display.drm_driver, c.string(n, key, "a DRM driver name, e.g. \"vc4\" (\"\" = any)"));
  });
  t.field("connector", [&](const toml::node& n, const std::string& key) {
    set(display.drm_connector,
        c.string(n, key, "a connector name, e.g. \"HDMI-A-1\" (\"\" = the first connected)"));
  });
  t.field("refresh_hz", [&](const toml::node& n, const std::string& key) {
    set(display.drm_refresh_hz, c.integer(n, key, from_to(0, 1000), "0 = any"));
  });
  t.finish();
}

void read_devices(Checker& c, TableReader& top, Config& config) {
  read_drm(c, TableReader(c, top.table("drm"), "drm"), config.display);
  read_recovery(c, TableReader(c, top.table("recovery"), "recovery"), config.recovery);
  read_exposure(c, TableReader(c, top.table("exposure"), "exposure"), config.exposure);
  read_buttons(c, TableReader(c, top.table("buttons"), "buttons"), config.buttons);
  read_brightness(c, TableReader(c, top.table("brightness"), "brightness"), config.brightness);
}

Config read_config(Checker& c, const toml::table& root) {
  Config config;
  config.file = c.file();
  // Defaults are relative to the config file too, exactly as if they were written in it.
  config.calibration_file = resolve(c.file(), config.calibration_file);
  config.case_file = resolve(c.file(), config.case_file);

  TableReader top(c, root, "");
  constexpr std::string_view kPath = "a file path (a non-empty string)";
  top.field("calibration", [&](const toml::node& n, const std::string& key) {
    if (const auto s = c.non_empty_string(n, key, kPath))
      config.calibration_file = resolve(c.file(), *s);
  });
  top.field("case", [&](const toml::node& n, const std::string& key) {
    if (const auto s = c.non_empty_string(n, key, kPath)) config.case_file = resolve(c.file(), *s);
  });
  read_camera(c, TableReader(c, top.table("camera"), "camera"), config.camera);
  read_tracking(c, TableReader(c, top.table("tracking"), "tracking"), config.tracking);
  read_filter(c, TableReader(c, top.table("filter"), "filter"), config.filter);
  read_display(c, TableReader(c, top.table("display"), "display"), config.display);
  read_sim(c, TableReader(c, top.table("sim"), "sim"), config.sim);
  read_run(c, TableReader(c, top.table("run"), "run"), config.run);
  read_devices(c, top, config);
  top.finish();
  return config;
}

// ---------------------------------------------------------------------------------------
// The case file.

void read_object(Checker& c, const toml::table& table, const std::string& prefix,
                 std::map<std::string, std::string>& names, CaseObject& object) {
  TableReader t(c, table, prefix);
  const int header_line = line_of(table);
  std::array<double, 3> position{0, 0, 0}, rotation{0, 0, 0};

  t.field("name", [&](const toml::node& n, const std::string& key) {
    const auto s = c.non_empty_string(n, key, "a non-empty string");
    if (!s) return;
    const auto [it, inserted] = names.emplace(*s, prefix);
    if (!inserted) {
      c.report(line_of(n), key,
               in_quotes(*s) + " is already the name of " + it->second +
                   "; names must be unique within a case");
    }
    object.name = *s;
  });
  if (!t.has("name")) c.report(header_line, prefix + ".name", "missing; every object needs a name");

  t.field("mesh", [&](const toml::node& n, const std::string& key) {
    const auto s = c.non_empty_string(n, key, "a mesh file path (a non-empty string)");
    if (!s) return;
    const fs::path mesh = resolve(c.file(), *s);
    std::error_code ec;
    if (!fs::exists(mesh, ec)) {
      c.report(line_of(n), key, "mesh file " + mesh.string() + " does not exist");
    } else if (!fs::is_regular_file(mesh, ec)) {
      c.report(line_of(n), key, "mesh " + mesh.string() + " is not a regular file");
    }
    object.mesh = mesh;
  });
  if (!t.has("mesh"))
    c.report(header_line, prefix + ".mesh", "missing; every object needs a mesh file");

  t.field("color", [&](const toml::node& n, const std::string& key) {
    const Bounds unit = from_to(0, 1);
    set(object.rgba, c.numbers<4>(n, key, {unit, unit, unit, unit}, {"r", "g", "b", "alpha"}));
  });
  t.field("lit",
          [&](const toml::node& n, const std::string& key) { set(object.lit, c.boolean(n, key)); });
  t.field("position_mm", [&](const toml::node& n, const std::string& key) {
    set(position, c.numbers<3>(n, key, {any(), any(), any()}, {"x", "y", "z"}));
  });
  t.field("rotation_deg", [&](const toml::node& n, const std::string& key) {
    set(rotation, c.numbers<3>(n, key, {any(), any(), any()}, {"about x", "about y", "about z"}));
  });
  t.finish();
  object.T_marker_object = marker_from_object(position, rotation);
}

void read_marker(Checker& c, const toml::table& table, const std::string& prefix,
                 std::optional<int> dictionary_size, std::string_view dictionary,
                 std::map<int64_t, std::string>& ids, LayoutMarker& marker) {
  TableReader t(c, table, prefix);
  const int header_line = line_of(table);
  std::array<double, 3> position{0, 0, 0}, rotation{0, 0, 0};
  t.field("id", [&](const toml::node& n, const std::string& key) {
    Bounds bounds = at_least(0);
    std::string note;
    if (dictionary_size) {
      bounds = from_to(0, *dictionary_size - 1);
      note = std::string(dictionary) + " has " + std::to_string(*dictionary_size) + " markers";
    }
    const auto id = c.integer(n, key, bounds, note);
    if (!id) return;
    const auto [it, inserted] = ids.emplace(*id, prefix);
    if (!inserted) {
      c.report(line_of(n), key,
               "marker id " + std::to_string(*id) + " is already " + it->second +
                   "; each marker of the layout is one id");
    }
    marker.id = static_cast<int>(*id);
  });
  if (!t.has("id")) c.report(header_line, prefix + ".id", "missing; every marker needs its id");
  t.field("size_mm", [&](const toml::node& n, const std::string& key) {
    set(marker.size_mm, c.number(n, key, above_to(0, 1000)));
  });
  if (!t.has("size_mm")) {
    c.report(header_line, prefix + ".size_mm",
             "missing; every marker needs the side of its black square in millimetres");
  }
  t.field("position_mm", [&](const toml::node& n, const std::string& key) {
    set(position, c.numbers<3>(n, key, {any(), any(), any()}, {"x", "y", "z"}));
  });
  t.field("rotation_deg", [&](const toml::node& n, const std::string& key) {
    set(rotation, c.numbers<3>(n, key, {any(), any(), any()}, {"about x", "about y", "about z"}));
  });
  t.finish();
  marker.T_case_marker = marker_from_object(position, rotation);
}

Case read_case(Checker& c, const toml::table& root, std::string_view dictionary) {
  Case result;
  result.file = c.file();
  TableReader top(c, root, "");
  top.field("name", [&](const toml::node& n, const std::string& key) {
    set(result.name, c.non_empty_string(n, key, "a non-empty string"));
  });
  if (!top.has("name")) c.report(0, "name", "missing; a case needs name = \"...\"");

  constexpr std::string_view kNoObjects =
      "the case has no objects; add at least one [[object]] table with a name and a mesh";
  top.field("object", [&](const toml::node& n, const std::string& key) {
    const toml::array* array = n.as_array();
    if (array != nullptr && array->empty()) {
      c.report(line_of(n), key, std::string(kNoObjects));
      return;
    }
    if (array == nullptr || !array->is_array_of_tables()) {
      c.expected(n, key, "an array of tables, each written [[object]]");
      return;
    }
    std::map<std::string, std::string> names;
    for (std::size_t i = 0; i < array->size(); ++i) {
      CaseObject object;
      read_object(c, *(*array)[i].as_table(), Checker::element(key, i), names, object);
      result.objects.push_back(std::move(object));
    }
  });
  if (!top.has("object")) c.report(0, "", std::string(kNoObjects));

  top.field("marker", [&](const toml::node& n, const std::string& key) {
    const toml::array* array = n.as_array();
    if (array == nullptr || array->empty() || !array->is_array_of_tables()) {
      c.expected(n, key, "an array of tables, each written [[marker]] with id and size_mm");
      return;
    }
    const std::optional<int> size =
        dictionary.empty() ? std::nullopt : aruco_dictionary_size(dictionary);
    std::map<int64_t, std::string> ids;
    for (std::size_t i = 0; i < array->size(); ++i) {
      LayoutMarker marker;
      read_marker(c, *(*array)[i].as_table(), Checker::element(key, i), size, dictionary, ids,
                  marker);
      result.markers.push_back(marker);
    }
  });
  top.finish();
  return result;
}

// ---------------------------------------------------------------------------------------
// Shared driver: read, parse, check.

std::optional<std::string> read_whole_file(const fs::path& file, std::string& error) {
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(file.c_str(), "rb"),
                                                          &std::fclose);
  if (!f) {
    error = std::error_code(errno, std::generic_category()).message();
    return std::nullopt;
  }
  std::string text;
  char buffer[1 << 16];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, f.get())) > 0) text.append(buffer, n);
  if (std::ferror(f.get())) {
    error = std::error_code(errno, std::generic_category()).message();
    return std::nullopt;
  }
  return text;
}

template <class T, class Read>
Parsed<T> parse_text(std::string_view text, const fs::path& file, Read&& read) {
  Checker checker(file);
  Parsed<T> parsed;
  try {
    const toml::table root = toml::parse(text, file.string());
    T value = read(checker, root);
    parsed.problems = checker.finish();
    if (parsed.problems.empty()) parsed.value = std::move(value);
  } catch (const toml::parse_error& e) {
    // toml++ stops at the first syntax error, so this is the only problem reported.
    checker.report(line_of(e.source()), "", "TOML syntax error: " + std::string(e.description()));
    parsed.problems = checker.finish();
  }
  return parsed;
}

template <class T, class Read>
Parsed<T> parse_file(const fs::path& file, std::string_view what, Read&& read) {
  std::string error;
  const auto text = read_whole_file(file, error);
  if (!text) {
    Parsed<T> parsed;
    parsed.problems.push_back({file, 0, "cannot read " + std::string(what) + ": " + error});
    return parsed;
  }
  return parse_text<T>(*text, file, std::forward<Read>(read));
}

}  // namespace

std::optional<int> aruco_dictionary_size(std::string_view name) {
  for (const DictionaryInfo& d : kDictionaries)
    if (d.name == name) return d.size;
  return std::nullopt;
}

std::vector<std::string> known_config_keys() {
  Checker checker("");
  read_config(checker, toml::table{});
  return checker.known_keys();
}

Parsed<Config> parse_config_text(std::string_view text, const fs::path& file_for_messages) {
  return parse_text<Config>(text, file_for_messages, read_config);
}

Parsed<Config> parse_config_file(const fs::path& file) {
  return parse_file<Config>(file, "config file", read_config);
}

Parsed<Case> parse_case_text(std::string_view text, const fs::path& file_for_messages,
                             std::string_view dictionary) {
  return parse_text<Case>(text, file_for_messages, [dictionary](Checker& c, const toml::table& t) {
    return read_case(c, t, dictionary);
  });
}

Parsed<Case> parse_case_file(const fs::path& file, std::string_view dictionary) {
  return parse_file<Case>(file, "case file", [dictionary](Checker& c, const toml::table& t) {
    return read_case(c, t, dictionary);
  });
}

std::array<double, 16> marker_from_object(const std::array<double, 3>& position_mm,
                                          const std::array<double, 3>& rotation_deg) {
  constexpr double kRadiansPerDegree = std::numbers::pi / 180.0;
  const double cx = std::cos(rotation_deg[0] * kRadiansPerDegree);
  const double sx = std::sin(rotation_deg[0] * kRadiansPerDegree);
  const double cy = std::cos(rotation_deg[1] * kRadiansPerDegree);
  const double sy = std::sin(rotation_deg[1] * kRadiansPerDegree);
  const double cz = std::cos(rotation_deg[2] * kRadiansPerDegree);
  const double sz = std::sin(rotation_deg[2] * kRadiansPerDegree);
  // R = Rz · Ry · Rx, multiplied out.
  return {cz * cy,
          cz * sy * sx - sz * cx,
          cz * sy * cx + sz * sx,
          position_mm[0],
          sz * cy,
          sz * sy * sx + cz * cx,
          sz * sy * cx - cz * sx,
          position_mm[1],
          -sy,
          cy * sx,
          cy * cx,
          position_mm[2],
          0,
          0,
          0,
          1};
}

}  // namespace ostd::config

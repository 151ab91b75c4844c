#include "overlay/mesh_check.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <vector>

#include "daemon/common/error.hpp"

namespace ostd::overlay {
namespace {

// ---- shared ---------------------------------------------------------------------------

class Reporter {
 public:
  explicit Reporter(const std::string& name) : name_(name) {}
  [[noreturn]] void fail(const std::string& why, std::size_t line = 0) const {
    throw Error("mesh " + name_ + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " +
                why);
  }

 private:
  const std::string& name_;
};

// What separates values in the ASCII formats, as Assimp's readers see it: spaces and
// tabs only. Assimp ends a line at \r, \f and \0 too, so those are refused inside a
// line (Lines), or the checked values and the values Assimp reads would differ.
bool is_blank(char c) {
  return c == ' ' || c == '\t';
}

std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_blank(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !is_blank(line[i])) ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

// Lines with their numbers, '\n' separated (a '\r' before it is part of the end); a
// final line without one counts too. A control character inside a line is refused.
class Lines {
 public:
  Lines(std::string_view text, const Reporter& r, std::size_t first_number = 1)
      : text_(text), r_(r), number_(first_number - 1) {}
  bool next(std::string_view& line) {
    if (at_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', at_);
    if (end == std::string_view::npos) end = text_.size();
    line = text_.substr(at_, end - at_);
    at_ = end + 1;
    ++number_;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    for (const char c : line) {
      const auto u = static_cast<unsigned char>(c);
      if ((u < 0x20 && c != '\t') || u == 0x7f) {
        char code[8];
        std::snprintf(code, sizeof code, "0x%02X", u);
        r_.fail(std::string("a control character (") + code + ") inside a line", number_);
      }
    }
    return true;
  }
  std::size_t number() const { return number_; }

 private:
  std::string_view text_;
  const Reporter& r_;
  std::size_t at_ = 0;
  std::size_t number_;
};

// One sign at most: from_chars takes no '+', and "+-4" read as -4 would be a value
// Assimp refuses (found by make fuzz).
std::string_view without_plus(std::string_view token) {
  if (token.size() > 1 && token.front() == '+' && token[1] != '-' && token[1] != '+') {
    token.remove_prefix(1);
  }
  return token;
}

std::optional<double> to_double(std::string_view token) {
  token = without_plus(token);
  double v = 0;
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (token.empty() || ec != std::errc() || end != token.data() + token.size()) return std::nullopt;
  return v;
}

std::optional<int64_t> to_integer(std::string_view token) {
  token = without_plus(token);
  int64_t v = 0;
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (token.empty() || ec != std::errc() || end != token.data() + token.size()) return std::nullopt;
  return v;
}

std::string shown(std::string_view s) {
  constexpr std::size_t kShown = 40;
  std::string out;
  for (const char c : s.substr(0, kShown)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return s.size() > kShown ? "\"" + out + "...\"" : "\"" + out + "\"";
}

// A coordinate of a vertex: finite, and of a size a model in millimetres can have.
bool coordinate_ok(double v) {
  return std::isfinite(v) && std::abs(v) <= kMaxCoordinateMm;
}

std::string coordinate_problem(double v) {
  char text[64];
  std::snprintf(text, sizeof text, "%g", v);
  return std::string("a vertex coordinate of ") + text +
         (std::isfinite(v) ? " mm (at most 1e+06 mm: is the mesh in millimetres?)"
                           : " (coordinates must be finite)");
}

// ---- PLY ------------------------------------------------------------------------------

struct PlyType {
  std::string_view name;
  int size;
  bool is_float;
  bool is_signed;
};

constexpr std::array<PlyType, 16> kPlyTypes = {{
    {"char", 1, false, true},
    {"int8", 1, false, true},
    {"uchar", 1, false, false},
    {"uint8", 1, false, false},
    {"short", 2, false, true},
    {"int16", 2, false, true},
    {"ushort", 2, false, false},
    {"uint16", 2, false, false},
    {"int", 4, false, true},
    {"int32", 4, false, true},
    {"uint", 4, false, false},
    {"uint32", 4, false, false},
    {"float", 4, true, true},
    {"float32", 4, true, true},
    {"double", 8, true, true},
    {"float64", 8, true, true},
}};

const PlyType* ply_type(std::string_view name) {
  for (const PlyType& t : kPlyTypes)
    if (t.name == name) return &t;
  return nullptr;
}

struct PlyProperty {
  std::string name;
  const PlyType* type = nullptr;        // of the value, or of a list's items
  const PlyType* count_type = nullptr;  // lists only
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
  std::size_t line = 0;
  // What the walk checks: a vertex's coordinates, a face's index list.
  std::array<int, 3> xyz = {-1, -1, -1};
  int indices = -1;
};

enum class PlyEncoding { kAscii, kLittleEndian, kBigEndian };

struct PlyHeader {
  PlyEncoding encoding = PlyEncoding::kAscii;
  std::vector<PlyElement> elements;
  std::size_t body_offset = 0;  // first byte after end_header's line
  std::size_t body_first_line = 0;
};

// A PLY header holds only these keywords (Assimp 5.2 spun for ever on any other), and
// ends within its first 64 KiB.
PlyHeader parse_ply_header(std::string_view bytes, const Reporter& r) {
  constexpr std::size_t kMaxHeader = 64 * 1024;
  if (bytes.rfind("ply", 0) != 0) r.fail("not a PLY file (it does not start with \"ply\")");
  PlyHeader h;
  Lines lines(bytes.substr(0, std::min(bytes.size(), kMaxHeader)), r);
  std::string_view line;
  lines.next(line);  // "ply"
  if (words(line).size() != 1) r.fail("not a PLY file (its first line is not \"ply\")", 1);
  bool has_format = false;
  std::size_t consumed = line.size() + 1;
  while (lines.next(line)) {
    consumed += line.size() + 1;
    const std::size_t n = lines.number();
    const std::vector<std::string_view> w = words(line);
    const std::string_view keyword = w.empty() ? std::string_view() : w[0];
    if (keyword == "end_header") {
      if (!has_format) r.fail("PLY header has no format line");
      h.body_offset = std::min(consumed, bytes.size());
      h.body_first_line = n + 1;
      return h;
    }
    if (keyword == "format") {
      if (w.size() != 3) r.fail("PLY format line must be \"format <encoding> 1.0\"", n);
      if (w[1] == "ascii") {
        h.encoding = PlyEncoding::kAscii;
      } else if (w[1] == "binary_little_endian") {
        h.encoding = PlyEncoding::kLittleEndian;
      } else if (w[1] == "binary_big_endian") {
        h.encoding = PlyEncoding::kBigEndian;
      } else {
        r.fail("PLY format must be ascii, binary_little_endian or binary_big_endian", n);
      }
      has_format = true;
    } else if (keyword == "element") {
      const std::optional<int64_t> count = w.size() == 3 ? to_integer(w[2]) : std::nullopt;
      if (!count || *count < 0) r.fail("PLY element line must be \"element <name> <count>\"", n);
      PlyElement e;
      e.name = std::string(w[1]);
      e.count = static_cast<uint64_t>(*count);
      e.line = n;
      h.elements.push_back(std::move(e));
    } else if (keyword == "property") {
      if (h.elements.empty()) r.fail("PLY property before any element", n);
      PlyProperty p;
      if (w.size() == 5 && w[1] == "list") {
        p.count_type = ply_type(w[2]);
        p.type = ply_type(w[3]);
        p.name = std::string(w[4]);
        if (p.count_type == nullptr || p.count_type->is_float || p.type == nullptr) {
          r.fail("PLY list property needs an integer count type and a value type", n);
        }
      } else if (w.size() == 3) {
        p.type = ply_type(w[1]);
        p.name = std::string(w[2]);
        if (p.type == nullptr) r.fail("unknown PLY property type " + shown(w[1]), n);
      } else {
        r.fail(
            "PLY property line must be \"property <type> <name>\" or \"property list "
            "<count type> <type> <name>\"",
            n);
      }
      h.elements.back().properties.push_back(std::move(p));
    } else if (keyword != "comment" && keyword != "obj_info") {
      r.fail(
          "not a PLY header line (expected format, comment, element, property or "
          "end_header): " +
              shown(line),
          n);
    }
  }
  r.fail("PLY header has no end_header in its first 64 KiB");
}

// Finds what the walk checks, and refuses what it cannot check.
void prepare_ply_elements(PlyHeader& h, const Reporter& r) {
  bool has_vertex = false, has_face = false;
  for (PlyElement& e : h.elements) {
    if (e.properties.empty() && e.count > 0) {
      r.fail("PLY element " + shown(e.name) + " has no properties", e.line);
    }
    for (std::size_t i = 0; i < e.properties.size(); ++i) {
      const PlyProperty& p = e.properties[i];
      if (e.name == "vertex" && p.count_type == nullptr) {
        if (p.name == "x") e.xyz[0] = static_cast<int>(i);
        if (p.name == "y") e.xyz[1] = static_cast<int>(i);
        if (p.name == "z") e.xyz[2] = static_cast<int>(i);
      }
      if (e.name == "face" && p.count_type != nullptr &&
          (p.name == "vertex_indices" || p.name == "vertex_index")) {
        if (p.type->is_float) r.fail("PLY face indices must be integers", e.line);
        e.indices = static_cast<int>(i);
      }
    }
    if (e.name == "vertex") {
      if (has_vertex) r.fail("PLY file with two vertex elements", e.line);
      if (e.xyz[0] < 0 || e.xyz[1] < 0 || e.xyz[2] < 0) {
        r.fail("PLY vertex element has no x, y and z properties", e.line);
      }
      has_vertex = true;
    }
    if (e.name == "face") {
      if (has_face) r.fail("PLY file with two face elements", e.line);
      if (e.indices < 0) r.fail("PLY face element has no vertex_indices list", e.line);
      has_face = true;
    }
  }
  if (!has_vertex) r.fail("has no triangles (the PLY file has no vertex element)");
  if (!has_face) r.fail("has no triangles (the PLY file has no face element)");
}

uint64_t vertex_count(const PlyHeader& h) {
  for (const PlyElement& e : h.elements)
    if (e.name == "vertex") return e.count;
  return 0;
}

// The fewest bytes (binary) or values (ASCII) a record of `e` can take (a list may be
// empty here: that a face has 3 indices is the walk's to say, with a better message).
uint64_t min_record_size(const PlyElement& e, bool binary) {
  uint64_t size = 0;
  for (const PlyProperty& p : e.properties) {
    if (!binary) {
      size += 1;
    } else {
      size += static_cast<uint64_t>(p.count_type != nullptr ? p.count_type->size : p.type->size);
    }
  }
  return size;
}

// Counts against the file size, before the walk: a 200-byte file cannot hold 10^8
// vertices, and a loop over them would take minutes.
void check_ply_counts(const PlyHeader& h, std::size_t body_bytes, const Reporter& r) {
  const bool binary = h.encoding != PlyEncoding::kAscii;
  // ASCII: every value takes at least a character and a separator.
  const uint64_t room = binary ? body_bytes : (body_bytes + 1) / 2;
  uint64_t needed = 0;
  for (const PlyElement& e : h.elements) {
    const uint64_t size = min_record_size(e, binary);
    if (size > 0 && (e.count > room / size || needed + e.count * size > room)) {
      r.fail("PLY element " + shown(e.name) + " declares " + std::to_string(e.count) +
                 " records, more than the " + std::to_string(body_bytes) +
                 " bytes after the header can hold (cut short, or a wrong count)",
             e.line);
    }
    needed += e.count * size;
  }
}

double read_binary(const unsigned char* p, const PlyType& t, bool big_endian) {
  unsigned char b[8];
  std::memcpy(b, p, static_cast<std::size_t>(t.size));
  if (big_endian) std::reverse(b, b + t.size);  // this code runs on little-endian machines
  if (t.is_float) {
    if (t.size == 4) {
      float f;
      std::memcpy(&f, b, 4);
      return f;
    }
    double d;
    std::memcpy(&d, b, 8);
    return d;
  }
  uint64_t u = 0;
  for (int i = t.size - 1; i >= 0; --i) u = (u << 8) | b[i];
  if (t.is_signed && t.size < 8 && (u >> (t.size * 8 - 1)) != 0) {
    return static_cast<double>(static_cast<int64_t>(u) - (int64_t{1} << (t.size * 8)));
  }
  return static_cast<double>(u);
}

void check_face_index(double index, uint64_t vertices, uint64_t face, const Reporter& r,
                      std::size_t line = 0) {
  if (!(index >= 0 && index < static_cast<double>(vertices))) {
    char text[64];
    std::snprintf(text, sizeof text, "%.0f", index);
    r.fail("face " + std::to_string(face) + " has vertex index " + text + ", not one of the " +
               std::to_string(vertices) + " vertices",
           line);
  }
}

void check_face_size(double count, uint64_t face, const Reporter& r, std::size_t line = 0) {
  if (count < 3) {
    char text[64];
    std::snprintf(text, sizeof text, "%.0f", count);
    r.fail("face " + std::to_string(face) + " has " + text +
               " vertex indices (a face needs at least 3)",
           line);
  }
}

void walk_binary_ply(const PlyHeader& h, std::string_view body, const Reporter& r) {
  const bool big = h.encoding == PlyEncoding::kBigEndian;
  const auto* data = reinterpret_cast<const unsigned char*>(body.data());
  const std::size_t n = body.size();
  const uint64_t vertices = vertex_count(h);
  std::size_t at = 0;
  for (const PlyElement& e : h.elements) {
    const bool is_vertex = e.name == "vertex";
    for (uint64_t record = 0; record < e.count; ++record) {
      const auto cut_short = [&] {
        r.fail("cut short: the file ends inside " + e.name + " " + std::to_string(record) + " of " +
               std::to_string(e.count));
      };
      for (std::size_t i = 0; i < e.properties.size(); ++i) {
        const PlyProperty& p = e.properties[i];
        if (p.count_type == nullptr) {
          if (n - at < static_cast<std::size_t>(p.type->size)) cut_short();
          if (is_vertex && (static_cast<int>(i) == e.xyz[0] || static_cast<int>(i) == e.xyz[1] ||
                            static_cast<int>(i) == e.xyz[2])) {
            const double v = read_binary(data + at, *p.type, big);
            if (!coordinate_ok(v))
              r.fail("vertex " + std::to_string(record) + " has " + coordinate_problem(v));
          }
          at += static_cast<std::size_t>(p.type->size);
          continue;
        }
        if (n - at < static_cast<std::size_t>(p.count_type->size)) cut_short();
        const double count = read_binary(data + at, *p.count_type, big);
        at += static_cast<std::size_t>(p.count_type->size);
        if (count < 0)
          r.fail(e.name + " " + std::to_string(record) + " has a list of negative length");
        const bool is_indices = static_cast<int>(i) == e.indices;
        if (is_indices) check_face_size(count, record, r);
        const auto items = static_cast<uint64_t>(count);
        if (items > (n - at) / static_cast<uint64_t>(p.type->size)) cut_short();
        if (is_indices) {
          for (uint64_t k = 0; k < items; ++k) {
            check_face_index(read_binary(data + at + k * p.type->size, *p.type, big), vertices,
                             record, r);
          }
        }
        at += static_cast<std::size_t>(items * p.type->size);
      }
    }
  }
}

void walk_ascii_ply(const PlyHeader& h, std::string_view body, const Reporter& r) {
  Lines lines(body, r, h.body_first_line);
  const uint64_t vertices = vertex_count(h);
  std::string_view line;
  for (const PlyElement& e : h.elements) {
    const bool is_vertex = e.name == "vertex";
    for (uint64_t record = 0; record < e.count; ++record) {
      std::vector<std::string_view> w;
      do {
        if (!lines.next(line)) {
          r.fail("cut short: the file ends before " + e.name + " " + std::to_string(record) +
                 " of " + std::to_string(e.count));
        }
        w = words(line);
      } while (w.empty());
      const std::size_t ln = lines.number();
      std::size_t t = 0;
      const auto value = [&](const PlyType& type) {
        if (t >= w.size()) {
          r.fail(e.name + " " + std::to_string(record) + " has fewer values than its " +
                     std::to_string(e.properties.size()) + " properties",
                 ln);
        }
        const std::string_view token = w[t++];
        const std::optional<double> v =
            type.is_float ? to_double(token)
                          : (to_integer(token)
                                 ? std::optional<double>(static_cast<double>(*to_integer(token)))
                                 : std::nullopt);
        if (!v) {
          r.fail(e.name + " " + std::to_string(record) + ": " + shown(token) + " is not " +
                     (type.is_float ? "a number" : "an integer"),
                 ln);
        }
        return *v;
      };
      for (std::size_t i = 0; i < e.properties.size(); ++i) {
        const PlyProperty& p = e.properties[i];
        if (p.count_type == nullptr) {
          const double v = value(*p.type);
          if (is_vertex &&
              (static_cast<int>(i) == e.xyz[0] || static_cast<int>(i) == e.xyz[1] ||
               static_cast<int>(i) == e.xyz[2]) &&
              !coordinate_ok(v)) {
            r.fail("vertex " + std::to_string(record) + " has " + coordinate_problem(v), ln);
          }
          continue;
        }
        const double count = value(*p.count_type);
        const bool is_indices = static_cast<int>(i) == e.indices;
        if (count < 0)
          r.fail(e.name + " " + std::to_string(record) + " has a list of negative length", ln);
        if (is_indices) check_face_size(count, record, r, ln);
        if (count > static_cast<double>(w.size() - t)) {
          r.fail(e.name + " " + std::to_string(record) + " has fewer values than its list says",
                 ln);
        }
        for (uint64_t k = 0; k < static_cast<uint64_t>(count); ++k) {
          const double v = value(*p.type);
          if (is_indices) check_face_index(v, vertices, record, r, ln);
        }
      }
      // One record per line, as the PLY format writes them: Assimp reads them so.
      if (t != w.size()) {
        r.fail(e.name + " " + std::to_string(record) + " has more values than its properties", ln);
      }
    }
  }
}

void check_ply(std::string_view bytes, const Reporter& r) {
  PlyHeader h = parse_ply_header(bytes, r);
  prepare_ply_elements(h, r);
  const std::string_view body = bytes.substr(h.body_offset);
  check_ply_counts(h, body.size(), r);
  for (const PlyElement& e : h.elements) {
    if (e.name == "face" && e.count == 0) r.fail("has no triangles (its face element is empty)");
  }
  if (h.encoding == PlyEncoding::kAscii) {
    walk_ascii_ply(h, body, r);
  } else {
    walk_binary_ply(h, body, r);
  }
}

// ---- STL ------------------------------------------------------------------------------

void check_binary_stl(std::string_view bytes, uint32_t facets, const Reporter& r) {
  if (facets == 0) r.fail("has no triangles (the binary STL holds 0 facets)");
  for (uint32_t f = 0; f < facets; ++f) {
    const char* record = bytes.data() + 84 + static_cast<std::size_t>(f) * 50;
    for (int v = 0; v < 3; ++v) {  // the three vertices after the normal
      for (int c = 0; c < 3; ++c) {
        float value;
        std::memcpy(&value, record + 12 + v * 12 + c * 4, 4);
        if (!coordinate_ok(value)) {
          r.fail("facet " + std::to_string(f) + " has " + coordinate_problem(value));
        }
      }
    }
  }
}

void check_ascii_stl(std::string_view bytes, const Reporter& r) {
  enum class State { kOutside, kSolid, kFacet, kLoop, kLoopDone };
  State state = State::kOutside;
  int vertices = 0;
  uint64_t facets = 0;
  Lines lines(bytes, r);
  std::string_view line;
  const auto numbers = [&](const std::vector<std::string_view>& w, std::size_t from,
                           bool coordinates) {
    if (w.size() != from + 3) r.fail("expected three numbers after " + shown(w[0]), lines.number());
    for (std::size_t i = from; i < w.size(); ++i) {
      const std::optional<double> v = to_double(w[i]);
      if (!v) r.fail(shown(w[i]) + " is not a number", lines.number());
      if (coordinates && !coordinate_ok(*v)) r.fail(coordinate_problem(*v), lines.number());
    }
  };
  while (lines.next(line)) {
    const std::vector<std::string_view> w = words(line);
    if (w.empty()) continue;
    const std::string_view k = w[0];
    const std::size_t n = lines.number();
    if (state == State::kOutside && k == "solid") {
      state = State::kSolid;
    } else if (state == State::kSolid && k == "endsolid") {
      state = State::kOutside;
    } else if (state == State::kSolid && k == "facet") {
      if (w.size() < 2 || w[1] != "normal") r.fail("expected \"facet normal nx ny nz\"", n);
      numbers(w, 2, false);
      state = State::kFacet;
    } else if (state == State::kFacet && k == "outer") {
      if (w.size() != 2 || w[1] != "loop") r.fail("expected \"outer loop\"", n);
      state = State::kLoop;
      vertices = 0;
    } else if (state == State::kLoop && k == "vertex") {
      numbers(w, 1, true);
      if (++vertices > 3) r.fail("a facet with more than 3 vertices", n);
    } else if (state == State::kLoop && k == "endloop") {
      if (vertices != 3) {
        r.fail("a facet with " + std::to_string(vertices) + " vertices (a facet needs 3)", n);
      }
      state = State::kLoopDone;
    } else if (state == State::kLoopDone && k == "endfacet") {
      state = State::kSolid;
      ++facets;
    } else {
      r.fail("unexpected " + shown(k) + " in an ASCII STL file", n);
    }
  }
  if (state != State::kOutside) r.fail("cut short: the ASCII STL file ends before endsolid");
  if (facets == 0) r.fail("has no triangles (the ASCII STL holds no facet)");
}

void check_stl(std::string_view bytes, const Reporter& r) {
  // As Assimp tells them apart: a binary STL is exactly 84 + 50 × N bytes (its header
  // may begin with "solid" too); an ASCII one begins with "solid".
  if (bytes.size() >= 84) {
    uint32_t facets;
    std::memcpy(&facets, bytes.data() + 80, 4);
    if (84 + static_cast<uint64_t>(facets) * 50 == bytes.size()) {
      check_binary_stl(bytes, facets, r);
      return;
    }
  }
  std::size_t start = 0;
  while (start < bytes.size() &&
         (is_blank(bytes[start]) || bytes[start] == '\n' || bytes[start] == '\r'))
    ++start;
  if (bytes.substr(start, 5) == "solid") {
    check_ascii_stl(bytes, r);
    return;
  }
  if (bytes.size() >= 84) {
    uint32_t facets;
    std::memcpy(&facets, bytes.data() + 80, 4);
    r.fail("not an STL file: a binary STL of " + std::to_string(facets) + " facets is " +
           std::to_string(84 + static_cast<uint64_t>(facets) * 50) + " bytes, this is " +
           std::to_string(bytes.size()) + " (cut short?), and it does not begin with \"solid\"");
  }
  r.fail("not an STL file (" + std::to_string(bytes.size()) +
         " bytes: shorter than a binary STL's header, and it does not begin with \"solid\")");
}

// ---- OBJ ------------------------------------------------------------------------------

// Assimp's OBJ reader takes a line's meaning from its first character, not its first
// word: "f1 9" is a face with index 9, a line beginning with a space is skipped, a "v" of
// 5 numbers adds no vertex (shifting every index after it), and a cstype section hides
// its lines (found by make fuzz). So the statements are refused unless they read alike
// both ways: each at the line's beginning, its keyword a whole word, a vertex of 3, 4 or
// 6 numbers, no free-form geometry.
void check_obj(std::string_view bytes, const Reporter& r) {
  uint64_t v = 0, vt = 0, vn = 0, faces = 0;
  if (bytes.substr(0, 3) == "\xEF\xBB\xBF") bytes.remove_prefix(3);  // a BOM, as Assimp skips it
  Lines lines(bytes, r);
  std::string_view line;
  // One index of a face, line or point: 1-based, or negative counting back from the last
  // one written; either way one that exists when the line is read.
  const auto check_index = [&](std::string_view token, uint64_t count, const char* what,
                               std::size_t n) {
    const std::optional<int64_t> i = to_integer(token);
    if (!i) r.fail(shown(token) + " is not an index", n);
    const bool ok =
        *i > 0 ? static_cast<uint64_t>(*i) <= count : *i < 0 && static_cast<uint64_t>(-*i) <= count;
    if (!ok) {
      r.fail(std::string(what) + " index " + std::to_string(*i) + " is not one of the " +
                 std::to_string(count) + " written before it",
             n);
    }
  };
  const auto numbers = [&](const std::vector<std::string_view>& w, std::size_t n) {
    std::vector<double> out;
    for (std::size_t i = 1; i < w.size(); ++i) {
      const std::optional<double> x = to_double(w[i]);
      if (!x) r.fail(shown(w[i]) + " is not a number", n);
      if (!std::isfinite(*x)) r.fail(std::string(w[0]) + " values must be finite", n);
      // Assimp counts a vertex's numbers by their first character (a digit, + or -), so
      // ".5" is no number to it, and the vertex is dropped (found by make fuzz: the
      // failure it then raises leaks Assimp's half-built meshes).
      const char lead = w[i].front();
      if ((lead < '0' || lead > '9') && lead != '-' && lead != '+') {
        r.fail(shown(w[i]) + " must begin with a digit or a sign (write 0.5, not .5)", n);
      }
      out.push_back(*x);
    }
    return out;
  };
  while (lines.next(line)) {
    const std::size_t n = lines.number();
    // Assimp joins a line ending in a backslash with the next; checking lines as they
    // are would then not be checking what Assimp reads.
    std::string_view body = line;
    while (!body.empty() && is_blank(body.back())) body.remove_suffix(1);
    if (!body.empty() && body.back() == '\\') {
      r.fail("a line continued with \\ is not supported", n);
    }
    if (body.empty() || body.front() == '#') continue;
    if (is_blank(body.front())) {
      r.fail("a statement not at the beginning of its line (Assimp skips such lines)", n);
    }
    const std::size_t comment = body.find('#');
    if (comment != std::string_view::npos &&
        (body.front() == 'f' || body.front() == 'l' || body.front() == 'p')) {
      r.fail("a comment after a face, line or point (Assimp 5.2 cannot read it)", n);
    }
    body = body.substr(0, comment);  // a comment ends the statement
    const std::vector<std::string_view> w = words(body);
    const std::string_view k = w[0];
    const char first = k.front();
    if (first == 'v') {
      if (k == "v") {
        const std::vector<double> x = numbers(w, n);
        if (x.size() != 3 && x.size() != 4 && x.size() != 6) {
          r.fail("v takes 3 numbers (x y z), 4 (x y z w) or 6 (x y z r g b), not " +
                     std::to_string(x.size()),
                 n);
        }
        const double weight = x.size() == 4 ? x[3] : 1.0;
        if (weight == 0.0) r.fail("a vertex of weight w = 0", n);
        for (int c = 0; c < 3; ++c) {
          if (!coordinate_ok(x[static_cast<std::size_t>(c)] / weight)) {
            r.fail(coordinate_problem(x[static_cast<std::size_t>(c)] / weight), n);
          }
        }
        ++v;
      } else if (k == "vt") {
        const std::size_t count = numbers(w, n).size();
        if (count != 2 && count != 3) r.fail("vt takes 2 or 3 numbers", n);
        ++vt;
      } else if (k == "vn") {
        if (numbers(w, n).size() != 3) r.fail("vn takes 3 numbers", n);
        ++vn;
      } else if (k != "vp") {
        r.fail("unknown statement " + shown(k) + " (Assimp would read it as v, vt or vn)", n);
      }
    } else if (first == 'f' || first == 'l' || first == 'p') {
      if (k.size() != 1) {
        r.fail("unknown statement " + shown(k) + " (Assimp would read it as " +
                   std::string(1, first) + ")",
               n);
      }
      const std::size_t min = first == 'f' ? 3 : first == 'l' ? 2 : 1;
      if (w.size() - 1 < min) {
        r.fail(std::string(first == 'f'   ? "a face"
                           : first == 'l' ? "a line"
                                          : "a point") +
                   " with " + std::to_string(w.size() - 1) + " vertices (at least " +
                   std::to_string(min) + ")",
               n);
      }
      for (std::size_t i = 1; i < w.size(); ++i) {
        // v, v/vt, v//vn or v/vt/vn
        const std::string_view ref = w[i];
        const std::size_t s1 = ref.find('/');
        check_index(ref.substr(0, s1), v, "vertex", n);
        if (s1 == std::string_view::npos) continue;
        const std::size_t s2 = ref.find('/', s1 + 1);
        const std::string_view t =
            ref.substr(s1 + 1, s2 == std::string_view::npos ? s2 : s2 - s1 - 1);
        // With normals but no texture coordinates Assimp reads v/x as v//x.
        if (!t.empty()) check_index(t, vt == 0 && vn > 0 ? 0 : vt, "texture coordinate", n);
        if (s2 != std::string_view::npos) {
          const std::string_view nn = ref.substr(s2 + 1);
          if (nn.find('/') != std::string_view::npos) {
            r.fail(shown(ref) + " is not a vertex reference", n);
          }
          check_index(nn, vn, "normal", n);
        }
      }
      if (first == 'f') ++faces;
    } else if (first == 'c' && k == "cstype") {
      r.fail("free-form geometry (cstype) is not read", n);
    }
    // Other statements (o, g, s, usemtl, mtllib, ...) carry no geometry.
  }
  if (faces == 0) r.fail("has no triangles (the OBJ file has no f line)");
}

}  // namespace

std::optional<MeshFormat> mesh_format_of(std::string_view file_name) {
  const std::size_t dot = file_name.rfind('.');
  if (dot == std::string_view::npos) return std::nullopt;
  std::string ext(file_name.substr(dot + 1));
  for (char& c : ext) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
  if (ext == "ply") return MeshFormat::kPly;
  if (ext == "stl") return MeshFormat::kStl;
  if (ext == "obj") return MeshFormat::kObj;
  return std::nullopt;
}

void check_mesh_bytes(std::string_view bytes, MeshFormat format, const std::string& name) {
  const Reporter r(name);
  if (bytes.empty()) r.fail("the file is empty");
  switch (format) {
    case MeshFormat::kPly:
      check_ply(bytes, r);
      return;
    case MeshFormat::kStl:
      check_stl(bytes, r);
      return;
    case MeshFormat::kObj:
      check_obj(bytes, r);
      return;
  }
}

std::string without_obj_material_libraries(std::string_view bytes) {
  std::string out(bytes);
  std::size_t at = 0;
  while (at < out.size()) {
    std::size_t start = at;
    while (start < out.size() && is_blank(out[start])) ++start;
    if (out.compare(start, 6, "mtllib") == 0) out[start] = '#';
    const std::size_t end = out.find('\n', at);
    if (end == std::string::npos) break;
    at = end + 1;
  }
  return out;
}

}  // namespace ostd::overlay

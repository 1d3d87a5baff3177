// Reading triangle meshes: PLY, STL, OFF, OBJ and glTF 2.0, each by a small parser of our own.
//
// Why not Assimp, which read them all before (issue 9; Assimp 5.2.5 as Debian 12 ships it): its
// PLY parser hangs on a header without end_header, fails an assertion (abort) on a body a line
// short or on one line, and reads past its buffer on a truncated binary body; its OFF reader
// allocates what the header claims before reading (10 GB for a 25-byte file); its OBJ reader
// needs about 27 bytes of memory per byte of file (2.2 GB for 10 million faces on 3 vertices); its
// glTF reader reads past a buffer view when an accessor's offset pushes it out (a heap overflow
// found by fuzzing), and when it declines a file named .glb, Assimp hands it to its other readers
// (a PLY named .glb hung). The parsers here check every count against the bytes the file holds
// before allocating, and every index and offset against what it refers to; they are faster than
// Assimp on every format and model measured (bench/bench_read.cpp; figures in the commits that
// added them).
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>
#include <string_view>
#include <vector>

#include "basrelief/io.h"

namespace basrelief {

namespace {

// Indices are stored as int (types.h); counts beyond it cannot be represented.
constexpr std::uint64_t kMaxCount = static_cast<std::uint64_t>(std::numeric_limits<int>::max());

// What a parser hands over: vertex coordinates and triangles, indices already checked against
// the vertex count (PLY, OFF) or not yet (OBJ may refer forward; finish() checks every one).
struct Soup {
  std::vector<double> xyz;        // 3 per vertex
  std::vector<std::int32_t> tri;  // 3 per triangle
  std::size_t polygons = 0;       // faces read, before triangulation and cleaning
  [[nodiscard]] std::size_t vertex_count() const { return xyz.size() / 3; }
};

class Reader {
 public:
  explicit Reader(std::string path) : path_(std::move(path)) {}
  [[noreturn]] void io(const std::string& what) const {
    throw IOError("cannot read '" + path_ + "': " + what);
  }
  [[noreturn]] void input(const std::string& what) const {
    throw InvalidInputError("'" + path_ + "' " + what);
  }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::string first_line(std::string s) {
  const auto nl = s.find_first_of("\r\n");
  if (nl != std::string::npos) s.resize(nl);
  return s;
}

std::string shown(std::string_view token) {
  std::string s(token.substr(0, 40));
  for (char& c : s)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) c = '?';
  return "'" + s + (token.size() > 40 ? "...'" : "'");
}

std::string read_whole_file(const Reader& r) {
  std::ifstream in(r.path(), std::ios::binary);
  if (!in) r.io("cannot open it");
  std::error_code ec;
  const auto size = std::filesystem::file_size(r.path(), ec);
  if (ec) r.io("cannot tell its size");
  std::string bytes;
  bytes.resize(static_cast<std::size_t>(size));
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size) r.io("read error");
  return bytes;
}

// A value read from a file, for a message: integers as such (a cast of a huge double would be
// undefined), others as %g.
std::string number_text(double v) {
  if (std::abs(v) < 1e15 && v == std::floor(v)) return std::to_string(static_cast<long long>(v));
  char text[32];
  std::snprintf(text, sizeof text, "%g", v);
  return text;
}

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

// Whitespace-separated tokens over a buffer, counting lines for the messages.
class Tokens {
 public:
  Tokens(const char* begin, const char* end, int line = 1) : p_(begin), end_(end), line_(line) {}
  // The next token; empty at the end of the buffer.
  std::string_view next() {
    skip_space();
    const char* start = p_;
    while (p_ < end_ && !is_space(*p_)) ++p_;
    return {start, static_cast<std::size_t>(p_ - start)};
  }
  void skip_space() {
    while (p_ < end_ && is_space(*p_)) {
      if (*p_ == '\n') ++line_;
      ++p_;
    }
  }
  // Skips the rest of the current line, including its end.
  void skip_line() {
    while (p_ < end_ && *p_ != '\n') ++p_;
    if (p_ < end_) {
      ++p_;
      ++line_;
    }
  }
  // Next token on the current line only; empty at the end of the line.
  std::string_view next_on_line() {
    while (p_ < end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\r' || *p_ == '\f' || *p_ == '\v'))
      ++p_;
    if (p_ < end_ && *p_ == '\n') return {};
    return next();
  }
  [[nodiscard]] bool at_end() const { return p_ >= end_; }
  [[nodiscard]] int line() const { return line_; }
  [[nodiscard]] std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }
  [[nodiscard]] const char* position() const { return p_; }

 private:
  const char* p_;
  const char* end_;
  int line_;
};

bool parse_number(std::string_view t, double& value) {
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  // Fast path (Clinger): up to 15 significant digits and a power of ten up to 22 are both exact
  // doubles, so one multiplication or division rounds correctly. Most numbers in mesh files are
  // like that; from_chars alone made ASCII STL slower to read than Assimp's (inexact) parser.
  const char* p = t.data();
  const char* const end = p + t.size();
  const bool negative = p < end && *p == '-';
  if (negative) ++p;
  std::uint64_t mantissa = 0;
  int digits = 0, exponent = 0;
  bool any = false, exact = true;
  auto digit = [&](bool fraction) {
    any = true;
    const int d = *p++ - '0';
    if (mantissa == 0 && d == 0) {
      exponent -= fraction;
      return;
    }
    if (++digits > 15) exact = false;
    mantissa = mantissa * 10 + static_cast<std::uint64_t>(d);
    exponent -= fraction;
  };
  while (p < end && *p >= '0' && *p <= '9' && exact) digit(false);
  if (p < end && *p == '.') {
    ++p;
    while (p < end && *p >= '0' && *p <= '9' && exact) digit(true);
  }
  if (exact && any && p < end && (*p == 'e' || *p == 'E')) {
    ++p;
    const bool minus = p < end && *p == '-';
    if (p < end && (*p == '-' || *p == '+')) ++p;
    int e = 0;
    bool e_digits = false;
    while (p < end && *p >= '0' && *p <= '9' && e < 1000) {
      e = e * 10 + (*p++ - '0');
      e_digits = true;
    }
    exact = e_digits;
    exponent += minus ? -e : e;
  }
  if (exact && any && p == end && exponent >= -22 && exponent <= 22) {
    static constexpr double kPowers[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                         1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                         1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
    double v = static_cast<double>(mantissa);
    v = exponent < 0 ? v / kPowers[-exponent] : v * kPowers[exponent];
    value = negative ? -v : v;
    return true;
  }
  const auto [stop, ec] = std::from_chars(t.data(), t.data() + t.size(), value);
  return ec == std::errc() && stop == t.data() + t.size() && !t.empty();
}

bool parse_integer(std::string_view t, std::int64_t& value) {
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), value);
  if (ec == std::errc() && end == t.data() + t.size() && !t.empty()) return true;
  // Some writers print integers as "3.0".
  double d = 0;
  if (!parse_number(t, d) || !(std::abs(d) < 9e15) || d != std::floor(d)) return false;
  value = static_cast<std::int64_t>(d);
  return true;
}

// Triangulates one polygon of n corners (indices into soup.xyz, already in range when
// `known` is true) into soup.tri. Quads are split along the diagonal that keeps both halves
// facing the same way (a concave quad has only one such); larger polygons as a fan from the
// first corner, exact for convex ones.
void add_polygon(Soup& soup, const std::int32_t* corners, std::size_t n, bool known) {
  ++soup.polygons;
  if (n < 3) return;
  if (n == 4 && known) {
    auto at = [&](int k) {
      const double* p = &soup.xyz[3 * static_cast<std::size_t>(corners[k])];
      return Eigen::Vector3d(p[0], p[1], p[2]);
    };
    const Eigen::Vector3d a = at(0), b = at(1), c = at(2), d = at(3);
    const Eigen::Vector3d n1 = (b - a).cross(c - a), n2 = (c - a).cross(d - a);
    if (n1.dot(n2) < 0) {  // reflex at b or d: split along b-d instead
      for (int k : {1, 2, 3, 1, 3, 0}) soup.tri.push_back(corners[k]);
      return;
    }
  }
  for (std::size_t k = 1; k + 1 < n; ++k) {
    soup.tri.push_back(corners[0]);
    soup.tri.push_back(corners[k]);
    soup.tri.push_back(corners[k + 1]);
  }
}

// ---------------------------------------------------------------------------------------------
// PLY (ASCII, binary little- and big-endian): the vertex element's x, y, z and the face
// element's vertex_indices (or vertex_index) list; every other element and property skipped.

enum class PlyType { I8, U8, I16, U16, I32, U32, F32, F64 };

bool ply_type(std::string_view name, PlyType& type) {
  static const std::pair<std::string_view, PlyType> kNames[] = {
      {"char", PlyType::I8},    {"int8", PlyType::I8},     {"uchar", PlyType::U8},
      {"uint8", PlyType::U8},   {"short", PlyType::I16},   {"int16", PlyType::I16},
      {"ushort", PlyType::U16}, {"uint16", PlyType::U16},  {"int", PlyType::I32},
      {"int32", PlyType::I32},  {"uint", PlyType::U32},    {"uint32", PlyType::U32},
      {"float", PlyType::F32},  {"float32", PlyType::F32}, {"double", PlyType::F64},
      {"float64", PlyType::F64}};
  for (const auto& [n, t] : kNames)
    if (n == name) {
      type = t;
      return true;
    }
  return false;
}

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::I8:
    case PlyType::U8:
      return 1;
    case PlyType::I16:
    case PlyType::U16:
      return 2;
    case PlyType::I32:
    case PlyType::U32:
    case PlyType::F32:
      return 4;
    case PlyType::F64:
      return 8;
  }
  return 1;
}

bool ply_is_integer(PlyType t) { return t != PlyType::F32 && t != PlyType::F64; }

struct PlyProperty {
  std::string name;
  bool list = false;
  PlyType count_type = PlyType::U8;
  PlyType type = PlyType::F32;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

// Binary values, bounds-checked.
class Bytes {
 public:
  Bytes(const Reader& r, const char* begin, const char* end, bool big_endian)
      : r_(r),
        p_(begin),
        end_(end),
        swap_(big_endian != (std::endian::native == std::endian::big)) {}
  template <class T>
  T raw() {
    if (static_cast<std::size_t>(end_ - p_) < sizeof(T)) r_.io("the file is truncated");
    std::array<char, sizeof(T)> b;
    std::memcpy(b.data(), p_, sizeof(T));
    p_ += sizeof(T);
    if (swap_) std::reverse(b.begin(), b.end());
    return std::bit_cast<T>(b);
  }
  double value(PlyType t) {
    switch (t) {
      case PlyType::I8:
        return raw<std::int8_t>();
      case PlyType::U8:
        return raw<std::uint8_t>();
      case PlyType::I16:
        return raw<std::int16_t>();
      case PlyType::U16:
        return raw<std::uint16_t>();
      case PlyType::I32:
        return raw<std::int32_t>();
      case PlyType::U32:
        return raw<std::uint32_t>();
      case PlyType::F32:
        return raw<float>();
      case PlyType::F64:
        return raw<double>();
    }
    return 0;
  }
  void skip(std::uint64_t n) {
    if (static_cast<std::uint64_t>(end_ - p_) < n) r_.io("the file is truncated");
    p_ += n;
  }
  [[nodiscard]] std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }

 private:
  const Reader& r_;
  const char* p_;
  const char* end_;
  bool swap_;
};

Soup read_ply(const Reader& r, const std::string& bytes) {
  // The header: text lines up to "end_header".
  if (bytes.compare(0, 3, "ply") != 0 || bytes.size() < 4 || (bytes[3] != '\n' && bytes[3] != '\r'))
    r.io("not a PLY file (it does not start with 'ply')");
  enum class Format { Ascii, Little, Big } format = Format::Ascii;
  bool have_format = false;
  std::vector<PlyElement> elements;
  Tokens header(bytes.data() + 3, bytes.data() + bytes.size());
  for (;;) {
    const std::string_view key = header.next();
    if (key.empty()) r.io("the PLY header has no end_header");
    const int line = header.line();
    auto bad = [&](const std::string& what) {
      r.io("PLY header line " + std::to_string(line) + ": " + what);
    };
    if (key == "end_header") {
      header.skip_line();
      break;
    }
    if (key == "comment" || key == "obj_info") {
      header.skip_line();
    } else if (key == "format") {
      const std::string_view f = header.next_on_line();
      if (f == "ascii")
        format = Format::Ascii;
      else if (f == "binary_little_endian")
        format = Format::Little;
      else if (f == "binary_big_endian")
        format = Format::Big;
      else
        bad("unknown format " + shown(f));
      have_format = true;
      header.skip_line();
    } else if (key == "element") {
      PlyElement e;
      e.name = std::string(header.next_on_line());
      std::int64_t count = -1;
      if (e.name.empty() || !parse_integer(header.next_on_line(), count) || count < 0)
        bad("an element needs a name and a count");
      e.count = static_cast<std::uint64_t>(count);
      elements.push_back(std::move(e));
      header.skip_line();
    } else if (key == "property") {
      if (elements.empty()) bad("a property before any element");
      PlyProperty p;
      std::string_view t = header.next_on_line();
      if (t == "list") {
        p.list = true;
        if (!ply_type(header.next_on_line(), p.count_type) || !ply_is_integer(p.count_type))
          bad("a list's count must have an integer type");
        t = header.next_on_line();
      }
      if (!ply_type(t, p.type)) bad("unknown property type " + shown(t));
      p.name = std::string(header.next_on_line());
      if (p.name.empty()) bad("a property without a name");
      elements.back().properties.push_back(std::move(p));
      header.skip_line();
    } else {
      bad("unknown keyword " + shown(key));
    }
  }
  const std::size_t body = static_cast<std::size_t>(header.position() - bytes.data());
  const int body_line = header.line();
  if (!have_format) r.io("the PLY header has no format line");

  Soup soup;
  const PlyElement* vertex = nullptr;
  for (const PlyElement& e : elements)
    if (e.name == "vertex") vertex = &e;
  if (!vertex) r.input("has no vertices (no 'vertex' element)");
  if (vertex->count > kMaxCount)
    r.input("has too many vertices (" + std::to_string(vertex->count) + ")");
  const std::size_t nv = static_cast<std::size_t>(vertex->count);
  int axis_of[3] = {-1, -1, -1};
  for (std::size_t k = 0; k < vertex->properties.size(); ++k) {
    const PlyProperty& p = vertex->properties[k];
    for (int a = 0; a < 3; ++a)
      if (!p.list && p.name == std::string(1, static_cast<char>('x' + a)))
        axis_of[a] = static_cast<int>(k);
  }
  if (axis_of[0] < 0 || axis_of[1] < 0 || axis_of[2] < 0)
    r.input("has no x, y, z vertex properties");

  // Every instance takes at least this many bytes, so a count the file cannot hold is refused
  // before anything is allocated for it.
  const std::size_t body_size = bytes.size() - body;
  for (const PlyElement& e : elements) {
    std::size_t least = 0;
    for (const PlyProperty& p : e.properties)
      least += format == Format::Ascii ? 2 : ply_size(p.list ? p.count_type : p.type);
    if (least > 0 && e.count > body_size / least + 1)
      r.io("the file is truncated: its header promises " + std::to_string(e.count) + " " + e.name +
           " elements, more than its " + std::to_string(body_size) + " bytes can hold");
  }
  soup.xyz.reserve(3 * nv);

  std::vector<std::int32_t> corners;
  auto face_list = [](const PlyElement& e) {
    for (std::size_t k = 0; k < e.properties.size(); ++k)
      if (e.properties[k].list &&
          (e.properties[k].name == "vertex_indices" || e.properties[k].name == "vertex_index"))
        return static_cast<int>(k);
    return -1;
  };
  auto add_corner = [&](double index) {
    if (!(index >= 0 && index < static_cast<double>(nv)) || index != std::floor(index))
      r.input("has a face with vertex index " + number_text(index) + ", outside 0.." +
              std::to_string(static_cast<long long>(nv) - 1));
    corners.push_back(static_cast<std::int32_t>(index));
  };
  // Faces may come before the vertices in the file; they are triangulated (which looks at
  // positions for quads) only once every element has been read.
  std::vector<std::int32_t> face_corners;
  std::vector<std::uint32_t> face_sizes;
  auto end_face = [&]() {
    face_sizes.push_back(static_cast<std::uint32_t>(corners.size()));
    face_corners.insert(face_corners.end(), corners.begin(), corners.end());
    corners.clear();
  };

  if (format == Format::Ascii) {
    Tokens t(bytes.data() + body, bytes.data() + bytes.size(), body_line);
    auto number = [&](const char* what) {
      const std::string_view s = t.next();
      double v = 0;
      if (s.empty())
        r.io("the file is truncated (it ends inside the " + std::string(what) + " elements)");
      if (!parse_number(s, v))
        r.io("line " + std::to_string(t.line()) + ": " + shown(s) + " is not a number");
      return v;
    };
    auto count = [&](const char* what) {
      const double v = number(what);
      if (!(v >= 0) || v != std::floor(v) || v > static_cast<double>(t.remaining()))
        r.io("a list of " + number_text(v) + " entries in the " + std::string(what) +
             " elements is impossible here");
      return static_cast<std::uint64_t>(v);
    };
    for (const PlyElement& e : elements) {
      if (e.properties.empty()) continue;  // takes no bytes, however many it claims
      const bool is_vertex = &e == vertex;
      const int list = e.name == "face" ? face_list(e) : -1;
      for (std::uint64_t i = 0; i < e.count; ++i) {
        double xyz[3] = {0, 0, 0};
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (p.list) {
            const std::uint64_t n = count(e.name.c_str());
            for (std::uint64_t j = 0; j < n; ++j) {
              const double v = number(e.name.c_str());
              if (static_cast<int>(k) == list) add_corner(v);
            }
            if (static_cast<int>(k) == list) end_face();
          } else {
            const double v = number(e.name.c_str());
            if (is_vertex)
              for (int a = 0; a < 3; ++a)
                if (axis_of[a] == static_cast<int>(k)) xyz[a] = v;
          }
        }
        if (is_vertex) soup.xyz.insert(soup.xyz.end(), xyz, xyz + 3);
      }
    }
  } else {
    Bytes b(r, bytes.data() + body, bytes.data() + bytes.size(), format == Format::Big);
    for (const PlyElement& e : elements) {
      if (e.properties.empty()) continue;  // takes no bytes, however many it claims
      const bool is_vertex = &e == vertex;
      const int list = e.name == "face" ? face_list(e) : -1;
      for (std::uint64_t i = 0; i < e.count; ++i) {
        double xyz[3] = {0, 0, 0};
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (p.list) {
            const double n = b.value(p.count_type);
            if (!(n >= 0)) r.io("a list with a negative count in the " + e.name + " elements");
            const auto count = static_cast<std::uint64_t>(n);
            if (static_cast<int>(k) != list) {
              b.skip(count * ply_size(p.type));
              continue;
            }
            if (count * ply_size(p.type) > b.remaining()) r.io("the file is truncated");
            for (std::uint64_t j = 0; j < count; ++j) add_corner(b.value(p.type));
            end_face();
          } else if (is_vertex) {
            const double v = b.value(p.type);
            for (int a = 0; a < 3; ++a)
              if (axis_of[a] == static_cast<int>(k)) xyz[a] = v;
          } else {
            b.skip(ply_size(p.type));
          }
        }
        if (is_vertex) soup.xyz.insert(soup.xyz.end(), xyz, xyz + 3);
      }
    }
  }
  soup.tri.reserve(face_corners.size());
  std::size_t at = 0;
  for (const std::uint32_t n : face_sizes) {
    add_polygon(soup, face_corners.data() + at, n, true);
    at += n;
  }
  return soup;
}

// ---------------------------------------------------------------------------------------------
// STL: binary (80-byte header, count, 50 bytes a facet) or ASCII (solid ... endsolid).

Soup read_stl(const Reader& r, const std::string& bytes) {
  Soup soup;
  const std::size_t size = bytes.size();
  std::uint32_t count = 0;
  if (size >= 84)
    count = Bytes(r, bytes.data() + 80, bytes.data() + 84, false).raw<std::uint32_t>();
  const bool exact_binary = size >= 84 && 84 + 50 * static_cast<std::uint64_t>(count) == size;
  std::size_t lead = 0;
  while (lead < size && is_space(bytes[lead])) ++lead;
  // Binary files whose 80-byte header happens to start with "solid" hold bytes text does not.
  const bool texty = std::none_of(
      bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(std::min<std::size_t>(size, 512)),
      [](char c) { return c == 0 || static_cast<unsigned char>(c) >= 0x80; });
  const bool ascii = !exact_binary && texty && bytes.compare(lead, 5, "solid") == 0;

  if (!ascii) {
    if (size < 84) r.io("too short to be an STL file (" + std::to_string(size) + " bytes)");
    if (84 + 50 * static_cast<std::uint64_t>(count) > size)
      r.io("the file is truncated: its header promises " + std::to_string(count) +
           " triangles, more than its " + std::to_string(size) + " bytes hold");
    Bytes b(r, bytes.data() + 84, bytes.data() + size, false);
    soup.xyz.reserve(9 * static_cast<std::size_t>(count));
    soup.tri.reserve(3 * static_cast<std::size_t>(count));
    for (std::uint32_t f = 0; f < count; ++f) {
      b.skip(12);  // the facet normal: recomputed from the vertices
      for (int k = 0; k < 9; ++k) soup.xyz.push_back(b.raw<float>());
      b.skip(2);
      for (int k = 0; k < 3; ++k) soup.tri.push_back(static_cast<std::int32_t>(3 * f + k));
    }
    if (soup.vertex_count() > kMaxCount) r.input("has too many triangles");
    soup.polygons = count;
    return soup;
  }

  Tokens t(bytes.data(), bytes.data() + size);
  auto fail = [&](const std::string& what) {
    r.io("ASCII STL line " + std::to_string(t.line()) + ": " + what);
  };
  auto expect = [&](std::string_view word) {
    const std::string_view s = t.next();
    if (s != word)
      fail("expected '" + std::string(word) + "', found " +
           (s.empty() ? "the end of the file" : shown(s)));
  };
  std::vector<std::int32_t> corners;
  bool in_solid = false;
  for (;;) {
    const std::string_view key = t.next();
    if (key.empty()) break;
    if (key == "solid") {
      t.skip_line();  // the solid's name
      in_solid = true;
    } else if (key == "endsolid") {
      t.skip_line();
      in_solid = false;
    } else if (key == "facet" && in_solid) {
      expect("normal");
      for (int k = 0; k < 3; ++k) t.next();  // recomputed from the vertices
      expect("outer");
      expect("loop");
      corners.clear();
      for (;;) {
        const std::string_view v = t.next();
        if (v == "endloop") break;
        if (v != "vertex")
          fail("expected 'vertex' or 'endloop', found " +
               (v.empty() ? std::string("the end of the file") : shown(v)));
        for (int k = 0; k < 3; ++k) {
          const std::string_view s = t.next();
          double x = 0;
          if (!parse_number(s, x)) fail(shown(s) + " is not a number");
          soup.xyz.push_back(x);
        }
        if (soup.vertex_count() > kMaxCount) r.input("has too many vertices");
        corners.push_back(static_cast<std::int32_t>(soup.vertex_count() - 1));
      }
      expect("endfacet");
      add_polygon(soup, corners.data(), corners.size(), true);
    } else {
      fail("unexpected " + shown(key));
    }
  }
  return soup;
}

// ---------------------------------------------------------------------------------------------
// OFF (also COFF, NOFF, CNOFF, STOFF...): counts, then one vertex per line (extra values such as
// colours or normals ignored), then faces "n i_1 ... i_n [colour]", 0-based.

Soup read_off(const Reader& r, const std::string& bytes) {
  Tokens t(bytes.data(), bytes.data() + bytes.size());
  auto skip_comments = [&]() {
    for (;;) {
      t.skip_space();
      if (t.at_end() || *t.position() != '#') return;
      t.skip_line();
    }
  };
  skip_comments();
  const std::string_view magic = t.next();
  if (magic.size() < 3 || magic.substr(magic.size() - 3) != "OFF" ||
      magic.find_first_not_of("CNSTOF") != std::string_view::npos)
    r.io("not an OFF file (it does not start with OFF)");
  auto integer = [&](const char* what) {
    skip_comments();
    const std::string_view s = t.next();
    std::int64_t v = 0;
    if (s.empty()) r.io(std::string("the file is truncated (it ends before ") + what + ")");
    if (!parse_integer(s, v))
      r.io("line " + std::to_string(t.line()) + ": " + shown(s) + " is not an integer");
    return v;
  };
  const std::int64_t nv = integer("the vertex count"), nf = integer("the face count");
  t.next_on_line();  // the edge count, which some writers leave out
  // A vertex line is at least 6 bytes ("0 0 0\n"), a face line at least 2; refuse counts the
  // file cannot hold before allocating anything for them.
  if (nv < 0 || nf < 0) r.io("negative vertex or face count");
  if (static_cast<std::uint64_t>(nv) > t.remaining() / 6 + 1 ||
      static_cast<std::uint64_t>(nv) > kMaxCount)
    r.io("the file is truncated: its header promises " + std::to_string(nv) +
         " vertices, more than its " + std::to_string(bytes.size()) + " bytes hold");
  if (static_cast<std::uint64_t>(nf) > t.remaining() / 2 + 1)
    r.io("the file is truncated: its header promises " + std::to_string(nf) +
         " faces, more than its " + std::to_string(bytes.size()) + " bytes hold");
  Soup soup;
  soup.xyz.reserve(3 * static_cast<std::size_t>(nv));
  t.skip_line();
  for (std::int64_t v = 0; v < nv; ++v) {
    skip_comments();
    for (int k = 0; k < 3; ++k) {
      const std::string_view s = t.next_on_line();
      double x = 0;
      if (s.empty())
        r.io(t.at_end() ? "the file is truncated"
                        : "line " + std::to_string(t.line()) + ": a vertex needs x y z");
      if (!parse_number(s, x))
        r.io("line " + std::to_string(t.line()) + ": " + shown(s) + " is not a number");
      soup.xyz.push_back(x);
    }
    t.skip_line();
  }
  std::vector<std::int32_t> corners;
  for (std::int64_t f = 0; f < nf; ++f) {
    const std::int64_t n = integer("the last face");
    if (n < 0 || static_cast<std::uint64_t>(n) > t.remaining())
      r.io("line " + std::to_string(t.line()) + ": a face of " + std::to_string(n) +
           " corners is impossible here");
    corners.clear();
    for (std::int64_t k = 0; k < n; ++k) {
      const std::int64_t i = integer("the last face");
      if (i < 0 || i >= nv)
        r.input("has a face with vertex index " + std::to_string(i) + ", outside 0.." +
                std::to_string(nv - 1));
      corners.push_back(static_cast<std::int32_t>(i));
    }
    t.skip_line();  // a face colour
    add_polygon(soup, corners.data(), corners.size(), true);
  }
  return soup;
}

// ---------------------------------------------------------------------------------------------
// OBJ: "v x y z" and "f v1[/vt][/vn] ..." (1-based, or negative = relative to the last vertex);
// everything else (normals, texture coordinates, groups, materials, lines) ignored.

Soup read_obj(const Reader& r, const std::string& bytes) {
  Soup soup;
  Tokens t(bytes.data(), bytes.data() + bytes.size());
  std::vector<std::int32_t> corners;
  bool forward = false;  // a face referred to a vertex not read yet
  while (!t.at_end()) {
    const std::string_view key = t.next_on_line();
    if (key == "v") {
      for (int k = 0; k < 3; ++k) {
        const std::string_view s = t.next_on_line();
        double x = 0;
        if (!parse_number(s, x))
          r.io("line " + std::to_string(t.line()) + ": " +
               (s.empty() ? std::string("a vertex needs x y z") : shown(s) + " is not a number"));
        soup.xyz.push_back(x);
      }
      if (soup.vertex_count() > kMaxCount) r.input("has too many vertices");
    } else if (key == "f") {
      corners.clear();
      const auto nv = static_cast<std::int64_t>(soup.vertex_count());
      for (;;) {
        std::string_view s = t.next_on_line();
        if (s == "\\") {  // line continuation
          t.skip_line();
          continue;
        }
        if (s.empty()) break;
        s = s.substr(0, s.find('/'));
        std::int64_t i = 0;
        if (!parse_integer(s, i) || i == 0)
          r.io("line " + std::to_string(t.line()) + ": " + shown(s) + " is not a vertex number");
        if (i < 0) i += nv + 1;
        if (i < 1 || i > static_cast<std::int64_t>(kMaxCount))
          r.input("has a face (line " + std::to_string(t.line()) + ") referring to vertex " +
                  std::to_string(i) + " of " + std::to_string(nv));
        forward = forward || i > nv;
        corners.push_back(static_cast<std::int32_t>(i - 1));
      }
      add_polygon(
          soup, corners.data(), corners.size(),
          std::all_of(corners.begin(), corners.end(), [&](std::int32_t c) { return c < nv; }));
    }
    t.skip_line();
  }
  (void)forward;  // checked with every other index in finish()
  return soup;
}

// ---------------------------------------------------------------------------------------------
// glTF 2.0 (.gltf JSON, .glb binary container): the triangles of the default scene's meshes,
// placed by their nodes' transforms. Buffers: the GLB's binary chunk, base64 data URIs, or
// regular files beside the .gltf. Every index, offset, length and count is checked against what
// it refers to before use.

using Json = nlohmann::json;

// The JSON's nesting, counted without parsing: deep nesting is refused before the parser (and
// the destruction of its result) recurses into it.
std::size_t json_depth(std::string_view text) {
  std::size_t depth = 0, deepest = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\')
        ++i;
      else if (c == '"')
        in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return deepest;
}

class Gltf {
 public:
  Gltf(const Reader& r, const std::string& bytes) : r_(r), bytes_(bytes.size()) {
    std::string_view json_text = bytes;
    if (lower_extension(r.path()) == ".glb") json_text = split_glb(bytes);
    if (json_depth(json_text) > 64) r.io("the glTF JSON is nested too deeply");
    try {
      json_ = Json::parse(json_text.begin(), json_text.end());
    } catch (const Json::exception& e) {
      r.io(std::string("not valid glTF JSON (") + first_line(e.what()) + ")");
    }
    if (!json_.is_object()) r.io("not valid glTF (the JSON is not an object)");
    const Json* asset = member(json_, "asset");
    const Json* version = asset ? member(*asset, "version") : nullptr;
    if (!version || !version->is_string() || version->get<std::string>().rfind("2.", 0) != 0)
      r.io("not glTF 2.0 (asset.version)");
    for (const char* ext : {"extensionsRequired"})
      if (const Json* required = member(json_, ext); required && !required->empty())
        r.io("needs glTF extensions basrelief does not read (" + first_line(required->dump()) +
             ")");
  }

  Soup read() {
    Soup soup;
    const Json& nodes = array("nodes");
    std::vector<std::uint8_t> visited(nodes.size(), 0);
    std::vector<std::pair<std::size_t, Eigen::Matrix4d>> stack;  // node, parent's transform
    const Json& scenes = array("scenes");
    if (!scenes.empty()) {
      const std::size_t s =
          member(json_, "scene") ? index(json_["scene"], scenes.size(), "scene") : 0;
      for (const Json& n : array_of(scenes[s], "nodes"))
        stack.emplace_back(index(n, nodes.size(), "scene node"), Eigen::Matrix4d::Identity());
    } else {
      // No scene: every node no other node has as a child.
      std::vector<std::uint8_t> child(nodes.size(), 0);
      for (const Json& node : nodes)
        for (const Json& c : array_of(node, "children")) child[index(c, nodes.size(), "child")] = 1;
      for (std::size_t n = 0; n < nodes.size(); ++n)
        if (!child[n]) stack.emplace_back(n, Eigen::Matrix4d::Identity());
    }
    while (!stack.empty()) {
      const auto [n, parent] = stack.back();
      stack.pop_back();
      if (visited[n])
        r_.io("the glTF node hierarchy is not a tree (node " + std::to_string(n) + ")");
      visited[n] = 1;
      const Json& node = nodes[n];
      const Eigen::Matrix4d world = parent * local_transform(node);
      if (const Json* mesh = member(node, "mesh"))
        add_mesh(soup, index(*mesh, array("meshes").size(), "mesh"), world);
      for (const Json& c : array_of(node, "children"))
        stack.emplace_back(index(c, nodes.size(), "child node"), world);
    }
    return soup;
  }

 private:
  // The GLB container: a 12-byte header, a JSON chunk, optionally a binary chunk.
  std::string_view split_glb(const std::string& bytes) {
    Bytes b(r_, bytes.data(), bytes.data() + bytes.size(), false);
    if (bytes.size() < 20 || bytes.compare(0, 4, "glTF") != 0)
      r_.io("not a binary glTF file (no 'glTF' signature)");
    b.skip(4);
    if (b.raw<std::uint32_t>() != 2) r_.io("not glTF 2.0 (GLB version)");
    const std::uint32_t total = b.raw<std::uint32_t>();
    if (total > bytes.size())
      r_.io("the file is truncated (its header says " + std::to_string(total) + " bytes)");
    std::string_view json;
    std::size_t at = 12;
    while (at + 8 <= total) {
      Bytes chunk(r_, bytes.data() + at, bytes.data() + total, false);
      const std::uint32_t length = chunk.raw<std::uint32_t>(), type = chunk.raw<std::uint32_t>();
      if (length > total - at - 8) r_.io("a GLB chunk runs past the end of the file");
      const std::string_view data(bytes.data() + at + 8, length);
      if (type == 0x4E4F534A && json.empty() && at == 12)
        json = data;  // "JSON"
      else if (type == 0x004E4942 && bin_.empty() && !json.empty())
        bin_ = data;  // "BIN\0"
      at += 8 + static_cast<std::size_t>(length);
    }
    if (json.empty()) r_.io("a GLB file without its JSON chunk");
    return json;
  }

  static const Json* member(const Json& object, const char* key) {
    if (!object.is_object()) return nullptr;
    const auto it = object.find(key);
    return it == object.end() ? nullptr : &*it;
  }
  const Json& array(const char* key) const {
    static const Json kEmpty = Json::array();
    const Json* a = member(json_, key);
    if (!a) return kEmpty;
    if (!a->is_array()) r_.io(std::string("glTF '") + key + "' is not an array");
    return *a;
  }
  const Json& array_of(const Json& object, const char* key) const {
    static const Json kEmpty = Json::array();
    const Json* a = member(object, key);
    if (!a) return kEmpty;
    if (!a->is_array()) r_.io(std::string("glTF '") + key + "' is not an array");
    return *a;
  }
  std::size_t index(const Json& v, std::size_t size, const char* what) const {
    if (!v.is_number_unsigned() || v.get<std::uint64_t>() >= size)
      r_.io(std::string("a glTF ") + what + " index out of range (" + first_line(v.dump()) +
            " of " + std::to_string(size) + ")");
    return static_cast<std::size_t>(v.get<std::uint64_t>());
  }
  std::uint64_t count(const Json& object, const char* key, std::uint64_t fallback) const {
    const Json* v = member(object, key);
    if (!v) return fallback;
    if (!v->is_number_unsigned() || v->get<std::uint64_t>() > (std::uint64_t{1} << 40))
      r_.io(std::string("glTF '") + key + "' is not a count (" + first_line(v->dump()) + ")");
    return v->get<std::uint64_t>();
  }
  std::vector<double> numbers(const Json& object, const char* key, std::size_t n) const {
    const Json* v = member(object, key);
    if (!v) return {};
    if (!v->is_array() || v->size() != n)
      r_.io(std::string("glTF '") + key + "' needs " + std::to_string(n) + " numbers");
    std::vector<double> out;
    for (const Json& x : *v) {
      if (!x.is_number() || !std::isfinite(x.get<double>()))
        r_.io(std::string("glTF '") + key + "' holds a non-number");
      out.push_back(x.get<double>());
    }
    return out;
  }

  Eigen::Matrix4d local_transform(const Json& node) const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    if (const std::vector<double> matrix = numbers(node, "matrix", 16); !matrix.empty()) {
      for (int k = 0; k < 16; ++k)
        m(k % 4, k / 4) = matrix[static_cast<std::size_t>(k)];  // column-major
      return m;
    }
    const std::vector<double> t = numbers(node, "translation", 3), q = numbers(node, "rotation", 4),
                              s = numbers(node, "scale", 3);
    if (!s.empty()) m.topLeftCorner<3, 3>() = Eigen::Vector3d(s[0], s[1], s[2]).asDiagonal();
    if (!q.empty()) {
      Eigen::Quaterniond rotation(q[3], q[0], q[1], q[2]);  // glTF: x, y, z, w
      if (!(rotation.norm() > 0)) r_.io("a glTF node rotation of zero length");
      m.topLeftCorner<3, 3>() = rotation.normalized().toRotationMatrix() * m.topLeftCorner<3, 3>();
    }
    if (!t.empty()) m.topRightCorner<3, 1>() = Eigen::Vector3d(t[0], t[1], t[2]);
    return m;
  }

  // The bytes of buffer b, loaded once.
  std::string_view buffer(std::size_t b) {
    const Json& buffers = array("buffers");
    if (b >= buffers.size()) r_.io("a glTF buffer index out of range");
    if (loaded_.empty()) loaded_.resize(buffers.size());
    if (loaded_[b]) return *loaded_[b];
    const Json& spec = buffers[b];
    const std::uint64_t length = count(spec, "byteLength", 0);
    std::string data;
    const Json* uri = member(spec, "uri");
    if (!uri) {
      if (b != 0 || bin_.empty()) r_.io("a glTF buffer without data (no uri, no GLB binary chunk)");
      data = std::string(bin_);
    } else {
      if (!uri->is_string()) r_.io("a glTF buffer uri is not a string");
      data = load_uri(uri->get<std::string>(), length);
    }
    if (data.size() < length)
      r_.io("a glTF buffer holds " + std::to_string(data.size()) +
            " bytes, less than its byteLength " + std::to_string(length));
    data.resize(static_cast<std::size_t>(length));
    if (uri) bytes_ += data.size();
    loaded_[b] = std::move(data);
    return *loaded_[b];
  }

  std::string load_uri(const std::string& uri, std::uint64_t length) const {
    if (uri.rfind("data:", 0) == 0) {
      const std::size_t comma = uri.find(',');
      if (comma == std::string::npos || uri.rfind(";base64", comma) == std::string::npos)
        r_.io("a glTF data uri that is not base64");
      return base64(std::string_view(uri).substr(comma + 1));
    }
    if (uri.find("://") != std::string::npos)
      r_.io("a glTF buffer on the network (" + shown(uri) + ")");
    std::string path;  // percent-decoded, relative to the glTF file
    for (std::size_t i = 0; i < uri.size(); ++i) {
      if (uri[i] == '%' && i + 2 < uri.size() &&
          std::isxdigit(static_cast<unsigned char>(uri[i + 1])) &&
          std::isxdigit(static_cast<unsigned char>(uri[i + 2]))) {
        path.push_back(static_cast<char>(std::stoi(uri.substr(i + 1, 2), nullptr, 16)));
        i += 2;
      } else {
        path.push_back(uri[i]);
      }
    }
    const std::filesystem::path file = std::filesystem::path(r_.path()).parent_path() / path;
    std::error_code ec;
    // Only regular files: opening a FIFO blocks for ever, a device never ends.
    if (!std::filesystem::is_regular_file(file, ec))
      r_.io("its buffer " + shown(uri) + " is not a readable file");
    std::ifstream in(file, std::ios::binary);
    std::string data(static_cast<std::size_t>(
                         std::min<std::uintmax_t>(length, std::filesystem::file_size(file, ec))),
                     '\0');
    in.read(data.data(), static_cast<std::streamsize>(data.size()));
    data.resize(static_cast<std::size_t>(in.gcount()));
    return data;
  }

  std::string base64(std::string_view text) const {
    std::string out;
    out.reserve(text.size() / 4 * 3);
    std::uint32_t bits = 0;
    int n = 0;
    for (const char c : text) {
      int v;
      if (c >= 'A' && c <= 'Z')
        v = c - 'A';
      else if (c >= 'a' && c <= 'z')
        v = c - 'a' + 26;
      else if (c >= '0' && c <= '9')
        v = c - '0' + 52;
      else if (c == '+' || c == '-')
        v = 62;
      else if (c == '/' || c == '_')
        v = 63;
      else if (c == '=')
        break;
      else
        r_.io("a glTF data uri with a character base64 does not have");
      bits = (bits << 6) | static_cast<std::uint32_t>(v);
      if ((n += 6) >= 8) {
        n -= 8;
        out.push_back(static_cast<char>((bits >> n) & 0xff));
      }
    }
    return out;
  }

  // An accessor's values as doubles (components per element: `width`), every byte checked.
  std::vector<double> accessor(const Json& v, const char* type, std::size_t* elements) {
    const Json& accessors = array("accessors");
    const Json& a = accessors[index(v, accessors.size(), "accessor")];
    const Json* t = member(a, "type");
    if (!t || !t->is_string() || t->get<std::string>() != type)
      r_.io(std::string("a glTF accessor of another type than ") + type);
    if (member(a, "sparse")) r_.io("a sparse glTF accessor (not read)");
    const std::size_t width = std::string_view(type) == "VEC3" ? 3 : 1;
    const std::uint64_t n = count(a, "count", 0);
    const std::uint64_t component = count(a, "componentType", 0);
    std::size_t size = 0;
    switch (component) {
      case 5120:
      case 5121:
        size = 1;
        break;
      case 5122:
      case 5123:
        size = 2;
        break;
      case 5125:
      case 5126:
        size = 4;
        break;
      default:
        r_.io("a glTF accessor of unknown componentType " + std::to_string(component));
    }
    const bool normalized =
        member(a, "normalized") && a["normalized"].is_boolean() && a["normalized"].get<bool>();
    *elements = static_cast<std::size_t>(n);
    std::vector<double> out;
    const Json* view_index = member(a, "bufferView");
    if (!view_index) {  // all zeros, as the specification says
      if (n > (std::uint64_t{1} << 20))
        r_.io("a glTF accessor without data of " + std::to_string(n) + " elements");
      out.assign(static_cast<std::size_t>(n) * width, 0.0);
      return out;
    }
    const Json& views = array("bufferViews");
    const Json& view = views[index(*view_index, views.size(), "bufferView")];
    const std::string_view data = buffer(
        index(member(view, "buffer") ? view["buffer"] : Json(), array("buffers").size(), "buffer"));
    const std::uint64_t view_offset = count(view, "byteOffset", 0),
                        view_length = count(view, "byteLength", 0);
    if (view_offset + view_length > data.size()) r_.io("a glTF bufferView runs past its buffer");
    const std::uint64_t element = size * width, stride = count(view, "byteStride", element);
    if (stride < element) r_.io("a glTF bufferView's byteStride is below the element size");
    const std::uint64_t offset = count(a, "byteOffset", 0);
    // offset + stride * (n - 1) + element <= view_length, without overflow (stride >= 1).
    if (n > 0 && (offset > view_length || element > view_length - offset ||
                  n - 1 > (view_length - offset - element) / stride))
      r_.io("a glTF accessor runs past its bufferView (" + std::to_string(n) +
            " elements at offset " + std::to_string(offset) + ")");
    out.reserve(static_cast<std::size_t>(n) * width);
    const char* base = data.data() + view_offset + offset;
    for (std::uint64_t e = 0; e < n; ++e) {
      Bytes b(r_, base + e * stride, base + e * stride + element, false);
      for (std::size_t k = 0; k < width; ++k) {
        double x = 0;
        switch (component) {
          case 5120:
            x = normalized ? std::max(b.raw<std::int8_t>() / 127.0, -1.0) : b.raw<std::int8_t>();
            break;
          case 5121:
            x = normalized ? b.raw<std::uint8_t>() / 255.0 : b.raw<std::uint8_t>();
            break;
          case 5122:
            x = normalized ? std::max(b.raw<std::int16_t>() / 32767.0, -1.0)
                           : b.raw<std::int16_t>();
            break;
          case 5123:
            x = normalized ? b.raw<std::uint16_t>() / 65535.0 : b.raw<std::uint16_t>();
            break;
          case 5125:
            x = b.raw<std::uint32_t>();
            break;
          default:
            x = b.raw<float>();
            break;
        }
        out.push_back(x);
      }
    }
    return out;
  }

  void add_mesh(Soup& soup, std::size_t m, const Eigen::Matrix4d& world) {
    const Json& mesh = array("meshes")[m];
    for (const Json& p : array_of(mesh, "primitives")) {
      const std::uint64_t mode = count(p, "mode", 4);
      if (mode < 4) continue;  // points and lines
      if (mode > 6) r_.io("a glTF primitive of unknown mode " + std::to_string(mode));
      const Json* attributes = member(p, "attributes");
      const Json* position = attributes ? member(*attributes, "POSITION") : nullptr;
      if (!position) continue;
      std::size_t nv = 0, ni = 0;
      const std::vector<double> xyz = accessor(*position, "VEC3", &nv);
      std::vector<double> indices;
      if (const Json* i = member(p, "indices")) {
        indices = accessor(*i, "SCALAR", &ni);
      } else {
        indices.resize(nv);
        std::iota(indices.begin(), indices.end(), 0.0);
        ni = nv;
      }
      const std::size_t offset = soup.vertex_count();
      if (offset + nv > kMaxCount) r_.input("has too many vertices");
      // Instances (one mesh under many nodes) multiply what a small file describes. A triangle
      // takes at least 3 bytes of indices, so a file of B bytes defines at most B / 3; allow 16
      // times that (and 2 million in any case).
      emitted_ += mode == 4 ? ni / 3 : (ni >= 3 ? ni - 2 : 0);
      if (emitted_ > std::max<std::size_t>(16 * bytes_ / 3, 2'000'000))
        r_.input("places its meshes into " + std::to_string(emitted_) +
                 " triangles or more, over 16 times what its " + std::to_string(bytes_) +
                 " bytes can define");
      for (std::size_t v = 0; v < nv; ++v) {
        const Eigen::Vector4d q =
            world * Eigen::Vector4d(xyz[3 * v], xyz[3 * v + 1], xyz[3 * v + 2], 1);
        soup.xyz.insert(soup.xyz.end(), {q.x(), q.y(), q.z()});
      }
      auto corner = [&](std::size_t k) {
        if (!(indices[k] < static_cast<double>(nv)))
          r_.input("has a glTF index " + number_text(indices[k]) + " past its " +
                   std::to_string(nv) + " vertices");
        return static_cast<std::int32_t>(offset + static_cast<std::size_t>(indices[k]));
      };
      // A negative determinant mirrors the mesh: keep it facing out by swapping two corners.
      const bool mirrored = world.topLeftCorner<3, 3>().determinant() < 0;
      auto triangle = [&](std::size_t a, std::size_t b, std::size_t c) {
        ++soup.polygons;
        const std::int32_t t[3] = {corner(a), mirrored ? corner(c) : corner(b),
                                   mirrored ? corner(b) : corner(c)};
        soup.tri.insert(soup.tri.end(), t, t + 3);
      };
      if (mode == 4) {
        for (std::size_t k = 0; k + 2 < ni; k += 3) triangle(k, k + 1, k + 2);
      } else if (mode == 5) {  // strip: every other triangle turned around
        for (std::size_t k = 0; k + 2 < ni; ++k)
          k % 2 ? triangle(k + 1, k, k + 2) : triangle(k, k + 1, k + 2);
      } else {  // fan
        for (std::size_t k = 1; k + 1 < ni; ++k) triangle(0, k, k + 1);
      }
    }
  }

  const Reader& r_;
  Json json_;
  std::string_view bin_;
  std::vector<std::optional<std::string>> loaded_;
  std::size_t emitted_ = 0;
  std::size_t bytes_ = 0;  // of the file and the buffers it loaded
};

Soup read_gltf(const Reader& r, const std::string& bytes) {
  try {
    return Gltf(r, bytes).read();
  } catch (const Json::exception& e) {  // a value of an unexpected type somewhere
    r.io(std::string("unexpected glTF content (") + first_line(e.what()) + ")");
  }
}

// ---------------------------------------------------------------------------------------------

// Checks a soup and makes it a mesh: coordinates finite, indices in range; vertices at the same
// position joined; triangles with a repeated corner and repeated triangles (the same three
// corners in any order) dropped, since they add nothing to a picture and a pile of copies makes
// ray casting test them all; vertices no triangle uses dropped, so that a stray point does not
// count in the model's extent.
ReliefMesh finish(const Reader& r, Soup& soup) {
  const std::size_t nv = soup.vertex_count();
  for (std::size_t v = 0; v < nv; ++v)
    if (!std::isfinite(soup.xyz[3 * v]) || !std::isfinite(soup.xyz[3 * v + 1]) ||
        !std::isfinite(soup.xyz[3 * v + 2]))
      r.input("has NaN or infinite vertex coordinates (vertex " + std::to_string(v) + ")");
  for (const std::int32_t i : soup.tri)
    if (i < 0 || static_cast<std::size_t>(i) >= nv)
      r.input("has a face with vertex number " + std::to_string(static_cast<long long>(i) + 1) +
              " of " + std::to_string(nv));
  if (soup.tri.empty()) r.input("has no triangles");
  if (soup.tri.size() / 3 > kMaxCount) r.input("has too many triangles");

  // Hash tables (open addressing) rather than sorts: both passes are linear, which made reading
  // binary PLY and STL faster than Assimp (a sort by position took most of the time).
  auto table_size = [](std::size_t n) { return std::bit_ceil(std::max<std::size_t>(2 * n, 16)); };
  auto mix = [](std::uint64_t h) {
    h ^= h >> 33;
    h *= 0xff51afd7ed558ccdULL;
    h ^= h >> 33;
    return h;
  };

  // Weld vertices with identical positions: weld[v] = the first vertex at v's position.
  const double* xyz = soup.xyz.data();
  auto bits = [&](std::size_t v, int k) {
    const double x = xyz[3 * v + static_cast<std::size_t>(k)];
    return std::bit_cast<std::uint64_t>(x == 0 ? 0.0 : x);  // -0 and 0 are one position
  };
  std::vector<std::int32_t> weld(nv);
  {
    const std::size_t size = table_size(nv);
    std::vector<std::int32_t> slot(size, -1);
    for (std::size_t v = 0; v < nv; ++v) {
      std::size_t h = mix(bits(v, 0) ^ mix(bits(v, 1) ^ mix(bits(v, 2)))) & (size - 1);
      for (;; h = (h + 1) & (size - 1)) {
        const std::int32_t u = slot[h];
        if (u < 0) {
          slot[h] = static_cast<std::int32_t>(v);
          weld[v] = static_cast<std::int32_t>(v);
          break;
        }
        const auto uu = static_cast<std::size_t>(u);
        if (xyz[3 * uu] == xyz[3 * v] && xyz[3 * uu + 1] == xyz[3 * v + 1] &&
            xyz[3 * uu + 2] == xyz[3 * v + 2]) {
          weld[v] = u;
          break;
        }
      }
    }
  }

  // Keep each triangle once (the same corners in any order), the first in file order, and none
  // with a repeated corner.
  const std::size_t nf = soup.tri.size() / 3;
  auto corners = [&](std::size_t f) {
    std::array<std::int32_t, 3> c = {weld[static_cast<std::size_t>(soup.tri[3 * f])],
                                     weld[static_cast<std::size_t>(soup.tri[3 * f + 1])],
                                     weld[static_cast<std::size_t>(soup.tri[3 * f + 2])]};
    if (c[0] > c[1]) std::swap(c[0], c[1]);
    if (c[1] > c[2]) std::swap(c[1], c[2]);
    if (c[0] > c[1]) std::swap(c[0], c[1]);
    return c;
  };
  std::vector<std::int32_t> kept;
  kept.reserve(nf);
  {
    const std::size_t size = table_size(nf);
    std::vector<std::int32_t> slot(size, -1);
    for (std::size_t f = 0; f < nf; ++f) {
      const auto c = corners(f);
      if (c[0] == c[1] || c[1] == c[2]) continue;
      const std::uint64_t key =
          (static_cast<std::uint64_t>(c[0]) << 32) | static_cast<std::uint32_t>(c[1]);
      std::size_t h = mix(key ^ mix(static_cast<std::uint64_t>(c[2]))) & (size - 1);
      for (;; h = (h + 1) & (size - 1)) {
        const std::int32_t g = slot[h];
        if (g < 0) {
          slot[h] = static_cast<std::int32_t>(f);
          kept.push_back(static_cast<std::int32_t>(f));
          break;
        }
        if (corners(static_cast<std::size_t>(g)) == c) break;  // a repeat
      }
    }
  }
  if (kept.empty()) r.input("has only degenerate triangles (each has a repeated corner)");

  // Number the vertices in order of first use, so that the output follows the file and vertices
  // no triangle uses are left out.
  std::vector<std::int32_t> number(nv, -1);
  std::vector<std::int32_t> used;
  ReliefMesh out;
  out.triangles.resize(static_cast<Eigen::Index>(kept.size()), 3);
  for (std::size_t k = 0; k < kept.size(); ++k) {
    const auto f = static_cast<std::size_t>(kept[k]);
    for (std::size_t c = 0; c < 3; ++c) {
      const auto w = static_cast<std::size_t>(weld[static_cast<std::size_t>(soup.tri[3 * f + c])]);
      if (number[w] < 0) {
        number[w] = static_cast<std::int32_t>(used.size());
        used.push_back(static_cast<std::int32_t>(w));
      }
      out.triangles(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(c)) = number[w];
    }
  }
  out.vertices.resize(static_cast<Eigen::Index>(used.size()), 3);
  for (std::size_t v = 0; v < used.size(); ++v)
    for (std::size_t k = 0; k < 3; ++k)
      out.vertices(static_cast<Eigen::Index>(v), static_cast<Eigen::Index>(k)) =
          xyz[3 * static_cast<std::size_t>(used[v]) + k];
  return out;
}

}  // namespace

ReliefMesh read_mesh(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw IOError("cannot read '" + path + "': no such file");
  if (!std::filesystem::is_regular_file(path, ec))
    throw IOError("cannot read '" + path + "': not a file");
  const Reader r(path);
  const std::string ext = lower_extension(path);
  Soup soup;
  if (ext == ".ply" || ext == ".stl" || ext == ".off" || ext == ".obj") {
    const std::string bytes = read_whole_file(r);
    if (ext == ".ply")
      soup = read_ply(r, bytes);
    else if (ext == ".stl")
      soup = read_stl(r, bytes);
    else if (ext == ".off")
      soup = read_off(r, bytes);
    else
      soup = read_obj(r, bytes);
  } else if (ext == ".gltf" || ext == ".glb") {
    soup = read_gltf(r, read_whole_file(r));
  } else {
    r.input("is not a model basrelief reads (by its extension: obj, ply, stl, off, gltf, glb)");
  }
  return finish(r, soup);
}

}  // namespace basrelief

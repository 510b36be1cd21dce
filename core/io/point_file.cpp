#include "core/io/point_file.hpp"

#include "core/io/sequence.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <optional>
#include <vector>

namespace frame {

namespace {

[[noreturn]] void fail(const std::string& name, const std::string& what) { throw InputError(name + ": " + what); }
[[noreturn]] void fail_at(const std::string& name, size_t line, const std::string& what) {
  throw InputError(name + ":" + std::to_string(line) + ": " + what);
}

// What a header line shows in a message: printable, and short enough for one log line.
std::string shown(std::string_view s) {
  std::string out;
  for (char c : s.substr(0, 60)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return out;
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    const size_t b = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
    if (i > b) out.push_back(line.substr(b, i - b));
  }
  return out;
}

std::optional<uint64_t> to_u64(std::string_view s) {
  uint64_t v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) return std::nullopt;
  return v;
}

// A decimal number as the text formats write it ("1.5", "-2e3", "nan", "+4").
std::optional<double> to_double(std::string_view s) {
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (p != s.data() + s.size() || s.empty()) return std::nullopt;
  if (ec == std::errc::result_out_of_range) return s[0] == '-' ? -HUGE_VAL : HUGE_VAL;  // dropped as non-finite
  if (ec != std::errc()) return std::nullopt;
  return v;
}

// Header lines, one at a time, never past kMaxPointHeaderBytes.
class HeaderLines {
 public:
  HeaderLines(std::string_view bytes, const std::string& name) : bytes_(bytes), name_(name) {}
  // The next line (without its end), or nullopt at the end of the bytes.
  std::optional<std::string_view> next() {
    if (pos_ >= bytes_.size()) return std::nullopt;
    if (pos_ >= kMaxPointHeaderBytes)
      fail(name_, "header longer than " + std::to_string(kMaxPointHeaderBytes) + " bytes (not a point-cloud header)");
    // Look for the end of the line only as far as a header may go: a file of one endless
    // line is refused without scanning or splitting all of it.
    size_t eol = bytes_.substr(0, kMaxPointHeaderBytes + 1).find('\n', pos_);
    if (eol == std::string_view::npos) {
      if (bytes_.size() > kMaxPointHeaderBytes)
        fail(name_, "header longer than " + std::to_string(kMaxPointHeaderBytes) + " bytes (not a point-cloud header)");
      eol = bytes_.size();
    }
    std::string_view line = bytes_.substr(pos_, eol - pos_);
    pos_ = std::min(eol + 1, bytes_.size());
    ++line_;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    return line;
  }
  size_t line() const { return line_; }
  size_t pos() const { return pos_; }

 private:
  std::string_view bytes_;
  const std::string& name_;
  size_t pos_ = 0, line_ = 0;
};

// Finite points only: NaN marks "no return" in organised clouds.
void keep(Cloud& out, double x, double y, double z) {
  const float fx = static_cast<float>(x), fy = static_cast<float>(y), fz = static_cast<float>(z);
  if (std::isfinite(fx) && std::isfinite(fy) && std::isfinite(fz)) out.emplace_back(fx, fy, fz);
}

// Whitespace-separated tokens of a text body, with the line each is on.
class Tokens {
 public:
  Tokens(std::string_view text, size_t first_line) : text_(text), line_(first_line) {}
  std::optional<std::string_view> next() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' || text_[pos_] == '\r' || text_[pos_] == '\n')) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) return std::nullopt;
    const size_t b = pos_;
    while (pos_ < text_.size() && text_[pos_] != ' ' && text_[pos_] != '\t' && text_[pos_] != '\r' && text_[pos_] != '\n') ++pos_;
    return text_.substr(b, pos_ - b);
  }
  size_t line() const { return line_; }

 private:
  std::string_view text_;
  size_t pos_ = 0, line_;
};

// ---------------------------------------------------------------- PCD

struct PcdField {
  std::string name;
  size_t size = 0;   // bytes of one value
  char type = 0;     // F, I, U
  size_t count = 1;  // values per point
  size_t offset = 0; // bytes from the start of the point (binary) / value index (ascii)
  size_t value_index = 0;
};

enum class PcdData { Ascii, Binary, BinaryCompressed };

// Decodes liblzf's format (what PCL's binary_compressed uses). Every read and every copy is
// checked against both buffers; the output must come out exactly `out.size()` bytes.
bool lzf_decode(std::string_view in, std::vector<char>& out) {
  size_t ip = 0, op = 0;
  while (ip < in.size()) {
    const unsigned ctrl = static_cast<unsigned char>(in[ip++]);
    if (ctrl < 32) {  // a literal run of ctrl + 1 bytes
      const size_t len = ctrl + 1;
      if (len > in.size() - ip || len > out.size() - op) return false;
      std::memcpy(out.data() + op, in.data() + ip, len);
      ip += len, op += len;
      continue;
    }
    size_t len = ctrl >> 5;  // a back-reference: len + 2 bytes from `back` bytes behind
    if (len == 7) {
      if (ip >= in.size()) return false;
      len += static_cast<unsigned char>(in[ip++]);
    }
    if (ip >= in.size()) return false;
    const size_t back = ((ctrl & 0x1fu) << 8) + static_cast<unsigned char>(in[ip++]) + 1;
    len += 2;
    if (back > op || len > out.size() - op) return false;
    for (size_t i = 0; i < len; ++i, ++op) out[op] = out[op - back];  // may overlap: byte by byte
  }
  return op == out.size();
}

double load_float(const char* p, size_t size) {
  if (size == 8) {
    double d;
    std::memcpy(&d, p, 8);
    return d;
  }
  float f;
  std::memcpy(&f, p, 4);
  return f;
}

}  // namespace

Cloud parse_pcd(std::string_view bytes, const std::string& name) {
  HeaderLines lines(bytes, name);
  std::vector<std::string_view> names, sizes, types, counts;
  std::optional<uint64_t> width, height, points;
  std::optional<PcdData> data;
  while (!data) {
    const auto line = lines.next();
    if (!line) fail(name, "no DATA line (not a PCD file, or its header is truncated)");
    const auto tok = split(*line);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string_view key = tok[0];
    const std::vector<std::string_view> rest(tok.begin() + 1, tok.end());
    auto take_list = [&](std::vector<std::string_view>& into) {
      if (!into.empty()) fail_at(name, lines.line(), std::string(key) + " given twice");
      if (rest.empty()) fail_at(name, lines.line(), std::string(key) + " has no value");
      if (rest.size() > kMaxPointFields)
        fail_at(name, lines.line(), std::string(key) + ": more than " + std::to_string(kMaxPointFields) + " fields");
      into = rest;
    };
    auto take_u32 = [&](std::optional<uint64_t>& into) {
      if (into) fail_at(name, lines.line(), std::string(key) + " given twice");
      const auto v = rest.size() == 1 ? to_u64(rest[0]) : std::nullopt;
      if (!v || *v > UINT32_MAX)
        fail_at(name, lines.line(), std::string(key) + " must be one whole number below 2^32, got \"" + shown(*line) + "\"");
      into = v;
    };
    if (key == "VERSION" || key == "VIEWPOINT") continue;
    else if (key == "FIELDS") take_list(names);
    else if (key == "SIZE") take_list(sizes);
    else if (key == "TYPE") take_list(types);
    else if (key == "COUNT") take_list(counts);
    else if (key == "WIDTH") take_u32(width);
    else if (key == "HEIGHT") take_u32(height);
    else if (key == "POINTS") take_u32(points);
    else if (key == "DATA") {
      const std::string_view v = rest.size() == 1 ? rest[0] : std::string_view();
      if (v == "ascii") data = PcdData::Ascii;
      else if (v == "binary") data = PcdData::Binary;
      else if (v == "binary_compressed") data = PcdData::BinaryCompressed;
      else fail_at(name, lines.line(), "DATA must be ascii, binary or binary_compressed, got \"" + shown(*line) + "\"");
    } else {
      fail_at(name, lines.line(), "not a PCD header line: \"" + shown(*line) + "\"");
    }
  }
  const size_t data_line = lines.line();
  if (names.empty()) fail(name, "no FIELDS line");
  if (sizes.size() != names.size() || types.size() != names.size() || (!counts.empty() && counts.size() != names.size()))
    fail(name, "FIELDS, SIZE, TYPE and COUNT must list as many entries (" + std::to_string(names.size()) + " fields, " +
                   std::to_string(sizes.size()) + " sizes, " + std::to_string(types.size()) + " types, " +
                   std::to_string(counts.size()) + " counts)");
  if (!width) fail(name, "no WIDTH line");
  if (!height) height = 1;  // unorganised clouds may omit it
  const uint64_t n_points = *width * *height;  // both < 2^32: no overflow
  if (points && *points != n_points)
    fail(name, "WIDTH x HEIGHT = " + std::to_string(n_points) + " but POINTS = " + std::to_string(*points));
  // Every point takes at least one byte (88 per compressed byte): more than this many cannot
  // be in any file this reader accepts, and the byte counts below cannot overflow.
  if (n_points > uint64_t{kMaxCloudFileBytes} * kMaxLzfExpansion)
    fail(name, "POINTS " + std::to_string(n_points) + " is more than any point-cloud file holds");

  std::vector<PcdField> fields(names.size());
  size_t point_bytes = 0, n_values = 0;
  int ix = -1, iy = -1, iz = -1;
  for (size_t i = 0; i < names.size(); ++i) {
    PcdField& f = fields[i];
    f.name = std::string(names[i]);
    const auto sz = to_u64(sizes[i]);
    const auto cn = counts.empty() ? std::optional<uint64_t>(1) : to_u64(counts[i]);
    if (!sz || (*sz != 1 && *sz != 2 && *sz != 4 && *sz != 8))
      fail(name, "field " + shown(f.name) + ": SIZE must be 1, 2, 4 or 8, got \"" + shown(sizes[i]) + "\"");
    if (types[i].size() != 1 || std::string_view("FIU").find(types[i][0]) == std::string_view::npos)
      fail(name, "field " + shown(f.name) + ": TYPE must be F, I or U, got \"" + shown(types[i]) + "\"");
    if (!cn || *cn == 0 || *cn > kMaxFieldCount)
      fail(name, "field " + shown(f.name) + ": COUNT must be 1.." + std::to_string(kMaxFieldCount));
    f.size = *sz, f.type = types[i][0], f.count = *cn;
    if (f.type == 'F' && f.size != 4 && f.size != 8) fail(name, "field " + shown(f.name) + ": a float (TYPE F) has SIZE 4 or 8");
    f.offset = point_bytes;
    f.value_index = n_values;
    point_bytes += f.size * f.count;  // <= 256 fields x 4096 x 8: no overflow
    n_values += f.count;
    for (auto [axis, idx] : {std::pair{"x", &ix}, std::pair{"y", &iy}, std::pair{"z", &iz}}) {
      if (f.name != axis) continue;
      if (*idx >= 0) fail(name, std::string("field ") + axis + " given twice");
      if (f.type != 'F' || f.count != 1) fail(name, std::string("field ") + axis + " must be one float (TYPE F, COUNT 1)");
      *idx = static_cast<int>(i);
    }
  }
  if (point_bytes > kMaxPointBytes) fail(name, "a point of " + std::to_string(point_bytes) + " bytes is not a point");
  if (ix < 0 || iy < 0 || iz < 0) fail(name, "no x, y and z fields (FIELDS lists no 3D point)");
  const PcdField &fx = fields[ix], &fy = fields[iy], &fz = fields[iz];

  const std::string_view body = bytes.substr(lines.pos());
  Cloud out;
  if (*data == PcdData::Binary || *data == PcdData::BinaryCompressed) {
    const uint64_t need = n_points * point_bytes;  // < 2^32 x 2^16: no overflow
    if (*data == PcdData::Binary) {
      if (need > body.size())
        fail(name, "truncated: the header says " + std::to_string(n_points) + " points of " + std::to_string(point_bytes) +
                       " bytes (" + std::to_string(need) + " bytes), the file holds " + std::to_string(body.size()));
      out.reserve(n_points);
      for (uint64_t i = 0; i < n_points; ++i) {
        const char* p = body.data() + i * point_bytes;
        keep(out, load_float(p + fx.offset, fx.size), load_float(p + fy.offset, fy.size), load_float(p + fz.offset, fz.size));
      }
      return out;
    }
    if (body.size() < 8) fail(name, "truncated: binary_compressed data has no size words");
    uint32_t packed = 0, unpacked = 0;
    std::memcpy(&packed, body.data(), 4);
    std::memcpy(&unpacked, body.data() + 4, 4);
    if (packed > body.size() - 8)
      fail(name, "truncated: " + std::to_string(packed) + " compressed bytes declared, " + std::to_string(body.size() - 8) + " present");
    if (unpacked != need)
      fail(name, "corrupt: " + std::to_string(unpacked) + " uncompressed bytes declared, the header's points need " + std::to_string(need));
    if (need > uint64_t{packed} * kMaxLzfExpansion)
      fail(name, "corrupt: " + std::to_string(packed) + " compressed bytes cannot hold " + std::to_string(need));
    if (need > kMaxCloudFileBytes)
      fail(name, "decompressed, " + std::to_string(need) + " bytes: more than the " + std::to_string(kMaxCloudFileBytes) +
                     " a point-cloud file may hold");
    std::vector<char> raw(need);
    if (!lzf_decode(body.substr(8, packed), raw)) fail(name, "corrupt: the compressed data does not decode");
    // Field-major: every point's x, then every y, ...
    out.reserve(n_points);
    for (uint64_t i = 0; i < n_points; ++i)
      keep(out, load_float(raw.data() + n_points * fx.offset + i * fx.size, fx.size),
           load_float(raw.data() + n_points * fy.offset + i * fy.size, fy.size),
           load_float(raw.data() + n_points * fz.offset + i * fz.size, fz.size));
    return out;
  }

  // ascii: one point a line, every value a number.
  out.reserve(std::min<uint64_t>(n_points, body.size() / (2 * n_values) + 1));
  uint64_t seen = 0;
  size_t line_no = data_line, pos = 0;
  std::vector<double> xyz(3);
  while (pos < body.size()) {
    size_t eol = body.find('\n', pos);
    if (eol == std::string_view::npos) eol = body.size();
    const std::string_view line = body.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    const auto tok = split(line);
    if (tok.empty()) continue;
    if (seen == n_points) fail_at(name, line_no, "more points than the header's " + std::to_string(n_points));
    if (tok.size() != n_values)
      fail_at(name, line_no, "expected " + std::to_string(n_values) + " values, got " + std::to_string(tok.size()));
    for (size_t v = 0; v < tok.size(); ++v)
      if (!to_double(tok[v])) fail_at(name, line_no, "not a number: \"" + shown(tok[v]) + "\"");
    keep(out, *to_double(tok[fx.value_index]), *to_double(tok[fy.value_index]), *to_double(tok[fz.value_index]));
    ++seen;
  }
  if (seen != n_points)
    fail(name, "truncated: " + std::to_string(seen) + " of the header's " + std::to_string(n_points) + " points");
  return out;
}

// ---------------------------------------------------------------- PLY

namespace {

enum class PlyType { I8, U8, I16, U16, I32, U32, F32, F64 };

std::optional<PlyType> ply_type(std::string_view s) {
  if (s == "char" || s == "int8") return PlyType::I8;
  if (s == "uchar" || s == "uint8") return PlyType::U8;
  if (s == "short" || s == "int16") return PlyType::I16;
  if (s == "ushort" || s == "uint16") return PlyType::U16;
  if (s == "int" || s == "int32") return PlyType::I32;
  if (s == "uint" || s == "uint32") return PlyType::U32;
  if (s == "float" || s == "float32") return PlyType::F32;
  if (s == "double" || s == "float64") return PlyType::F64;
  return std::nullopt;
}

size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::I8: case PlyType::U8: return 1;
    case PlyType::I16: case PlyType::U16: return 2;
    case PlyType::I32: case PlyType::U32: case PlyType::F32: return 4;
    case PlyType::F64: return 8;
  }
  return 1;
}

bool ply_integer(PlyType t) { return t != PlyType::F32 && t != PlyType::F64; }

struct PlyProperty {
  std::string name;
  bool list = false;
  PlyType type = PlyType::F32;        // the value (or list item) type
  PlyType count_type = PlyType::U8;   // lists only
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> props;
};

enum class PlyFormat { Ascii, BinaryLE, BinaryBE };

// One binary value, in the file's byte order, as a double.
double ply_load(const char* p, PlyType t, bool big_endian) {
  unsigned char b[8];
  const size_t n = ply_size(t);
  std::memcpy(b, p, n);
  if (big_endian) std::reverse(b, b + n);  // this code runs on little-endian hosts (x86-64, arm64)
  switch (t) {
    case PlyType::I8: { int8_t v; std::memcpy(&v, b, 1); return v; }
    case PlyType::U8: { uint8_t v; std::memcpy(&v, b, 1); return v; }
    case PlyType::I16: { int16_t v; std::memcpy(&v, b, 2); return v; }
    case PlyType::U16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
    case PlyType::I32: { int32_t v; std::memcpy(&v, b, 4); return v; }
    case PlyType::U32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
    case PlyType::F32: { float v; std::memcpy(&v, b, 4); return v; }
    case PlyType::F64: { double v; std::memcpy(&v, b, 8); return v; }
  }
  return 0;
}

// A list length must be a whole, non-negative number.
bool list_length(double v, uint64_t* n) {
  if (!(v >= 0) || v != std::floor(v) || v > 4294967295.0) return false;
  *n = static_cast<uint64_t>(v);
  return true;
}

// PLY elements hold at most this many properties: point clouds use under 20.
constexpr size_t kMaxPlyElements = 64;

}  // namespace

Cloud parse_ply(std::string_view bytes, const std::string& name) {
  HeaderLines lines(bytes, name);
  auto first = lines.next();
  if (!first || *first != "ply") fail(name, "not a PLY file (the first line is not \"ply\")");
  std::optional<PlyFormat> format;
  std::vector<PlyElement> elements;
  bool ended = false;
  while (!ended) {
    const auto line = lines.next();
    if (!line) fail(name, "no end_header line (not a PLY file, or its header is truncated)");
    const auto tok = split(*line);
    if (tok.empty()) continue;
    const size_t n = lines.line();
    if (tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "end_header") {
      ended = true;
    } else if (tok[0] == "format") {
      if (format) fail_at(name, n, "format given twice");
      if (tok.size() != 3 || tok[2] != "1.0") fail_at(name, n, "expected \"format <ascii|binary_little_endian|binary_big_endian> 1.0\"");
      if (tok[1] == "ascii") format = PlyFormat::Ascii;
      else if (tok[1] == "binary_little_endian") format = PlyFormat::BinaryLE;
      else if (tok[1] == "binary_big_endian") format = PlyFormat::BinaryBE;
      else fail_at(name, n, "unknown format \"" + shown(tok[1]) + "\"");
    } else if (tok[0] == "element") {
      const auto count = tok.size() == 3 ? to_u64(tok[2]) : std::nullopt;
      if (!count || *count > UINT32_MAX) fail_at(name, n, "expected \"element <name> <count below 2^32>\"");
      if (elements.size() == kMaxPlyElements) fail_at(name, n, "more than " + std::to_string(kMaxPlyElements) + " elements");
      elements.push_back({std::string(tok[1]), *count, {}});
    } else if (tok[0] == "property") {
      if (elements.empty()) fail_at(name, n, "a property before any element");
      PlyProperty p;
      if (tok.size() == 5 && tok[1] == "list") {
        const auto ct = ply_type(tok[2]), it = ply_type(tok[3]);
        if (!ct || !it || !ply_integer(*ct)) fail_at(name, n, "expected \"property list <integer type> <type> <name>\"");
        p.list = true, p.count_type = *ct, p.type = *it, p.name = std::string(tok[4]);
      } else if (tok.size() == 3) {
        const auto t = ply_type(tok[1]);
        if (!t) fail_at(name, n, "unknown property type \"" + shown(tok[1]) + "\"");
        p.type = *t, p.name = std::string(tok[2]);
      } else {
        fail_at(name, n, "expected \"property <type> <name>\" or \"property list <type> <type> <name>\"");
      }
      if (elements.back().props.size() == kMaxPointFields)
        fail_at(name, n, "more than " + std::to_string(kMaxPointFields) + " properties");
      elements.back().props.push_back(p);
    } else {
      fail_at(name, n, "not a PLY header line: \"" + shown(*line) + "\"");
    }
  }
  if (!format) fail(name, "no format line");
  const size_t header_lines = lines.line();

  size_t vertex = elements.size();
  for (size_t e = 0; e < elements.size(); ++e)
    if (elements[e].name == "vertex") { vertex = e; break; }
  if (vertex == elements.size()) fail(name, "no vertex element");
  int axis[3] = {-1, -1, -1};
  const char* axis_name[3] = {"x", "y", "z"};
  for (size_t i = 0; i < elements[vertex].props.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      if (elements[vertex].props[i].name != axis_name[a]) continue;
      if (axis[a] >= 0) fail(name, std::string("vertex property ") + axis_name[a] + " given twice");
      if (elements[vertex].props[i].list) fail(name, std::string("vertex property ") + axis_name[a] + " is a list");
      axis[a] = static_cast<int>(i);
    }
  if (axis[0] < 0 || axis[1] < 0 || axis[2] < 0) fail(name, "the vertex element has no x, y and z properties");

  const std::string_view body = bytes.substr(lines.pos());
  Cloud out;
  double xyz[3] = {0, 0, 0};

  if (*format == PlyFormat::Ascii) {
    Tokens tokens(body, header_lines + 1);
    auto number = [&](const PlyElement& el, uint64_t i) {
      const auto t = tokens.next();
      if (!t) fail(name, "truncated: the data ends inside " + el.name + " " + std::to_string(i) + " of " + std::to_string(el.count));
      const auto v = to_double(*t);
      if (!v) fail_at(name, tokens.line(), "not a number: \"" + shown(*t) + "\"");
      return *v;
    };
    for (size_t e = 0; e <= vertex; ++e) {
      const PlyElement& el = elements[e];
      if (e == vertex) out.reserve(std::min<uint64_t>(el.count, body.size() / 2 + 1));
      for (uint64_t i = 0; i < el.count; ++i) {
        if (el.props.empty()) break;  // nothing to read
        for (size_t p = 0; p < el.props.size(); ++p) {
          const PlyProperty& prop = el.props[p];
          if (prop.list) {
            uint64_t len = 0;
            if (!list_length(number(el, i), &len)) fail_at(name, tokens.line(), "a list length is not a whole number");
            for (uint64_t k = 0; k < len; ++k) number(el, i);
            continue;
          }
          const double v = number(el, i);
          if (e == vertex)
            for (int a = 0; a < 3; ++a)
              if (axis[a] == static_cast<int>(p)) xyz[a] = v;
        }
        if (e == vertex) keep(out, xyz[0], xyz[1], xyz[2]);
      }
    }
    return out;
  }

  const bool big = *format == PlyFormat::BinaryBE;
  size_t pos = 0;
  for (size_t e = 0; e <= vertex; ++e) {
    const PlyElement& el = elements[e];
    // The fewest bytes one instance takes; the count must fit in what is left.
    size_t min_bytes = 0;
    bool fixed = true;
    for (const auto& p : el.props) {
      min_bytes += p.list ? ply_size(p.count_type) : ply_size(p.type);
      fixed = fixed && !p.list;
    }
    if (min_bytes == 0) continue;  // no properties: no bytes
    const size_t left = body.size() - pos;
    if (el.count > left / min_bytes)
      fail(name, "truncated: the header says " + std::to_string(el.count) + " " + el.name + " of at least " +
                     std::to_string(min_bytes) + " bytes, " + std::to_string(left) + " bytes are left");
    if (fixed && e != vertex) { pos += el.count * min_bytes; continue; }
    if (e == vertex) out.reserve(el.count);
    for (uint64_t i = 0; i < el.count; ++i) {
      for (size_t p = 0; p < el.props.size(); ++p) {
        const PlyProperty& prop = el.props[p];
        if (prop.list) {
          const size_t cs = ply_size(prop.count_type);
          if (cs > body.size() - pos) fail(name, "truncated inside " + el.name + " " + std::to_string(i));
          uint64_t len = 0;
          if (!list_length(ply_load(body.data() + pos, prop.count_type, big), &len))
            fail(name, "corrupt: negative list length in " + el.name + " " + std::to_string(i));
          pos += cs;
          if (len > (body.size() - pos) / ply_size(prop.type)) fail(name, "truncated inside " + el.name + " " + std::to_string(i));
          pos += len * ply_size(prop.type);
          continue;
        }
        const size_t s = ply_size(prop.type);
        if (s > body.size() - pos) fail(name, "truncated inside " + el.name + " " + std::to_string(i));
        if (e == vertex)
          for (int a = 0; a < 3; ++a)
            if (axis[a] == static_cast<int>(p)) xyz[a] = ply_load(body.data() + pos, prop.type, big);
        pos += s;
      }
      if (e == vertex) keep(out, xyz[0], xyz[1], xyz[2]);
    }
  }
  return out;
}

// ---------------------------------------------------------------- KITTI .bin

Cloud parse_kitti_bin(std::string_view bytes, const std::string& name) {
  if (bytes.size() % 16 != 0)
    fail(name, "truncated (" + std::to_string(bytes.size()) + " bytes is not a whole number of 16-byte x y z intensity points)");
  const size_t n = bytes.size() / 16;
  Cloud out;
  out.reserve(n);
  size_t absurd = 0;
  for (size_t i = 0; i < n; ++i) {
    float v[3];
    std::memcpy(v, bytes.data() + 16 * i, 12);
    const Eigen::Vector3f p(v[0], v[1], v[2]);
    if (!p.allFinite()) continue;
    // No LiDAR returns from 10 km: such values are bytes that are not float points.
    if (p.cwiseAbs().maxCoeff() > 1e4f) { ++absurd; continue; }
    out.push_back(p);
  }
  if (absurd * 10 > n + 10)
    fail(name, "corrupt (" + std::to_string(absurd) + " of " + std::to_string(n) + " points are not plausible coordinates)");
  return out;
}

namespace {
// Opens path and returns its size, refused beyond max_bytes.
size_t open_bounded(std::ifstream& in, const std::string& path, size_t max_bytes) {
  in.open(path, std::ios::binary | std::ios::ate);
  if (!in) fail(path, "cannot open");
  const std::streamoff end = in.tellg();
  if (end < 0) fail(path, "cannot read (not a regular file?)");
  if (static_cast<uint64_t>(end) > max_bytes)
    fail(path, std::to_string(end) + " bytes, more than the " + std::to_string(max_bytes) + " such a file may have");
  in.seekg(0);
  return static_cast<size_t>(end);
}
}  // namespace

std::string read_file_bounded(const std::string& path, size_t max_bytes) {
  std::ifstream in;
  const auto end = static_cast<std::streamsize>(open_bounded(in, path, max_bytes));
  std::string s(static_cast<size_t>(end), '\0');
  in.read(s.data(), end);
  if (!in || in.gcount() != end) fail(path, "read error");
  return s;
}

std::string_view read_file_bounded(const std::string& path, size_t max_bytes, std::vector<char>& buffer) {
  std::ifstream in;
  const auto end = static_cast<std::streamsize>(open_bounded(in, path, max_bytes));
  if (buffer.size() < static_cast<size_t>(end)) buffer.resize(static_cast<size_t>(end));
  in.read(buffer.data(), end);
  if (!in || in.gcount() != end) fail(path, "read error");
  return {buffer.data(), static_cast<size_t>(end)};
}

}  // namespace frame

#include <liblzf/lzf.h>
#include <sys/stat.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "alight/kernels/cloud_io.hpp"

namespace alight::kernels {
namespace {

enum class Role { kSkip, kX, kY, kZ, kColor, kLabel, kNormalX, kNormalY, kNormalZ, kCurvature };

struct Field {
  std::string name;
  int size = 4;
  char type = 'F';
  int count = 1;
  std::size_t offset = 0;  // bytes from the start of a point row
  Role role = Role::kSkip;
};

std::vector<std::string_view> split_ws(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_u64(std::string_view s, std::uint64_t& v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size();
}

bool parse_int(std::string_view s, int& v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size();
}

// Parses one ASCII token of a field into 8 raw little-endian bytes of its binary form.
bool parse_token(std::string_view tok, const Field& f, unsigned char* raw) {
  const char* b = tok.data();
  const char* e = tok.data() + tok.size();
  if (f.type == 'F') {
    if (f.size == 4) {
      float v = 0;
      auto [p, ec] = std::from_chars(b, e, v);
      if (p != e || (ec != std::errc() && ec != std::errc::result_out_of_range)) return false;
      if (ec == std::errc::result_out_of_range) {  // denormals (packed colours) or overflow
        char buf[64];
        if (tok.size() >= sizeof(buf)) return false;
        std::memcpy(buf, b, tok.size());
        buf[tok.size()] = '\0';
        v = std::strtof(buf, nullptr);
      }
      std::memcpy(raw, &v, 4);
    } else {
      double v = 0;
      auto [p, ec] = std::from_chars(b, e, v);
      if (p != e || (ec != std::errc() && ec != std::errc::result_out_of_range)) return false;
      std::memcpy(raw, &v, 8);
    }
    return true;
  }
  if (f.type == 'U') {
    std::uint64_t v = 0;
    auto [p, ec] = std::from_chars(b, e, v);
    if (ec != std::errc() || p != e) return false;
    std::memcpy(raw, &v, static_cast<std::size_t>(f.size));  // little-endian truncation
    return true;
  }
  std::int64_t v = 0;
  auto [p, ec] = std::from_chars(b, e, v);
  if (ec != std::errc() || p != e) return false;
  std::memcpy(raw, &v, static_cast<std::size_t>(f.size));
  return true;
}

double as_double(const unsigned char* raw, const Field& f) {
  if (f.type == 'F') {
    if (f.size == 4) {
      float v;
      std::memcpy(&v, raw, 4);
      return v;
    }
    double v;
    std::memcpy(&v, raw, 8);
    return v;
  }
  if (f.type == 'U') {
    std::uint64_t v = 0;
    std::memcpy(&v, raw, static_cast<std::size_t>(f.size));
    return static_cast<double>(v);
  }
  std::int64_t v = 0;
  std::memcpy(&v, raw, static_cast<std::size_t>(f.size));
  if (f.size < 8) {  // sign-extend
    const int shift = 64 - 8 * f.size;
    v = static_cast<std::int64_t>(static_cast<std::uint64_t>(v) << shift) >> shift;
  }
  return static_cast<double>(v);
}

float as_float(const unsigned char* raw, const Field& f) {
  if (f.type == 'F' && f.size == 4) {
    float v;
    std::memcpy(&v, raw, 4);  // keeps NaN payloads
    return v;
  }
  return static_cast<float>(as_double(raw, f));
}

std::uint32_t as_u32(const unsigned char* raw, const Field& f) {
  if (f.type == 'F' && f.size == 8) return static_cast<std::uint32_t>(as_double(raw, f));
  if (f.type == 'F') {
    if (f.role == Role::kColor) {  // PCL's packed float colour: raw bits
      std::uint32_t v;
      std::memcpy(&v, raw, 4);
      return v;
    }
    const double d = as_double(raw, f);
    return std::isfinite(d) && d >= 0 && d < 4294967296.0 ? static_cast<std::uint32_t>(d) : 0;
  }
  std::uint64_t v = 0;
  std::memcpy(&v, raw, static_cast<std::size_t>(f.size));
  return static_cast<std::uint32_t>(v);
}

void store(PointCloud& out, std::size_t i, const Field& f, const unsigned char* raw) {
  switch (f.role) {
    case Role::kX:
      out.x[i] = as_float(raw, f);
      break;
    case Role::kY:
      out.y[i] = as_float(raw, f);
      break;
    case Role::kZ:
      out.z[i] = as_float(raw, f);
      break;
    case Role::kColor:
      out.rgba[i] = as_u32(raw, f);
      break;
    case Role::kLabel:
      out.label[i] = as_u32(raw, f);
      break;
    case Role::kNormalX:
      out.normal_x[i] = as_float(raw, f);
      break;
    case Role::kNormalY:
      out.normal_y[i] = as_float(raw, f);
      break;
    case Role::kNormalZ:
      out.normal_z[i] = as_float(raw, f);
      break;
    case Role::kCurvature:
      out.curvature[i] = as_float(raw, f);
      break;
    case Role::kSkip:
      break;
  }
}

// Decodes an LZF stream (liblzf's format: a control byte below 32 starts a run of c + 1
// literal bytes; otherwise c >> 5 (7: plus the next byte) + 2 bytes are copied from
// ((c & 31) << 8 | next byte) + 1 bytes back) of the field-major binary_compressed payload
// straight into `out`'s arrays, through a 64 KiB ring buffer: the whole decompressed payload is
// never held (LZF looks back at most 8 KiB). Returns the number of bytes decoded, or less than
// `usize` on a corrupt stream.
class FieldMajorLzfSink {
 public:
  FieldMajorLzfSink(const std::vector<Field>& fields, std::size_t n, PointCloud& out)
      : fields_(fields), n_(n), out_(out), ring_(kRing) {}

  std::size_t decode(const unsigned char* ip, const unsigned char* in_end, std::size_t usize) {
    std::size_t op = 0;
    while (ip < in_end) {
      const unsigned c = *ip++;
      if (c < 32) {
        const std::size_t len = c + 1;
        if (static_cast<std::size_t>(in_end - ip) < len || usize - op < len) return op;
        for (std::size_t k = 0; k < len; ++k) ring_[(op + k) & kMask] = ip[k];
        ip += len;
        op += len;
      } else {
        std::size_t len = c >> 5;
        if (len == 7) {
          if (ip >= in_end) return op;
          len += *ip++;
        }
        if (ip >= in_end) return op;
        const std::size_t back = ((static_cast<std::size_t>(c & 0x1f) << 8) | *ip++) + 1;
        len += 2;
        if (back > op || usize - op < len) return op;
        for (std::size_t k = 0; k < len; ++k, ++op) ring_[op & kMask] = ring_[(op - back) & kMask];
      }
      if (op - flushed_ >= kFlushAt) flush(op);
    }
    flush(op);
    return op;
  }

 private:
  static constexpr std::size_t kRing = std::size_t{1} << 16, kMask = kRing - 1;
  static constexpr std::size_t kFlushAt = kRing / 2;  // ≥ 8 KiB window + a token stay intact

  // Stores every element whose bytes are all below `upto` (absolute payload offset).
  void flush(std::size_t upto) {
    unsigned char element[64];
    while (field_ < fields_.size()) {
      const Field& f = fields_[field_];
      const std::size_t stride = static_cast<std::size_t>(f.size) * f.count;
      const std::size_t column = f.offset * n_;  // field-major
      if (f.role == Role::kSkip || stride > sizeof element) {
        if (upto >= column + stride * n_) {
          next_ = n_;
        } else {
          next_ = upto > column ? (upto - column) / stride : 0;
        }
      } else {
        while (next_ < n_ && column + (next_ + 1) * stride <= upto) {
          const std::size_t pos = column + next_ * stride;
          const unsigned char* raw = &ring_[pos & kMask];
          if ((pos & kMask) + stride > kRing) {  // wraps around the ring
            for (std::size_t k = 0; k < stride; ++k) element[k] = ring_[(pos + k) & kMask];
            raw = element;
          }
          store(out_, next_, f, raw);
          ++next_;
        }
      }
      flushed_ = column + next_ * stride;
      if (next_ < n_) return;
      ++field_;
      next_ = 0;
    }
    flushed_ = upto;
  }

  const std::vector<Field>& fields_;
  std::size_t n_;
  PointCloud& out_;
  std::vector<unsigned char> ring_;
  std::size_t field_ = 0, next_ = 0, flushed_ = 0;
};

}  // namespace

Status parse_pcd(std::string_view bytes, PointCloud& out, const char* name,
                 const PcdReadOptions& options) {
  out = PointCloud{std::move(out.x),        std::move(out.y),        std::move(out.z),
                   std::move(out.rgba),     std::move(out.label),    std::move(out.normal_x),
                   std::move(out.normal_y), std::move(out.normal_z), std::move(out.curvature)};
  out.clear();
  std::vector<Field> fields;
  bool have_size = false, have_type = false, have_count = false, have_width = false;
  std::uint64_t width = 0, height = 1, points = 0;
  bool have_points = false, have_height = false;
  std::string data_kind;
  std::size_t pos = 0;
  int line_no = 0;
  std::size_t sizes_n = 0, types_n = 0, counts_n = 0;
  while (pos < bytes.size()) {
    std::size_t eol = bytes.find('\n', pos);
    if (eol == std::string_view::npos) eol = bytes.size();
    std::string_view line = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    auto tok = split_ws(line);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string_view key = tok[0];
    auto bad = [&](const char* what) {
      return Status::make(StatusCode::kInvalidArgument, "%s:%d: %.*s: %s", name, line_no,
                          static_cast<int>(key.size()), key.data(), what);
    };
    if (key == "VERSION") {
      continue;
    } else if (key == "FIELDS" || key == "COLUMNS") {
      fields.clear();
      for (std::size_t i = 1; i < tok.size(); ++i) {
        Field f;
        f.name = std::string(tok[i]);
        fields.push_back(f);
      }
      if (fields.empty()) return bad("no fields");
      if (fields.size() > 1024) return bad("too many fields");
    } else if (key == "SIZE" || key == "TYPE" || key == "COUNT") {
      if (tok.size() - 1 != fields.size())
        return bad("number of entries differs from FIELDS (wrong counts)");
      for (std::size_t i = 1; i < tok.size(); ++i) {
        Field& f = fields[i - 1];
        if (key == "TYPE") {
          if (tok[i].size() != 1 || (tok[i][0] != 'F' && tok[i][0] != 'U' && tok[i][0] != 'I'))
            return Status::make(StatusCode::kInvalidArgument,
                                "%s:%d: TYPE: unknown type '%.*s' for field %s", name, line_no,
                                static_cast<int>(tok[i].size()), tok[i].data(), f.name.c_str());
          f.type = tok[i][0];
        } else {
          int v = 0;
          if (!parse_int(tok[i], v) || v < 1 || v > (key == "SIZE" ? 8 : 65536))
            return Status::make(StatusCode::kInvalidArgument, "%s:%d: %.*s: bad value for field %s",
                                name, line_no, static_cast<int>(key.size()), key.data(),
                                f.name.c_str());
          (key == "SIZE" ? f.size : f.count) = v;
        }
      }
      if (key == "SIZE") have_size = true, sizes_n = tok.size() - 1;
      if (key == "TYPE") have_type = true, types_n = tok.size() - 1;
      if (key == "COUNT") have_count = true, counts_n = tok.size() - 1;
    } else if (key == "WIDTH") {
      if (tok.size() != 2 || !parse_u64(tok[1], width)) return bad("expects one integer");
      have_width = true;
    } else if (key == "HEIGHT") {
      if (tok.size() != 2 || !parse_u64(tok[1], height)) return bad("expects one integer");
      have_height = true;
    } else if (key == "POINTS") {
      if (tok.size() != 2 || !parse_u64(tok[1], points)) return bad("expects one integer");
      have_points = true;
    } else if (key == "VIEWPOINT") {
      if (tok.size() != 8) return bad("expects 7 numbers");
    } else if (key == "DATA") {
      if (tok.size() != 2) return bad("expects ascii, binary or binary_compressed");
      data_kind = std::string(tok[1]);
      break;
    } else {
      return bad("unknown header keyword");
    }
  }
  if (data_kind.empty())
    return Status::make(StatusCode::kDataLoss, "%s: header has no DATA line (truncated?)", name);
  if (fields.empty())
    return Status::make(StatusCode::kInvalidArgument, "%s: header has no FIELDS", name);
  if (!have_size || !have_type)
    return Status::make(StatusCode::kInvalidArgument, "%s: header lacks SIZE or TYPE", name);
  (void)sizes_n, (void)types_n, (void)counts_n, (void)have_count;
  if (!have_width)
    return Status::make(StatusCode::kInvalidArgument, "%s: header lacks WIDTH", name);
  (void)have_height;
  if (!have_points) points = width * height;
  if (width > (1ull << 32) || height > (1ull << 32) || width * height != points)
    return Status::make(
        StatusCode::kInvalidArgument, "%s: WIDTH %llu x HEIGHT %llu != POINTS %llu (wrong counts)",
        name, static_cast<unsigned long long>(width), static_cast<unsigned long long>(height),
        static_cast<unsigned long long>(points));
  if (points > (1ull << 31))
    return Status::make(StatusCode::kOutOfRange, "%s: %llu points is more than supported", name,
                        static_cast<unsigned long long>(points));

  std::size_t row = 0, values_per_point = 0;
  bool has[10] = {};
  for (Field& f : fields) {
    if (f.type == 'F' && f.size != 4 && f.size != 8)
      return Status::make(StatusCode::kInvalidArgument, "%s: field %s: unknown type F with size %d",
                          name, f.name.c_str(), f.size);
    if (f.type != 'F' && f.size != 1 && f.size != 2 && f.size != 4 && f.size != 8)
      return Status::make(StatusCode::kInvalidArgument,
                          "%s: field %s: unknown type %c with size %d", name, f.name.c_str(),
                          f.type, f.size);
    f.offset = row;
    row += static_cast<std::size_t>(f.size) * f.count;
    values_per_point += static_cast<std::size_t>(f.count);
    Role r = Role::kSkip;
    if (f.count == 1) {
      if (f.name == "x")
        r = Role::kX;
      else if (f.name == "y")
        r = Role::kY;
      else if (f.name == "z")
        r = Role::kZ;
      else if ((f.name == "rgb" || f.name == "rgba") && f.size == 4)
        r = Role::kColor;
      else if (f.name == "label")
        r = Role::kLabel;
      else if (f.name == "normal_x")
        r = Role::kNormalX;
      else if (f.name == "normal_y")
        r = Role::kNormalY;
      else if (f.name == "normal_z")
        r = Role::kNormalZ;
      else if (f.name == "curvature")
        r = Role::kCurvature;
    }
    if (r != Role::kSkip && has[static_cast<int>(r)]) r = Role::kSkip;  // first one wins
    has[static_cast<int>(r)] = true;
    f.role = r;
  }
  if (!has[int(Role::kX)] || !has[int(Role::kY)] || !has[int(Role::kZ)])
    return Status::make(StatusCode::kInvalidArgument, "%s: FIELDS must include x, y and z", name);
  if (options.positions_only) {
    for (Field& f : fields)
      if (f.role != Role::kX && f.role != Role::kY && f.role != Role::kZ) f.role = Role::kSkip;
    has[int(Role::kColor)] = has[int(Role::kLabel)] = has[int(Role::kNormalX)] = false;
  }
  out.has_color = has[int(Role::kColor)];
  out.has_label = has[int(Role::kLabel)];
  out.has_normals =
      has[int(Role::kNormalX)] && has[int(Role::kNormalY)] && has[int(Role::kNormalZ)];
  if (!out.has_normals) {
    for (Field& f : fields)
      if (f.role >= Role::kNormalX) f.role = Role::kSkip;
  }
  const std::size_t n = static_cast<std::size_t>(points);
  const std::string_view payload = pos <= bytes.size() ? bytes.substr(pos) : std::string_view{};

  auto finish = [&]() {
    if (out.has_normals && !has[int(Role::kCurvature)])
      std::fill(out.curvature.begin(), out.curvature.end(), NAN);
    out.width = static_cast<std::uint32_t>(width);
    out.height = static_cast<std::uint32_t>(height);
    return Status::ok();
  };

  if (data_kind == "binary") {
    if (row != 0 && payload.size() / row < n)
      return Status::make(StatusCode::kDataLoss,
                          "%s: binary data truncated: %zu bytes for %zu points of %zu bytes", name,
                          payload.size(), n, row);
    out.resize(n);
    const unsigned char* base = reinterpret_cast<const unsigned char*>(payload.data());
    for (const Field& f : fields) {
      if (f.role == Role::kSkip) continue;
      for (std::size_t i = 0; i < n; ++i) store(out, i, f, base + i * row + f.offset);
    }
    return finish();
  }
  if (data_kind == "binary_compressed") {
    if (payload.size() < 8)
      return Status::make(StatusCode::kDataLoss, "%s: binary_compressed data truncated (no sizes)",
                          name);
    std::uint32_t csize = 0, usize = 0;
    std::memcpy(&csize, payload.data(), 4);
    std::memcpy(&usize, payload.data() + 4, 4);
    if (static_cast<std::uint64_t>(usize) != static_cast<std::uint64_t>(row) * n)
      return Status::make(StatusCode::kDataLoss,
                          "%s: binary_compressed: uncompressed size %u != %zu points x %zu bytes "
                          "(wrong counts)",
                          name, usize, n, row);
    if (payload.size() - 8 < csize)
      return Status::make(StatusCode::kDataLoss,
                          "%s: binary_compressed data truncated: %zu of %u compressed bytes", name,
                          payload.size() - 8, csize);
    // LZF expands at most ~100x; refuse sizes no LZF stream of this length can produce.
    if (static_cast<std::uint64_t>(usize) > static_cast<std::uint64_t>(csize) * 128 + 1024)
      return Status::make(StatusCode::kDataLoss,
                          "%s: binary_compressed: %u compressed bytes cannot hold %u bytes", name,
                          csize, usize);
    out.resize(n);
    if (usize > 0) {
      FieldMajorLzfSink sink(fields, n, out);
      const auto* in = reinterpret_cast<const unsigned char*>(payload.data()) + 8;
      const std::size_t got = sink.decode(in, in + csize, usize);
      if (got != usize)
        return Status::make(StatusCode::kDataLoss,
                            "%s: binary_compressed: corrupt LZF data (%zu of %u bytes decoded)",
                            name, got, usize);
    }
    return finish();
  }
  if (data_kind == "ascii") {
    // Every value needs at least one character and one separator.
    if (values_per_point != 0 && payload.size() / (2 * values_per_point) + 1 < n)
      return Status::make(StatusCode::kDataLoss,
                          "%s: ascii data truncated: %zu bytes cannot hold %zu points", name,
                          payload.size(), n);
    out.resize(n);
    std::size_t p = 0, i = 0;
    int data_line = line_no;
    unsigned char raw[8];
    std::vector<std::string_view> tok;
    while (i < n && p < payload.size()) {
      std::size_t eol = payload.find('\n', p);
      if (eol == std::string_view::npos) eol = payload.size();
      std::string_view line = payload.substr(p, eol - p);
      p = eol + 1;
      ++data_line;
      tok = split_ws(line);
      if (tok.empty()) continue;
      if (tok.size() != values_per_point)
        return Status::make(StatusCode::kDataLoss, "%s:%d: %zu values, expected %zu (wrong counts)",
                            name, data_line, tok.size(), values_per_point);
      std::size_t t = 0;
      for (const Field& f : fields) {
        for (int c = 0; c < f.count; ++c, ++t) {
          if (f.role == Role::kSkip) continue;
          std::memset(raw, 0, sizeof(raw));
          if (!parse_token(tok[t], f, raw))
            return Status::make(StatusCode::kDataLoss, "%s:%d: field %s: cannot parse '%.*s'", name,
                                data_line, f.name.c_str(), static_cast<int>(tok[t].size()),
                                tok[t].data());
          store(out, i, f, raw);
        }
      }
      ++i;
    }
    if (i < n)
      return Status::make(StatusCode::kDataLoss, "%s: ascii data truncated: %zu of %zu points",
                          name, i, n);
    return finish();
  }
  return Status::make(StatusCode::kInvalidArgument, "%s: DATA: unknown encoding '%s'", name,
                      data_kind.c_str());
}

Status read_pcd(const std::string& path, PointCloud& out, const PcdReadOptions& options) {
  // One read of exactly the file's size (a stream iterator would grow the string by doubling).
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0)
    return Status::make(StatusCode::kNotFound, "%s: cannot open", path.c_str());
  if (!S_ISREG(info.st_mode))
    return Status::make(StatusCode::kDataLoss, "%s: read error (not a regular file)", path.c_str());
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return Status::make(StatusCode::kNotFound, "%s: cannot open", path.c_str());
  std::string bytes(static_cast<std::size_t>(info.st_size), '\0');
  const bool ok = std::fread(bytes.data(), 1, bytes.size(), f) == bytes.size();
  std::fclose(f);
  if (!ok) return Status::make(StatusCode::kDataLoss, "%s: read error", path.c_str());
  return parse_pcd(bytes, out, path.c_str(), options);
}

Status serialise_pcd(const PointCloud& cloud, PcdEncoding encoding, std::string& bytes) {
  struct OutField {
    const char* name;
    char type;
    const void* data;
  };
  std::vector<OutField> fields = {
      {"x", 'F', cloud.x.data()}, {"y", 'F', cloud.y.data()}, {"z", 'F', cloud.z.data()}};
  const std::size_t n = cloud.size();
  if (cloud.has_color && cloud.rgba.size() == n) fields.push_back({"rgba", 'U', cloud.rgba.data()});
  if (cloud.has_label && cloud.label.size() == n)
    fields.push_back({"label", 'U', cloud.label.data()});
  if (cloud.has_normals && cloud.normal_x.size() == n && cloud.curvature.size() == n) {
    fields.push_back({"normal_x", 'F', cloud.normal_x.data()});
    fields.push_back({"normal_y", 'F', cloud.normal_y.data()});
    fields.push_back({"normal_z", 'F', cloud.normal_z.data()});
    fields.push_back({"curvature", 'F', cloud.curvature.data()});
  }
  if (cloud.y.size() != n || cloud.z.size() != n)
    return Status(StatusCode::kInvalidArgument, "write_pcd: x, y, z sizes differ");
  const bool organised = cloud.height > 1 && std::size_t{cloud.width} * cloud.height == n;
  std::ostringstream h;
  h << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS";
  for (auto& f : fields) h << ' ' << f.name;
  h << "\nSIZE";
  for (std::size_t i = 0; i < fields.size(); ++i) h << " 4";
  h << "\nTYPE";
  for (auto& f : fields) h << ' ' << f.type;
  h << "\nCOUNT";
  for (std::size_t i = 0; i < fields.size(); ++i) h << " 1";
  h << "\nWIDTH " << (organised ? cloud.width : n) << "\nHEIGHT " << (organised ? cloud.height : 1)
    << "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << n << "\nDATA "
    << (encoding == PcdEncoding::kAscii    ? "ascii"
        : encoding == PcdEncoding::kBinary ? "binary"
                                           : "binary_compressed")
    << "\n";
  bytes = h.str();
  const std::size_t row = 4 * fields.size();
  if (encoding == PcdEncoding::kAscii) {
    char buf[32];
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t f = 0; f < fields.size(); ++f) {
        if (f) bytes += ' ';
        if (fields[f].type == 'F') {
          const float v = static_cast<const float*>(fields[f].data)[i];
          if (std::isnan(v)) {
            bytes += "nan";
            continue;
          }
          auto [p, ec] = std::to_chars(buf, buf + sizeof(buf), v);  // shortest round trip
          bytes.append(buf, p);
        } else {
          auto [p, ec] = std::to_chars(buf, buf + sizeof(buf),
                                       static_cast<const std::uint32_t*>(fields[f].data)[i]);
          bytes.append(buf, p);
        }
      }
      bytes += '\n';
    }
    return Status::ok();
  }
  if (encoding == PcdEncoding::kBinary) {
    const std::size_t start = bytes.size();
    bytes.resize(start + row * n);
    char* dst = bytes.data() + start;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t f = 0; f < fields.size(); ++f)
        std::memcpy(dst + i * row + 4 * f, static_cast<const char*>(fields[f].data) + 4 * i, 4);
    return Status::ok();
  }
  std::vector<char> raw(row * n);
  for (std::size_t f = 0; f < fields.size(); ++f)
    if (n) std::memcpy(raw.data() + 4 * f * n, fields[f].data, 4 * n);
  if (raw.size() > std::numeric_limits<std::uint32_t>::max() / 2)
    return Status(StatusCode::kOutOfRange, "write_pcd: cloud too large for binary_compressed");
  std::vector<char> packed(raw.size() + raw.size() / 16 + 64);
  std::uint32_t csize = 0;
  if (!raw.empty()) {
    csize = lzf_compress(raw.data(), static_cast<unsigned int>(raw.size()), packed.data(),
                         static_cast<unsigned int>(packed.size()));
    if (csize == 0) return Status(StatusCode::kInternal, "write_pcd: LZF compression failed");
  }
  const std::uint32_t usize = static_cast<std::uint32_t>(raw.size());
  bytes.append(reinterpret_cast<const char*>(&csize), 4);
  bytes.append(reinterpret_cast<const char*>(&usize), 4);
  bytes.append(packed.data(), csize);
  return Status::ok();
}

Status write_pcd(const std::string& path, const PointCloud& cloud, PcdEncoding encoding) {
  std::string bytes;
  ALIGHT_RETURN_IF_ERROR(serialise_pcd(cloud, encoding, bytes));
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return Status::make(StatusCode::kNotFound, "%s: cannot create", path.c_str());
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!f) return Status::make(StatusCode::kDataLoss, "%s: write failed", path.c_str());
  return Status::ok();
}

}  // namespace alight::kernels

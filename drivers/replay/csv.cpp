#include "csv.hpp"

#include <sys/stat.h>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <fstream>

namespace alight::drivers::replay {
namespace {
std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t' || s[a] == '\r')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t' || s[b - 1] == '\r')) --b;
  return s.substr(a, b - a);
}
}  // namespace

bool read_csv(const std::string& path, std::vector<CsvLine>* lines, bool* truncated_last) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  *truncated_last = !text.empty() && text.back() != '\n';
  lines->clear();
  std::size_t pos = 0;
  int number = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string line = trim(text.substr(pos, end - pos));
    ++number;
    pos = end + 1;
    if (line.empty() || line[0] == '#') continue;
    CsvLine l;
    l.line = number;
    std::size_t a = 0;
    for (;;) {
      const std::size_t c = line.find(',', a);
      l.fields.push_back(trim(line.substr(a, c == std::string::npos ? std::string::npos : c - a)));
      if (c == std::string::npos) break;
      a = c + 1;
    }
    lines->push_back(std::move(l));
  }
  return true;
}

bool parse_int64(const std::string& s, long long* out) {
  if (s.empty()) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return ec == std::errc() && p == s.data() + s.size();
}

bool parse_double(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*out);
}

std::string parse_image_row(const CsvLine& l, TimeNs* stamp, std::string* file) {
  if (l.fields.size() != 2)
    return "expected 2 fields 'timestamp,filename', found " + std::to_string(l.fields.size());
  long long t = 0;
  if (!parse_int64(l.fields[0], &t) || t < 0)
    return "bad timestamp '" + l.fields[0] + "' (integer nanoseconds)";
  // A file name in the stream's data/ folder: not a path, not the folder itself or its parent,
  // and no NUL byte (the file system would read the name up to it).
  const std::string& f = l.fields[1];
  if (f.find('\0') != std::string::npos) return "bad filename: it holds a NUL byte";
  if (f.empty() || f == "." || f == ".." || f.find('/') != std::string::npos)
    return "bad filename '" + f + "'";
  *stamp = t;
  *file = l.fields[1];
  return {};
}

std::string parse_pose_row(const CsvLine& l, Pose* pose, bool extra_fields_ok) {
  if (l.fields.size() != 8 && !(extra_fields_ok && l.fields.size() > 8))
    return std::string("expected ") + (extra_fields_ok ? "at least " : "") +
           "8 fields 't,px,py,pz,qw,qx,qy,qz', found " + std::to_string(l.fields.size());
  long long t = 0;
  if (!parse_int64(l.fields[0], &t) || t < 0) return "bad timestamp '" + l.fields[0] + "'";
  double v[7];
  for (int k = 0; k < 7; ++k)
    if (!parse_double(l.fields[k + 1], &v[k]))
      return "bad number '" + l.fields[k + 1] + "' in field " + std::to_string(k + 2);
  const Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
  if (std::abs(q.norm() - 1.0) > 1e-3)
    return "quaternion norm " + std::to_string(q.norm()) + " is not 1";
  pose->stamp_ns = t;
  pose->T_W_B = Transform::Identity();
  pose->T_W_B.linear() = q.normalized().toRotationMatrix();
  pose->T_W_B.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return {};
}

std::string pose_csv_path(const std::string& dir, bool euroc) {
  return dir + (euroc ? "/state_groundtruth_estimate0/data.csv" : "/pose/data.csv");
}

bool file_exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

}  // namespace alight::drivers::replay

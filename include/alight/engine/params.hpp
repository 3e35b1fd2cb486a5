// Stage parameters: a plain Config struct with in-class defaults, described once by a
// ParamTable so that YAML can fill it with checks. Errors name file:line and the key.
//
//   struct Config { double leaf_size_m = 0.1; int min_points = 1; };
//   static void declare(ParamTable<Config>& t) {
//     t.add("leaf_size_m", &Config::leaf_size_m, "m", "voxel edge length", 1e-4, 100.0);
//   }
#pragma once

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "alight/status.hpp"

namespace alight::engine {

// Where a YAML node came from, for error messages.
struct SourceLoc {
  std::string file;
  int line = 0;  // 1-based; 0 if unknown
  std::string where() const {
    std::ostringstream os;
    os << (file.empty() ? "<graph>" : file);
    if (line > 0) os << ":" << line;
    return os.str();
  }
};

// A missing key's node (`map["absent"]`) has no position, and asking yaml-cpp for one throws:
// it gets the file alone. Callers that can name the parent's line do so instead.
inline SourceLoc loc_of(const std::string& file, const YAML::Node& n) {
  if (!n.IsDefined()) return SourceLoc{file, 0};
  return SourceLoc{file, n.Mark().line >= 0 ? n.Mark().line + 1 : 0};
}

struct ParamInfo {
  std::string key, unit, help, default_text, range_text;
};

template <class C>
class ParamTable {
 public:
  static constexpr double kInf = std::numeric_limits<double>::infinity();

  ParamTable& add(const char* key, double C::*f, const char* unit, const char* help,
                  double lo = -kInf, double hi = kInf) {
    return add_number<double>(key, f, unit, help, lo, hi);
  }
  ParamTable& add(const char* key, float C::*f, const char* unit, const char* help,
                  double lo = -kInf, double hi = kInf) {
    return add_number<float>(key, f, unit, help, lo, hi);
  }
  ParamTable& add(const char* key, int C::*f, const char* unit, const char* help, double lo = -kInf,
                  double hi = kInf) {
    return add_number<int>(key, f, unit, help, lo, hi);
  }
  ParamTable& add(const char* key, std::int64_t C::*f, const char* unit, const char* help,
                  double lo = -kInf, double hi = kInf) {
    return add_number<std::int64_t>(key, f, unit, help, lo, hi);
  }
  ParamTable& add(const char* key, bool C::*f, const char* help) {
    entries_.push_back({{key, "", help, "", "true|false"},
                        [f](const YAML::Node& n, C& c, const SourceLoc&) {
                          bool v;
                          if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v))
                            return error(n, "expected true or false");
                          c.*f = v;
                          return Status::ok();
                        },
                        [f](const C& c) { return std::string(c.*f ? "true" : "false"); }});
    return *this;
  }
  ParamTable& add(const char* key, std::string C::*f, const char* help,
                  std::vector<std::string> choices = {}) {
    std::string range;
    for (const auto& ch : choices) range += (range.empty() ? "" : "|") + ch;
    entries_.push_back({{key, "", help, "", range},
                        [f, choices, key](const YAML::Node& n, C& c, const SourceLoc&) {
                          if (!n.IsScalar()) return error(n, "expected a string");
                          std::string v = n.Scalar();
                          if (!choices.empty()) {
                            bool ok = false;
                            for (const auto& ch : choices) ok = ok || ch == v;
                            if (!ok)
                              return error(n, ("'" + v + "' is not one of the choices").c_str());
                          }
                          c.*f = v;
                          (void)key;
                          return Status::ok();
                        },
                        [f](const C& c) { return c.*f; }});
    return *this;
  }

  // Fills cfg from a YAML map. Unknown keys, wrong types and shapes, non-finite and
  // out-of-range values fail with a Status; nothing here throws (no unchecked as<>()).
  Status apply(const YAML::Node& params, C& cfg, const std::string& file,
               const std::string& node_name) const {
    if (!params || params.IsNull()) return Status::ok();
    if (!params.IsMap())
      return Status::make(StatusCode::kInvalidArgument, "%s: node '%s': params: expected a map",
                          loc_of(file, params).where().c_str(), node_name.c_str());
    for (auto it = params.begin(); it != params.end(); ++it) {
      // A sequence or map as a key (`? [a] : 1`) is valid YAML; as<std::string>() would throw.
      if (!it->first.IsScalar())
        return Status::make(StatusCode::kInvalidArgument,
                            "%s: node '%s': params: a parameter name must be a string",
                            loc_of(file, it->first).where().c_str(), node_name.c_str());
      const std::string key = it->first.Scalar();
      const Entry* e = find(key);
      if (!e) {
        std::string known;
        for (const auto& x : entries_) known += (known.empty() ? "" : ", ") + x.info.key;
        return Status::make(
            StatusCode::kInvalidArgument, "%s: node '%s': unknown parameter '%s' (known: %s)",
            loc_of(file, it->first).where().c_str(), node_name.c_str(), key.c_str(), known.c_str());
      }
      // An empty value (`key:` then a newline) is marked by yaml-cpp where the next token
      // starts, a line late; the key is where the user looks.
      SourceLoc at = loc_of(file, it->second.IsNull() ? it->first : it->second);
      Status s = e->set(it->second, cfg, at);
      if (!s.is_ok())
        return Status::make(s.code(), "%s: node '%s': parameter '%s': %s", at.where().c_str(),
                            node_name.c_str(), key.c_str(), s.message());
    }
    return Status::ok();
  }

  std::vector<ParamInfo> describe(const C& defaults = C{}) const {
    std::vector<ParamInfo> out;
    for (const auto& e : entries_) {
      ParamInfo i = e.info;
      i.default_text = e.show(defaults);
      out.push_back(i);
    }
    return out;
  }

 private:
  struct Entry {
    ParamInfo info;
    std::function<Status(const YAML::Node&, C&, const SourceLoc&)> set;
    std::function<std::string(const C&)> show;
  };

  // apply() prefixes file:line, node and parameter. A non-scalar is named by its shape: its
  // Scalar() is empty, and "got ''" would hide that a list or map was written.
  static Status error(const YAML::Node& n, const char* what,
                      StatusCode code = StatusCode::kInvalidArgument) {
    if (n.IsScalar()) return Status::make(code, "%s (got '%s')", what, n.Scalar().c_str());
    const char* shape = n.IsSequence() ? "a sequence" : n.IsMap() ? "a map" : "null";
    return Status::make(code, "%s (got %s)", what, shape);
  }

  // Why a value did not convert to V. yaml-cpp reports an overflowing literal (`1e20` or
  // `3000000000` for an int, `1e39` for a float) just as unconvertible; saying "outside the
  // range" instead points at the value, not at its spelling.
  template <class V>
  static Status number_error(const YAML::Node& n) {
    constexpr bool integral = std::is_integral_v<V>;
    double d = 0;
    const bool overflow = n.IsScalar() && YAML::convert<double>::decode(n, d) && std::isfinite(d) &&
                          (!integral || d == std::floor(d)) &&
                          (d < static_cast<double>(std::numeric_limits<V>::lowest()) ||
                           d > static_cast<double>(std::numeric_limits<V>::max()));
    if (!overflow) {
      if constexpr (!integral) return error(n, "expected a number");
      char what[48];
      std::snprintf(what, sizeof(what), "expected a number: a %d-bit integer",
                    static_cast<int>(8 * sizeof(V)));
      return error(n, what);
    }
    if constexpr (integral)
      return Status::make(StatusCode::kOutOfRange, "%s is outside the range of a %d-bit integer",
                          n.Scalar().c_str(), static_cast<int>(8 * sizeof(V)));
    else
      return Status::make(StatusCode::kOutOfRange, "%s is outside the range of a %d-bit float",
                          n.Scalar().c_str(), static_cast<int>(8 * sizeof(V)));
  }

  template <class V>
  ParamTable& add_number(const char* key, V C::*f, const char* unit, const char* help, double lo,
                         double hi) {
    std::ostringstream range;
    range << "[" << lo << ", " << hi << "]";
    entries_.push_back({{key, unit, help, "", range.str()},
                        [f, lo, hi](const YAML::Node& n, C& c, const SourceLoc&) {
                          V v{};
                          if (!n.IsScalar() || !YAML::convert<V>::decode(n, v))
                            return number_error<V>(n);
                          // yaml-cpp decodes .nan, .inf and -.inf; NaN fails no comparison
                          // and an infinity passes an open-ended range, so test first.
                          if constexpr (std::is_floating_point_v<V>)
                            if (!std::isfinite(v)) return error(n, "expected a finite number");
                          if (static_cast<double>(v) < lo || static_cast<double>(v) > hi)
                            return Status::make(StatusCode::kOutOfRange, "%s is outside [%g, %g]",
                                                n.Scalar().c_str(), lo, hi);
                          c.*f = v;
                          return Status::ok();
                        },
                        [f](const C& c) {
                          std::ostringstream os;
                          os << c.*f;
                          return os.str();
                        }});
    return *this;
  }

  const Entry* find(const std::string& key) const {
    for (const auto& e : entries_)
      if (e.info.key == key) return &e;
    return nullptr;
  }

  std::vector<Entry> entries_;
};

}  // namespace alight::engine

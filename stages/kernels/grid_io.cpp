#include "alight/kernels/grid_io.hpp"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

namespace alight::kernels {
namespace {

static_assert(std::endian::native == std::endian::little, "the sidecar format is little-endian");

constexpr char kMagic[8] = {'A', 'L', 'G', 'T', 'L', 'O', 'D', '1'};
constexpr std::int64_t kMaxImageCells = std::int64_t{1} << 30;

std::string dir_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

std::string stem_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  std::string name = slash == std::string::npos ? path : path.substr(slash + 1);
  const auto dot = name.find_last_of('.');
  return dot == std::string::npos ? name : name.substr(0, dot);
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::string unquote(const std::string& s) {
  if (s.size() >= 2 && (s.front() == '"' || s.front() == '\'') && s.back() == s.front())
    return s.substr(1, s.size() - 2);
  return s;
}

bool parse_double(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  *out = std::strtod(s.c_str(), &end);
  return errno == 0 && end == s.c_str() + s.size() && std::isfinite(*out);
}

struct YamlValue {
  std::string text;
  int line = 0;
};

// map_server's YAML is flat `key: value`; anything else is reported, not guessed at.
Status read_flat_yaml(const std::string& path, std::map<std::string, YamlValue>* out) {
  std::ifstream in(path);
  if (!in) return Status::make(StatusCode::kNotFound, "%s: cannot open", path.c_str());
  std::string raw;
  for (int line = 1; std::getline(in, raw); ++line) {
    std::string s = raw;
    bool in_quote = false;
    for (std::size_t i = 0; i < s.size(); ++i) {  // strip comments outside quotes
      if (s[i] == '"' || s[i] == '\'') in_quote = !in_quote;
      if (s[i] == '#' && !in_quote) {
        s.resize(i);
        break;
      }
    }
    s = trim(s);
    if (s.empty() || s == "---") continue;
    const auto colon = s.find(':');
    if (colon == std::string::npos || colon == 0)
      return Status::make(StatusCode::kInvalidArgument, "%s:%d: expected 'key: value'",
                          path.c_str(), line);
    const std::string key = trim(s.substr(0, colon));
    (*out)[key] = YamlValue{unquote(trim(s.substr(colon + 1))), line};
  }
  return Status::ok();
}

struct MapYaml {
  std::string image, logodds;
  double resolution = 0, origin[3] = {0, 0, 0}, occupied_thresh = 0, free_thresh = 0;
  int negate = 0;
  bool trinary = true;
};

Status parse_map_yaml(const std::string& path, MapYaml* m) {
  std::map<std::string, YamlValue> kv;
  ALIGHT_RETURN_IF_ERROR(read_flat_yaml(path, &kv));
  auto need = [&](const char* key, const YamlValue** v) -> Status {
    auto it = kv.find(key);
    if (it == kv.end())
      return Status::make(StatusCode::kInvalidArgument, "%s: %s: missing", path.c_str(), key);
    *v = &it->second;
    return Status::ok();
  };
  auto number = [&](const char* key, double* out) -> Status {
    const YamlValue* v = nullptr;
    ALIGHT_RETURN_IF_ERROR(need(key, &v));
    if (!parse_double(v->text, out))
      return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s: '%s' is not a number",
                          path.c_str(), v->line, key, v->text.c_str());
    return Status::ok();
  };
  const YamlValue* v = nullptr;
  ALIGHT_RETURN_IF_ERROR(need("image", &v));
  m->image = v->text;
  if (m->image.empty())
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: image: empty", path.c_str(), v->line);
  ALIGHT_RETURN_IF_ERROR(number("resolution", &m->resolution));
  if (!(m->resolution > 0))
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: resolution: must be > 0",
                        path.c_str(), kv["resolution"].line);
  ALIGHT_RETURN_IF_ERROR(need("origin", &v));
  {
    std::string t = v->text;
    if (t.size() < 2 || t.front() != '[' || t.back() != ']')
      return Status::make(StatusCode::kInvalidArgument,
                          "%s:%d: origin: expected [x, y, yaw], got '%s'", path.c_str(), v->line,
                          t.c_str());
    std::stringstream ss(t.substr(1, t.size() - 2));
    std::string item;
    int n = 0;
    while (std::getline(ss, item, ',')) {
      if (n == 3 || !parse_double(trim(item), &m->origin[n]))
        return Status::make(StatusCode::kInvalidArgument,
                            "%s:%d: origin: expected three numbers [x, y, yaw], got '%s'",
                            path.c_str(), v->line, t.c_str());
      ++n;
    }
    if (n != 3)
      return Status::make(StatusCode::kInvalidArgument,
                          "%s:%d: origin: expected three numbers [x, y, yaw], got '%s'",
                          path.c_str(), v->line, t.c_str());
  }
  double negate = 0;
  ALIGHT_RETURN_IF_ERROR(number("negate", &negate));
  if (negate != 0 && negate != 1)
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: negate: must be 0 or 1", path.c_str(),
                        kv["negate"].line);
  m->negate = static_cast<int>(negate);
  ALIGHT_RETURN_IF_ERROR(number("occupied_thresh", &m->occupied_thresh));
  ALIGHT_RETURN_IF_ERROR(number("free_thresh", &m->free_thresh));
  if (!(m->free_thresh >= 0 && m->free_thresh < m->occupied_thresh && m->occupied_thresh <= 1))
    return Status::make(StatusCode::kInvalidArgument,
                        "%s:%d: free_thresh/occupied_thresh: need 0 <= free < occupied <= 1",
                        path.c_str(), kv["free_thresh"].line);
  if (auto it = kv.find("mode"); it != kv.end()) {
    if (it->second.text == "scale") {
      m->trinary = false;
    } else if (it->second.text != "trinary") {
      return Status::make(StatusCode::kInvalidArgument,
                          "%s:%d: mode: '%s' is not supported (trinary or scale)", path.c_str(),
                          it->second.line, it->second.text.c_str());
    }
  }
  if (auto it = kv.find("logodds"); it != kv.end()) m->logodds = it->second.text;
  return Status::ok();
}

// Reads one whitespace-separated PGM header token, skipping '#' comments.
bool pgm_token(std::istream& in, std::string* tok) {
  tok->clear();
  int c;
  while ((c = in.get()) != EOF) {
    if (c == '#') {
      while ((c = in.get()) != EOF && c != '\n') {
      }
      continue;
    }
    if (std::isspace(c)) {
      if (!tok->empty()) return true;
      continue;
    }
    tok->push_back(static_cast<char>(c));
  }
  return !tok->empty();
}

Status read_pgm(const std::string& path, int* w, int* h, std::vector<std::uint8_t>* pix) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::make(StatusCode::kNotFound, "%s: cannot open", path.c_str());
  std::string magic, sw, sh, smax;
  if (!pgm_token(in, &magic) || magic != "P5")
    return Status::make(StatusCode::kDataLoss, "%s: not a binary PGM (magic P5)", path.c_str());
  if (!pgm_token(in, &sw) || !pgm_token(in, &sh) || !pgm_token(in, &smax))
    return Status::make(StatusCode::kDataLoss, "%s: truncated header", path.c_str());
  char* end;
  const long lw = std::strtol(sw.c_str(), &end, 10);
  const long lh = std::strtol(sh.c_str(), &end, 10);
  const long lmax = std::strtol(smax.c_str(), &end, 10);
  if (lw <= 0 || lh <= 0 || lw * lh > kMaxImageCells)
    return Status::make(StatusCode::kDataLoss, "%s: bad size %s x %s", path.c_str(), sw.c_str(),
                        sh.c_str());
  if (lmax != 255)
    return Status::make(StatusCode::kDataLoss, "%s: maxval %s, only 255 is supported", path.c_str(),
                        smax.c_str());
  *w = static_cast<int>(lw);
  *h = static_cast<int>(lh);
  pix->resize(static_cast<std::size_t>(lw * lh));
  in.read(reinterpret_cast<char*>(pix->data()), static_cast<std::streamsize>(pix->size()));
  if (in.gcount() != static_cast<std::streamsize>(pix->size()))
    return Status::make(StatusCode::kDataLoss, "%s: truncated: %lld of %zu pixel bytes",
                        path.c_str(), static_cast<long long>(in.gcount()), pix->size());
  return Status::ok();
}

template <class T>
void put(std::ofstream& out, const T& v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <class T>
bool get(std::ifstream& in, T* v) {
  in.read(reinterpret_cast<char*>(v), sizeof(T));
  return in.gcount() == sizeof(T);
}

}  // namespace

int pgm_value_of(std::int16_t q) {
  if (q == GridMap::kUnknownLogOdds) return kPgmUnknown;
  const double v = 255.0 * GridMap::q_to_probability(q);
  int r = static_cast<int>(std::lround(v));
  if (r == kPgmUnknown) r = v < kPgmUnknown ? kPgmUnknown - 1 : kPgmUnknown + 1;
  return r;
}

// The log-odds a saved map gets, with the terrain verdict folded in so that a reader of the
// files (map_server, load_map) sees what the assessor sees: a terrain hazard is saved at
// p_clamp_min; a semantically safe cell whose terrain is undecided just below the threshold.
std::int16_t effective_q(const GridMap& grid, std::int16_t q, Terrain t) {
  if (!grid.terrain_enabled() || q == GridMap::kUnknownLogOdds || t == Terrain::kFlat) return q;
  if (t == Terrain::kHazard) return grid.clamp_min_q();
  return std::min<std::int16_t>(q, static_cast<std::int16_t>(grid.safe_threshold_q() - 1));
}

Status save_map(const GridMap& grid, const std::string& yaml_path) {
  const CellBox box = grid.tiles_box();
  if (box.empty())
    return Status::make(StatusCode::kFailedPrecondition, "%s: the grid is empty",
                        yaml_path.c_str());
  const std::int64_t w = box.width(), h = box.height();
  if (w * h > kMaxImageCells)
    return Status::make(StatusCode::kOutOfRange, "%s: map of %lld x %lld cells is too large",
                        yaml_path.c_str(), static_cast<long long>(w), static_cast<long long>(h));
  // Gather row-major from the lowest y, tile by tile.
  std::vector<std::int16_t> lo(static_cast<std::size_t>(w * h), GridMap::kUnknownLogOdds);
  std::vector<std::int16_t> hc(lo.size(), GridMap::kUnknownHeight);
  for (std::int32_t s = 0; s < grid.num_tiles(); ++s) {
    const std::int64_t x0 = std::int64_t{grid.tile_x(s)} * GridMap::kTileSide - box.min_x;
    const std::int64_t y0 = std::int64_t{grid.tile_y(s)} * GridMap::kTileSide - box.min_y;
    for (int ly = 0; ly < GridMap::kTileSide; ++ly)
      for (int lx = 0; lx < GridMap::kTileSide; ++lx) {
        const std::size_t i = static_cast<std::size_t>((y0 + ly) * w + x0 + lx);
        lo[i] = effective_q(grid, grid.tile_logodds(s)[ly * GridMap::kTileSide + lx],
                            grid.tile_terrain(s)[ly * GridMap::kTileSide + lx]);
        hc[i] = grid.tile_height(s)[ly * GridMap::kTileSide + lx];
      }
  }
  const std::string dir = dir_of(yaml_path), stem = stem_of(yaml_path);
  const std::string pgm_name = stem + ".pgm", lod_name = stem + ".logodds";
  {
    std::ofstream pgm(dir + pgm_name, std::ios::binary);
    if (!pgm)
      return Status::make(StatusCode::kNotFound, "%s: cannot write", (dir + pgm_name).c_str());
    pgm << "P5\n# alight landing map: value = 255 * p(safe), 205 = unknown\n"
        << w << ' ' << h << "\n255\n";
    std::vector<std::uint8_t> row(static_cast<std::size_t>(w));
    for (std::int64_t r = 0; r < h; ++r) {
      const std::int64_t y = h - 1 - r;
      for (std::int64_t x = 0; x < w; ++x)
        row[x] = static_cast<std::uint8_t>(pgm_value_of(lo[y * w + x]));
      pgm.write(reinterpret_cast<const char*>(row.data()), w);
    }
    if (!pgm)
      return Status::make(StatusCode::kDataLoss, "%s: write failed", (dir + pgm_name).c_str());
  }
  {
    std::ofstream f(dir + lod_name, std::ios::binary);
    if (!f)
      return Status::make(StatusCode::kNotFound, "%s: cannot write", (dir + lod_name).c_str());
    f.write(kMagic, sizeof(kMagic));
    put(f, std::uint32_t{1});
    put(f, static_cast<std::int32_t>(w));
    put(f, static_cast<std::int32_t>(h));
    put(f, box.min_x);
    put(f, box.min_y);
    put(f, grid.config().cell_size_m);
    put(f, GridMap::kLogOddsScale);
    f.write(reinterpret_cast<const char*>(lo.data()), static_cast<std::streamsize>(lo.size() * 2));
    f.write(reinterpret_cast<const char*>(hc.data()), static_cast<std::streamsize>(hc.size() * 2));
    if (!f)
      return Status::make(StatusCode::kDataLoss, "%s: write failed", (dir + lod_name).c_str());
  }
  std::ofstream y(yaml_path);
  if (!y) return Status::make(StatusCode::kNotFound, "%s: cannot write", yaml_path.c_str());
  char buf[512];
  const double res = grid.config().cell_size_m;
  std::snprintf(buf, sizeof(buf),
                "# alight landing map (map_server convention: occupancy = 1 - p(safe))\n"
                "image: %s\nresolution: %.12g\norigin: [%.12g, %.12g, 0.0]\nnegate: 0\n"
                "occupied_thresh: 0.5\nfree_thresh: 0.05\nmode: scale\n"
                "# lossless int16 log-odds and heights (alight extension)\nlogodds: %s\n",
                pgm_name.c_str(), res, box.min_x * res, box.min_y * res, lod_name.c_str());
  y << buf;
  if (!y) return Status::make(StatusCode::kDataLoss, "%s: write failed", yaml_path.c_str());
  return Status::ok();
}

Status load_map(const std::string& yaml_path, GridMap* grid) {
  MapYaml m;
  ALIGHT_RETURN_IF_ERROR(parse_map_yaml(yaml_path, &m));
  const double res = grid->config().cell_size_m;
  if (std::fabs(m.resolution - res) > 1e-9 * res)
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: resolution: %g does not match the grid's cell_size_m %g",
                        yaml_path.c_str(), m.resolution, res);
  if (std::fabs(m.origin[2]) > 1e-9)
    return Status::make(StatusCode::kInvalidArgument, "%s: origin: yaw %g is not supported (0)",
                        yaml_path.c_str(), m.origin[2]);
  const double ox = m.origin[0] / res, oy = m.origin[1] / res;
  if (std::fabs(ox - std::round(ox)) > 1e-6 || std::fabs(oy - std::round(oy)) > 1e-6 ||
      std::fabs(ox) > 5e8 || std::fabs(oy) > 5e8)
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: origin: [%g, %g] is not on the %g m cell grid", yaml_path.c_str(),
                        m.origin[0], m.origin[1], res);
  const auto min_x = static_cast<std::int32_t>(std::lround(ox));
  const auto min_y = static_cast<std::int32_t>(std::lround(oy));
  const std::string dir = dir_of(yaml_path);
  const std::string image = m.image.front() == '/' ? m.image : dir + m.image;
  int w = 0, h = 0;
  std::vector<std::uint8_t> pix;
  ALIGHT_RETURN_IF_ERROR(read_pgm(image, &w, &h, &pix));

  std::vector<std::int16_t> lo, hc;
  if (!m.logodds.empty()) {
    const std::string path = m.logodds.front() == '/' ? m.logodds : dir + m.logodds;
    std::ifstream f(path, std::ios::binary);
    if (!f) return Status::make(StatusCode::kNotFound, "%s: cannot open", path.c_str());
    char magic[8];
    std::uint32_t version;
    std::int32_t fw, fh, fx, fy;
    double cell;
    float scale;
    f.read(magic, sizeof(magic));
    if (f.gcount() != 8 || std::memcmp(magic, kMagic, 8) != 0)
      return Status::make(StatusCode::kDataLoss, "%s: not an alight log-odds file", path.c_str());
    if (!get(f, &version) || !get(f, &fw) || !get(f, &fh) || !get(f, &fx) || !get(f, &fy) ||
        !get(f, &cell) || !get(f, &scale))
      return Status::make(StatusCode::kDataLoss, "%s: truncated header", path.c_str());
    if (version != 1)
      return Status::make(StatusCode::kDataLoss, "%s: version %u, expected 1", path.c_str(),
                          version);
    if (fw != w || fh != h || fx != min_x || fy != min_y || std::fabs(cell - res) > 1e-9 * res ||
        scale != GridMap::kLogOddsScale)
      return Status::make(StatusCode::kDataLoss,
                          "%s: header (%d x %d at %d, %d) does not match %s and its image",
                          path.c_str(), fw, fh, fx, fy, yaml_path.c_str());
    lo.resize(static_cast<std::size_t>(w) * h);
    hc.resize(lo.size());
    f.read(reinterpret_cast<char*>(lo.data()), static_cast<std::streamsize>(lo.size() * 2));
    f.read(reinterpret_cast<char*>(hc.data()), static_cast<std::streamsize>(hc.size() * 2));
    if (!f) return Status::make(StatusCode::kDataLoss, "%s: truncated cell data", path.c_str());
  } else {
    lo.assign(static_cast<std::size_t>(w) * h, GridMap::kUnknownLogOdds);
    hc.assign(lo.size(), GridMap::kUnknownHeight);
    for (int r = 0; r < h; ++r)
      for (int x = 0; x < w; ++x) {
        const int v = pix[static_cast<std::size_t>(r) * w + x];
        if (v == kPgmUnknown) continue;
        const double occ = m.negate ? v / 255.0 : (255 - v) / 255.0;
        std::int16_t q = GridMap::kUnknownLogOdds;
        if (m.trinary) {
          if (occ > m.occupied_thresh) q = grid->clamp_min_q();
          if (occ < m.free_thresh) q = grid->clamp_max_q();
        } else {
          q = std::clamp(GridMap::probability_to_q(std::clamp(1.0 - occ, 1e-6, 1.0 - 1e-6)),
                         grid->clamp_min_q(), grid->clamp_max_q());
        }
        lo[static_cast<std::size_t>(h - 1 - r) * w + x] = q;
      }
  }

  // A saved map holds the effective verdicts (save_map), not the elevation they came from, so
  // the loaded grid judges by log-odds alone.
  GridMap::Config config = grid->config();
  config.terrain.enabled = false;
  ALIGHT_RETURN_IF_ERROR(grid->configure(config));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      if (lo[i] == GridMap::kUnknownLogOdds && hc[i] == GridMap::kUnknownHeight) continue;
      const Status s = grid->set_cell(min_x + x, min_y + y, lo[i], hc[i]);
      if (!s) return Status::make(s.code(), "%s: %s", yaml_path.c_str(), s.message());
    }
  return Status::ok();
}

}  // namespace alight::kernels

// calib.yaml: the rig calibration of a dataset.
//
//   cam0: {width: 640, height: 480, fx: .., fy: .., cx: .., cy: .., distortion: [k1, k2, p1, p2,
//   k3]} cam1: {...}     # right stereo camera rgb:  {...} baseline_m: 0.05 T_RGB_S: [16 numbers,
//   row-major 4x4] T_B_S:   [16 numbers, row-major 4x4]
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>

#include "alight/drivers/dataset.hpp"

namespace alight::drivers {
namespace {

void emit_camera(YAML::Emitter& e, const char* name, const PinholeCamera& c) {
  e << YAML::Key << name << YAML::Value << YAML::Flow << YAML::BeginMap;
  e << YAML::Key << "width" << YAML::Value << c.width;
  e << YAML::Key << "height" << YAML::Value << c.height;
  e << YAML::Key << "fx" << YAML::Value << c.fx << YAML::Key << "fy" << YAML::Value << c.fy;
  e << YAML::Key << "cx" << YAML::Value << c.cx << YAML::Key << "cy" << YAML::Value << c.cy;
  e << YAML::Key << "distortion" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (double d : c.distortion) e << d;
  e << YAML::EndSeq << YAML::EndMap;
}

void emit_transform(YAML::Emitter& e, const char* name, const Transform& T) {
  e << YAML::Key << name << YAML::Value << YAML::Flow << YAML::BeginSeq;
  const Eigen::Matrix4d m = T.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) e << m(r, c);
  e << YAML::EndSeq;
}

struct Ctx {
  const std::string& file;
  Status error(const YAML::Node& n, const std::string& key, const std::string& what) const {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s: %s", file.c_str(),
                        n.IsDefined() ? n.Mark().line + 1 : 0, key.c_str(), what.c_str());
  }
  Status number(const YAML::Node& parent, const char* key, const std::string& path,
                double* out) const {
    const YAML::Node n = parent[key];
    if (!n) return error(parent, path + key, "missing");
    try {
      *out = n.as<double>();
    } catch (const YAML::Exception&) {
      return error(n, path + key, "not a number");
    }
    if (!std::isfinite(*out)) return error(n, path + key, "not finite");
    return Status::ok();
  }
  Status camera(const YAML::Node& root, const char* name, PinholeCamera* c) const {
    const YAML::Node n = root[name];
    if (!n || !n.IsMap()) return error(n ? n : root, name, "missing camera");
    const std::string p = std::string(name) + ".";
    double w = 0, h = 0;
    ALIGHT_RETURN_IF_ERROR(number(n, "width", p, &w));
    ALIGHT_RETURN_IF_ERROR(number(n, "height", p, &h));
    ALIGHT_RETURN_IF_ERROR(number(n, "fx", p, &c->fx));
    ALIGHT_RETURN_IF_ERROR(number(n, "fy", p, &c->fy));
    ALIGHT_RETURN_IF_ERROR(number(n, "cx", p, &c->cx));
    ALIGHT_RETURN_IF_ERROR(number(n, "cy", p, &c->cy));
    if (!(w >= 1 && h >= 1 && w <= 16384 && h <= 16384 && w == std::floor(w) && h == std::floor(h)))
      return error(n, p + "width", "image size must be integers in [1, 16384]");
    c->width = static_cast<int>(w);
    c->height = static_cast<int>(h);
    if (!(c->fx > 0 && c->fy > 0)) return error(n["fx"], p + "fx", "focal lengths must be > 0");
    if (!(c->cx >= -0.5 && c->cx <= w - 0.5 && c->cy >= -0.5 && c->cy <= h - 0.5))
      return error(n["cx"], p + "cx", "principal point outside the image");
    c->distortion = {0, 0, 0, 0, 0};
    if (const YAML::Node d = n["distortion"]) {
      if (!d.IsSequence() || d.size() > 5)
        return error(d, p + "distortion", "expected up to 5 numbers k1 k2 p1 p2 k3");
      for (std::size_t k = 0; k < d.size(); ++k) {
        try {
          c->distortion[k] = d[k].as<double>();
        } catch (const YAML::Exception&) {
          return error(d[k], p + "distortion", "not a number");
        }
      }
    }
    return Status::ok();
  }
  Status transform(const YAML::Node& root, const char* name, Transform* T) const {
    const YAML::Node n = root[name];
    if (!n) return error(root, name, "missing");
    if (!n.IsSequence() || n.size() != 16)
      return error(n, name, "expected 16 numbers (row-major 4x4)");
    Eigen::Matrix4d m;
    for (int k = 0; k < 16; ++k) {
      try {
        m(k / 4, k % 4) = n[k].as<double>();
      } catch (const YAML::Exception&) {
        return error(n[k], name, "not a number");
      }
    }
    const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
    if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-4 || R.determinant() < 0)
      return error(n, name, "rotation part is not orthonormal");
    if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9)
      return error(n, name, "last row must be 0 0 0 1");
    if (!m.allFinite()) return error(n, name, "not finite");
    *T = Transform(m);
    return Status::ok();
  }
};

}  // namespace

Status write_calibration(const std::string& path, const RigCalibration& c) {
  YAML::Emitter e;
  e.SetDoublePrecision(17);
  e << YAML::Comment("alight rig calibration: S = left stereo (cam0), x right, y down, z fwd");
  e << YAML::BeginMap;
  emit_camera(e, "cam0", c.left);
  emit_camera(e, "cam1", c.right);
  emit_camera(e, "rgb", c.rgb);
  e << YAML::Key << "baseline_m" << YAML::Value << c.baseline_m;
  emit_transform(e, "T_RGB_S", c.T_RGB_S);
  emit_transform(e, "T_B_S", c.T_B_S);
  e << YAML::EndMap;
  std::ofstream out(path);
  out << e.c_str() << "\n";
  out.close();
  if (!out) return Status::make(StatusCode::kNotFound, "%s: cannot write", path.c_str());
  return Status::ok();
}

Status read_calibration(const std::string& path, RigCalibration* out) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return Status::make(StatusCode::kNotFound, "%s: cannot open", path.c_str());
  } catch (const YAML::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s", path.c_str(), e.mark.line + 1,
                        e.msg.c_str());
  }
  if (!root.IsMap())
    return Status::make(StatusCode::kInvalidArgument, "%s:1: not a mapping", path.c_str());
  Ctx ctx{path};
  RigCalibration c;
  try {
    ALIGHT_RETURN_IF_ERROR(ctx.camera(root, "cam0", &c.left));
    ALIGHT_RETURN_IF_ERROR(ctx.camera(root, "cam1", &c.right));
    ALIGHT_RETURN_IF_ERROR(ctx.camera(root, "rgb", &c.rgb));
    ALIGHT_RETURN_IF_ERROR(ctx.number(root, "baseline_m", "", &c.baseline_m));
    if (!(c.baseline_m > 0 && c.baseline_m < 10))
      return ctx.error(root["baseline_m"], "baseline_m", "must be in (0, 10) m");
    ALIGHT_RETURN_IF_ERROR(ctx.transform(root, "T_RGB_S", &c.T_RGB_S));
    ALIGHT_RETURN_IF_ERROR(ctx.transform(root, "T_B_S", &c.T_B_S));
  } catch (const YAML::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s", path.c_str(), e.mark.line + 1,
                        e.msg.c_str());
  }
  *out = c;
  return Status::ok();
}

}  // namespace alight::drivers

// Readers for EuRoC sensor.yaml, Kalibr camchain.yaml and ROS camera_info, and the stereo
// rectification (formats in include/alight/drivers/calibration_formats.hpp).
#include "alight/drivers/calibration_formats.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <vector>

namespace alight::drivers {
namespace {

// Parses one file; every error is "file:line: field: what".
struct Yaml {
  std::string file;
  YAML::Node root;

  Status load() {
    try {
      root = YAML::LoadFile(file);
    } catch (const YAML::BadFile&) {
      return Status::make(StatusCode::kNotFound, "%s: cannot open", file.c_str());
    } catch (const YAML::Exception& e) {
      return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s", file.c_str(), e.mark.line + 1,
                          e.msg.c_str());
    }
    if (!root.IsMap())
      return Status::make(StatusCode::kInvalidArgument, "%s:1: not a mapping", file.c_str());
    return Status::ok();
  }
  static int line_of(const YAML::Node& n) { return n.IsDefined() ? n.Mark().line + 1 : 0; }
  Status error(const YAML::Node& n, const std::string& field, const std::string& what) const {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s: %s", file.c_str(), line_of(n),
                        field.c_str(), what.c_str());
  }
  // A required child; a missing one names the parent's line.
  Status child(const YAML::Node& parent, const std::string& key, const std::string& field,
               YAML::Node* out) const {
    if (!parent.IsMap()) return error(parent, field, "expected a mapping");
    const YAML::Node n = parent[key];
    if (!n.IsDefined() || n.IsNull()) return error(parent, field, "missing");
    out->reset(n);  // rebinds; assignment would overwrite the node *out referred to
    return Status::ok();
  }
  Status number(const YAML::Node& n, const std::string& field, double* out) const {
    if (!n.IsScalar()) return error(n, field, "not a number");
    try {
      *out = n.as<double>();
    } catch (const YAML::Exception&) {
      return error(n, field, "not a number");
    }
    if (!std::isfinite(*out)) return error(n, field, "not finite");
    return Status::ok();
  }
  Status text(const YAML::Node& n, const std::string& field, std::string* out) const {
    if (!n.IsScalar()) return error(n, field, "expected a word");
    *out = n.Scalar();
    return Status::ok();
  }
  // A list of numbers; count = -1 accepts any length up to max_count.
  Status numbers(const YAML::Node& n, const std::string& field, int count, int max_count,
                 std::vector<double>* out) const {
    if (!n.IsSequence()) return error(n, field, "expected a list of numbers");
    const int size = static_cast<int>(n.size());
    if ((count >= 0 && size != count) || (count < 0 && size > max_count))
      return error(n, field,
                   "expected " + std::to_string(count >= 0 ? count : max_count) +
                       (count >= 0 ? "" : " or fewer") + " numbers, found " + std::to_string(size));
    out->assign(static_cast<std::size_t>(size), 0.0);
    for (int k = 0; k < size; ++k)
      ALIGHT_RETURN_IF_ERROR(number(n[k], field + "[" + std::to_string(k) + "]", &(*out)[k]));
    return Status::ok();
  }
  // A rows x cols matrix given as {rows, cols, data: [...]}, a flat list or a list of rows.
  Status matrix(const YAML::Node& n, const std::string& field, int rows, int cols,
                Eigen::MatrixXd* out) const {
    std::vector<double> v;
    if (n.IsMap()) {
      YAML::Node data;
      ALIGHT_RETURN_IF_ERROR(child(n, "data", field + ".data", &data));
      for (const char* key : {"rows", "cols"}) {
        if (!n[key]) continue;
        double d = 0;
        ALIGHT_RETURN_IF_ERROR(number(n[key], field + "." + key, &d));
        if (d != (key[0] == 'r' ? rows : cols))
          return error(n[key], field + "." + key,
                       "expected " + std::to_string(key[0] == 'r' ? rows : cols));
      }
      ALIGHT_RETURN_IF_ERROR(numbers(data, field + ".data", rows * cols, 0, &v));
    } else if (n.IsSequence() && n.size() > 0 && n[0].IsSequence()) {
      if (static_cast<int>(n.size()) != rows)
        return error(n, field, "expected " + std::to_string(rows) + " rows");
      for (int r = 0; r < rows; ++r) {
        std::vector<double> row;
        ALIGHT_RETURN_IF_ERROR(numbers(n[r], field + "[" + std::to_string(r) + "]", cols, 0, &row));
        v.insert(v.end(), row.begin(), row.end());
      }
    } else {
      ALIGHT_RETURN_IF_ERROR(numbers(n, field, rows * cols, 0, &v));
    }
    out->resize(rows, cols);
    for (int k = 0; k < rows * cols; ++k) (*out)(k / cols, k % cols) = v[k];
    return Status::ok();
  }
  Status rigid(const YAML::Node& n, const std::string& field, Transform* T) const {
    Eigen::MatrixXd m;
    ALIGHT_RETURN_IF_ERROR(matrix(n, field, 4, 4, &m));
    const Eigen::Matrix3d R = m.topLeftCorner(3, 3);
    if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-4 || R.determinant() < 0)
      return error(n, field, "rotation part is not orthonormal");
    if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9)
      return error(n, field, "last row must be 0 0 0 1");
    // Re-orthonormalise (files print 9-12 digits).
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
    *T = Transform::Identity();
    T->linear() = svd.matrixU() * svd.matrixV().transpose();
    T->translation() = m.topRightCorner(3, 1);
    return Status::ok();
  }
  Status size(const YAML::Node& n, const std::string& field, int* w, int* h) const {
    std::vector<double> v;
    ALIGHT_RETURN_IF_ERROR(numbers(n, field, 2, 0, &v));
    for (double d : v)
      if (!(d >= 1 && d <= 16384 && d == std::floor(d)))
        return error(n, field, "image size must be integers in [1, 16384]");
    *w = static_cast<int>(v[0]);
    *h = static_cast<int>(v[1]);
    return Status::ok();
  }
  // fu fv cu cv, checked against the image size.
  Status intrinsics(const YAML::Node& n, const std::string& field, PinholeCamera* c) const {
    std::vector<double> v;
    ALIGHT_RETURN_IF_ERROR(numbers(n, field, 4, 0, &v));
    c->fx = v[0];
    c->fy = v[1];
    c->cx = v[2];
    c->cy = v[3];
    return check_camera(n, field, *c);
  }
  Status check_camera(const YAML::Node& n, const std::string& field, const PinholeCamera& c) const {
    if (!(c.fx > 0 && c.fy > 0)) return error(n, field, "focal lengths must be > 0");
    if (!(c.cx >= -0.5 && c.cx <= c.width - 0.5 && c.cy >= -0.5 && c.cy <= c.height - 0.5))
      return error(n, field, "principal point outside the image");
    return Status::ok();
  }
  // The pinhole model and radtan (plumb-bob) distortion with up to 5 coefficients.
  Status distortion(const YAML::Node& model, const std::string& model_field,
                    const YAML::Node& coeffs, const std::string& coeffs_field,
                    PinholeCamera* c) const {
    c->distortion = {0, 0, 0, 0, 0};
    std::string m = "radtan";
    if (model.IsDefined() && !model.IsNull()) ALIGHT_RETURN_IF_ERROR(text(model, model_field, &m));
    if (m == "none") return Status::ok();
    if (m != "radtan" && m != "radial-tangential" && m != "plumb_bob" && m != "rational_polynomial")
      return error(model, model_field,
                   "'" + m +
                       "' is not supported (radtan / plumb_bob / none; equidistant and "
                       "fisheye images need another camera model)");
    if (!coeffs.IsDefined() || coeffs.IsNull())
      return error(model.IsDefined() ? model : root, coeffs_field, "missing");
    std::vector<double> v;
    const YAML::Node list = coeffs.IsMap() ? coeffs["data"] : coeffs;
    ALIGHT_RETURN_IF_ERROR(numbers(list, coeffs_field, -1, 8, &v));
    if (v.size() < 4) return error(list, coeffs_field, "expected k1 k2 p1 p2 [k3]");
    for (std::size_t k = 5; k < v.size(); ++k)
      if (v[k] != 0)
        return error(list, coeffs_field, "only k1 k2 p1 p2 k3 are supported (k4.. must be 0)");
    for (std::size_t k = 0; k < std::min<std::size_t>(5, v.size()); ++k) c->distortion[k] = v[k];
    return Status::ok();
  }
  Status pinhole_model(const YAML::Node& parent, const std::string& prefix) const {
    for (const char* key : {"camera_model", "projection_model"}) {
      const YAML::Node n = parent[key];
      if (!n.IsDefined() || n.IsNull()) continue;
      std::string m;
      ALIGHT_RETURN_IF_ERROR(text(n, prefix + key, &m));
      if (m != "pinhole")
        return error(n, prefix + key, "'" + m + "' is not supported (pinhole only)");
    }
    return Status::ok();
  }
};

// Wraps the yaml-cpp exceptions that node access can still throw on malformed input.
template <class F>
Status guarded(const Yaml& y, F&& f) {
  try {
    return f();
  } catch (const YAML::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s:%d: %s", y.file.c_str(), e.mark.line + 1,
                        e.msg.c_str());
  }
}

// One Kalibr camera block.
Status kalibr_camera(const Yaml& y, const YAML::Node& cam, const std::string& name,
                     PinholeCamera* c) {
  const std::string p = name + ".";
  ALIGHT_RETURN_IF_ERROR(y.pinhole_model(cam, p));
  YAML::Node n;
  ALIGHT_RETURN_IF_ERROR(y.child(cam, "resolution", p + "resolution", &n));
  ALIGHT_RETURN_IF_ERROR(y.size(n, p + "resolution", &c->width, &c->height));
  ALIGHT_RETURN_IF_ERROR(y.child(cam, "intrinsics", p + "intrinsics", &n));
  ALIGHT_RETURN_IF_ERROR(y.intrinsics(n, p + "intrinsics", c));
  YAML::Node model;
  ALIGHT_RETURN_IF_ERROR(y.child(cam, "distortion_model", p + "distortion_model", &model));
  return y.distortion(model, p + "distortion_model", cam["distortion_coeffs"],
                      p + "distortion_coeffs", c);
}

cv::Matx33d camera_matrix(const PinholeCamera& c) {
  return {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
}

bool no_distortion(const PinholeCamera& c) {
  for (double d : c.distortion)
    if (d != 0) return false;
  return true;
}

}  // namespace

Status read_euroc_T_BS(const std::string& path, Transform* T_B_S) {
  Yaml y{path, {}};
  ALIGHT_RETURN_IF_ERROR(y.load());
  return guarded(y, [&]() -> Status {
    YAML::Node n;
    ALIGHT_RETURN_IF_ERROR(y.child(y.root, "T_BS", "T_BS", &n));
    return y.rigid(n, "T_BS", T_B_S);
  });
}

Status read_euroc_sensor(const std::string& path, CameraSensor* out) {
  Yaml y{path, {}};
  ALIGHT_RETURN_IF_ERROR(y.load());
  return guarded(y, [&]() -> Status {
    CameraSensor s;
    const YAML::Node& r = y.root;
    if (const YAML::Node t = r["sensor_type"];
        t.IsDefined() && t.IsScalar() && t.Scalar() != "camera")
      return y.error(t, "sensor_type", "'" + t.Scalar() + "' is not a camera");
    YAML::Node n;
    ALIGHT_RETURN_IF_ERROR(y.child(r, "T_BS", "T_BS", &n));
    ALIGHT_RETURN_IF_ERROR(y.rigid(n, "T_BS", &s.T_B_C));
    ALIGHT_RETURN_IF_ERROR(y.pinhole_model(r, ""));
    ALIGHT_RETURN_IF_ERROR(y.child(r, "resolution", "resolution", &n));
    ALIGHT_RETURN_IF_ERROR(y.size(n, "resolution", &s.camera.width, &s.camera.height));
    ALIGHT_RETURN_IF_ERROR(y.child(r, "intrinsics", "intrinsics", &n));
    ALIGHT_RETURN_IF_ERROR(y.intrinsics(n, "intrinsics", &s.camera));
    ALIGHT_RETURN_IF_ERROR(y.distortion(r["distortion_model"], "distortion_model",
                                        r["distortion_coefficients"], "distortion_coefficients",
                                        &s.camera));
    if (const YAML::Node rate = r["rate_hz"]; rate.IsDefined() && !rate.IsNull()) {
      ALIGHT_RETURN_IF_ERROR(y.number(rate, "rate_hz", &s.rate_hz));
      if (!(s.rate_hz > 0 && s.rate_hz <= 10000))
        return y.error(rate, "rate_hz", "must be in (0, 10000] Hz");
    }
    *out = s;
    return Status::ok();
  });
}

Status read_kalibr_camchain(const std::string& path, StereoCalibration* out) {
  Yaml y{path, {}};
  ALIGHT_RETURN_IF_ERROR(y.load());
  return guarded(y, [&]() -> Status {
    StereoCalibration c;
    c.source = path;
    YAML::Node cam0, cam1, n;
    ALIGHT_RETURN_IF_ERROR(y.child(y.root, "cam0", "cam0", &cam0));
    ALIGHT_RETURN_IF_ERROR(y.child(y.root, "cam1", "cam1", &cam1));
    ALIGHT_RETURN_IF_ERROR(kalibr_camera(y, cam0, "cam0", &c.left.camera));
    ALIGHT_RETURN_IF_ERROR(kalibr_camera(y, cam1, "cam1", &c.right.camera));
    if (const YAML::Node t = cam0["T_cam_imu"]; t.IsDefined() && !t.IsNull()) {
      Transform T_C0_B;
      ALIGHT_RETURN_IF_ERROR(y.rigid(t, "cam0.T_cam_imu", &T_C0_B));
      c.left.T_B_C = T_C0_B.inverse();
    }
    ALIGHT_RETURN_IF_ERROR(y.child(cam1, "T_cn_cnm1", "cam1.T_cn_cnm1", &n));
    Transform T_C1_C0;
    ALIGHT_RETURN_IF_ERROR(y.rigid(n, "cam1.T_cn_cnm1", &T_C1_C0));
    c.right.T_B_C = c.left.T_B_C * T_C1_C0.inverse();
    *out = c;
    return Status::ok();
  });
}

Status read_ros_camera_info(const std::string& path, CameraSensor* out) {
  Yaml y{path, {}};
  ALIGHT_RETURN_IF_ERROR(y.load());
  return guarded(y, [&]() -> Status {
    CameraSensor s;
    const YAML::Node& r = y.root;
    YAML::Node n;
    double w = 0, h = 0;
    ALIGHT_RETURN_IF_ERROR(y.child(r, "image_width", "image_width", &n));
    ALIGHT_RETURN_IF_ERROR(y.number(n, "image_width", &w));
    ALIGHT_RETURN_IF_ERROR(y.child(r, "image_height", "image_height", &n));
    ALIGHT_RETURN_IF_ERROR(y.number(n, "image_height", &h));
    if (!(w >= 1 && h >= 1 && w <= 16384 && h <= 16384 && w == std::floor(w) && h == std::floor(h)))
      return y.error(n, "image_width", "image size must be integers in [1, 16384]");
    s.camera.width = static_cast<int>(w);
    s.camera.height = static_cast<int>(h);
    Eigen::MatrixXd K, R, P;
    ALIGHT_RETURN_IF_ERROR(y.child(r, "camera_matrix", "camera_matrix", &n));
    ALIGHT_RETURN_IF_ERROR(y.matrix(n, "camera_matrix", 3, 3, &K));
    if (K(0, 1) != 0 || K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1)
      return y.error(n.IsMap() ? n["data"] : n, "camera_matrix",
                     "expected [fx 0 cx; 0 fy cy; 0 0 1]");
    s.camera.fx = K(0, 0);
    s.camera.fy = K(1, 1);
    s.camera.cx = K(0, 2);
    s.camera.cy = K(1, 2);
    ALIGHT_RETURN_IF_ERROR(y.check_camera(n, "camera_matrix", s.camera));
    ALIGHT_RETURN_IF_ERROR(y.distortion(r["distortion_model"], "distortion_model",
                                        r["distortion_coefficients"], "distortion_coefficients",
                                        &s.camera));
    const YAML::Node rn = r["rectification_matrix"], pn = r["projection_matrix"];
    if (rn.IsDefined() != pn.IsDefined())
      return y.error(r, rn.IsDefined() ? "projection_matrix" : "rectification_matrix",
                     "missing (rectification_matrix and projection_matrix come together)");
    if (rn.IsDefined()) {
      ALIGHT_RETURN_IF_ERROR(y.matrix(rn, "rectification_matrix", 3, 3, &R));
      const Eigen::Matrix3d R3 = R;
      if ((R3 * R3.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-4 || R3.determinant() < 0)
        return y.error(rn.IsMap() ? rn["data"] : rn, "rectification_matrix", "not a rotation");
      ALIGHT_RETURN_IF_ERROR(y.matrix(pn, "projection_matrix", 3, 4, &P));
      if (!(P(0, 0) > 0 && P(1, 1) > 0) || P(2, 2) != 1 || P(2, 0) != 0 || P(2, 1) != 0 ||
          P(1, 3) != 0 || P(2, 3) != 0)
        return y.error(pn.IsMap() ? pn["data"] : pn, "projection_matrix",
                       "expected [fx' 0 cx' Tx; 0 fy' cy' 0; 0 0 1 0] with fx', fy' > 0");
      s.has_rectification = true;
      s.R_rect_C = R3;
      s.P = P;
    }
    *out = s;
    return Status::ok();
  });
}

Status read_stereo_calibration(const std::string& path, const std::string& right_path,
                               StereoCalibration* out) {
  Yaml y{path, {}};
  ALIGHT_RETURN_IF_ERROR(y.load());
  const bool kalibr = y.root["cam0"].IsDefined() && y.root["cam1"].IsDefined();
  const bool ros = y.root["camera_matrix"].IsDefined();
  const bool euroc = y.root["T_BS"].IsDefined() && y.root["intrinsics"].IsDefined();
  if (kalibr) {
    if (!right_path.empty())
      return Status::make(StatusCode::kInvalidArgument,
                          "%s: a Kalibr camchain holds both cameras; no right file is needed (%s)",
                          path.c_str(), right_path.c_str());
    return read_kalibr_camchain(path, out);
  }
  if (!ros && !euroc)
    return Status::make(StatusCode::kInvalidArgument,
                        "%s:1: not a calibration alight reads (Kalibr camchain: cam0, cam1; "
                        "EuRoC sensor.yaml: T_BS, intrinsics; ROS camera_info: camera_matrix)",
                        path.c_str());
  if (right_path.empty())
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: one camera's calibration: the right camera's file is needed too",
                        path.c_str());
  StereoCalibration c;
  c.source = path + " and " + right_path;
  auto read = ros ? read_ros_camera_info : read_euroc_sensor;
  ALIGHT_RETURN_IF_ERROR(read(path, &c.left));
  ALIGHT_RETURN_IF_ERROR(read(right_path, &c.right));
  if (ros && c.left.has_rectification != c.right.has_rectification)
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: one camera_info has rectification_matrix/projection_matrix and the "
                        "other has not",
                        c.source.c_str());
  *out = c;
  return Status::ok();
}

namespace {
Status rectify_stereo_impl(const StereoCalibration& in, StereoRectification* out);
}  // namespace

Status rectify_stereo(const StereoCalibration& in, StereoRectification* out) {
  try {
    return rectify_stereo_impl(in, out);
  } catch (const cv::Exception& e) {
    return Status::make(StatusCode::kInvalidArgument, "%s: rectification failed: %s",
                        in.source.c_str(), e.what());
  }
}

namespace {
Status rectify_stereo_impl(const StereoCalibration& in, StereoRectification* out) {
  const PinholeCamera& l = in.left.camera;
  const PinholeCamera& r = in.right.camera;
  if (l.width != r.width || l.height != r.height)
    return Status::make(StatusCode::kInvalidArgument, "%s: left is %dx%d but right is %dx%d",
                        in.source.c_str(), l.width, l.height, r.width, r.height);
  StereoRectification o;
  o.raw_left = l;
  o.raw_right = r;
  const cv::Size size(l.width, l.height);
  const cv::Mat D1(1, 5, CV_64F, const_cast<double*>(l.distortion.data()));
  const cv::Mat D2(1, 5, CV_64F, const_cast<double*>(r.distortion.data()));
  Eigen::Matrix3d R_rect_C0 = Eigen::Matrix3d::Identity();
  double fx = l.fx, fy = l.fy, cx = l.cx, cy = l.cy, baseline = 0;
  const char* what = "";
  if (in.left.has_rectification) {
    // ROS camera_info: R and P as the file gives them.
    const auto& P1 = in.left.P;
    const auto& P2 = in.right.P;
    fx = P1(0, 0);
    fy = P1(1, 1);
    cx = P1(0, 2);
    cy = P1(1, 2);
    baseline = -P2(0, 3) / P2(0, 0);
    what = "projection_matrix of the right camera gives";
    if (std::abs(P2(0, 0) - fx) > 1e-6 * fx || std::abs(P2(1, 1) - fy) > 1e-6 * fy ||
        std::abs(P2(1, 2) - cy) > 1e-6 * std::max(1.0, cy))
      return Status::make(StatusCode::kInvalidArgument,
                          "%s: the projection matrices are not one rectified pair (fx, fy, cy "
                          "differ)",
                          in.source.c_str());
    R_rect_C0 = in.left.R_rect_C;
    o.remap = true;
    cv::Matx33d R1, R2;
    cv::Matx34d Pl, Pr;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 4; ++j) {
        if (j < 3) R1(i, j) = in.left.R_rect_C(i, j), R2(i, j) = in.right.R_rect_C(i, j);
        Pl(i, j) = P1(i, j);
        Pr(i, j) = P2(i, j);
      }
    cv::initUndistortRectifyMap(camera_matrix(l), D1, R1, Pl, size, CV_16SC2, o.left_map1,
                                o.left_map2);
    cv::initUndistortRectifyMap(camera_matrix(r), D2, R2, Pr, size, CV_16SC2, o.right_map1,
                                o.right_map2);
  } else {
    const Transform T_C1_C0 = in.right.T_B_C.inverse() * in.left.T_B_C;
    const Eigen::Matrix3d R = T_C1_C0.linear();
    const Eigen::Vector3d t = T_C1_C0.translation();
    const bool rectified = no_distortion(l) && no_distortion(r) && l.fx == r.fx && l.fy == r.fy &&
                           l.cx == r.cx && l.cy == r.cy &&
                           (R - Eigen::Matrix3d::Identity()).norm() < 1e-9 &&
                           std::abs(t.y()) < 1e-9 && std::abs(t.z()) < 1e-9;
    if (t.x() > 0)
      return Status::make(StatusCode::kInvalidArgument,
                          "%s: cam1 is to the left of cam0 (cam0 must be the left camera)",
                          in.source.c_str());
    // stereoRectify aligns the rectified x axis with the baseline, whatever its direction.
    if (std::abs(t.x()) < std::max(std::abs(t.y()), std::abs(t.z())))
      return Status::make(StatusCode::kInvalidArgument,
                          "%s: the baseline (%g, %g, %g) m is not horizontal: a vertical "
                          "stereo pair is not supported",
                          in.source.c_str(), -t.x(), -t.y(), -t.z());
    if (rectified) {
      baseline = -t.x();
    } else {
      cv::Matx33d Rcv;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) Rcv(i, j) = R(i, j);
      const cv::Vec3d tcv(t.x(), t.y(), t.z());
      cv::Mat R1, R2, P1, P2, Q;
      cv::stereoRectify(camera_matrix(l), D1, camera_matrix(r), D2, size, Rcv, tcv, R1, R2, P1, P2,
                        Q, cv::CALIB_ZERO_DISPARITY, 0.0, size);
      cv::initUndistortRectifyMap(camera_matrix(l), D1, R1, P1, size, CV_16SC2, o.left_map1,
                                  o.left_map2);
      cv::initUndistortRectifyMap(camera_matrix(r), D2, R2, P2, size, CV_16SC2, o.right_map1,
                                  o.right_map2);
      fx = P1.at<double>(0, 0);
      fy = P1.at<double>(1, 1);
      cx = P1.at<double>(0, 2);
      cy = P1.at<double>(1, 2);
      baseline = -P2.at<double>(0, 3) / P2.at<double>(0, 0);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) R_rect_C0(i, j) = R1.at<double>(i, j);
      o.remap = true;
    }
    what = "the cameras' poses give";
  }
  if (!(baseline > 0 && baseline < 10))
    return Status::make(StatusCode::kInvalidArgument, "%s: %s a baseline of %g m (need (0, 10))",
                        in.source.c_str(), what, baseline);
  RigCalibration& rig = o.rig;
  rig.left = PinholeCamera{l.width, l.height, fx, fy, cx, cy, {0, 0, 0, 0, 0}};
  rig.right = rig.left;
  rig.rgb = rig.left;
  rig.baseline_m = baseline;
  rig.T_RGB_S = Transform::Identity();
  Transform T_C0_S = Transform::Identity();
  T_C0_S.linear() = R_rect_C0.transpose();
  rig.T_B_S = in.left.T_B_C * T_C0_S;
  *out = std::move(o);
  return Status::ok();
}
}  // namespace

}  // namespace alight::drivers

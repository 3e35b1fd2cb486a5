// NED/FRD <-> W/B (include/alight/drivers/mavlink_frames.hpp).
#include <cmath>

#include "alight/drivers/mavlink_frames.hpp"

namespace alight::drivers::mavlink {

namespace {
constexpr double kPi = 3.14159265358979323846;

const Eigen::Matrix3d& r_w_ned() {
  static const Eigen::Matrix3d r = (Eigen::Matrix3d() << 0, 1, 0, 1, 0, 0, 0, 0, -1).finished();
  return r;
}
const Eigen::Matrix3d& r_frd_b() {
  static const Eigen::Matrix3d r = Eigen::Vector3d(1, -1, -1).asDiagonal();
  return r;
}
double wrap(double a) {
  a = std::remainder(a, 2 * kPi);
  return a <= -kPi ? a + 2 * kPi : a;
}
}  // namespace

Eigen::Vector3d ned_to_w(const Eigen::Vector3d& v) {
  return r_w_ned() * v;
}
Eigen::Vector3d w_to_ned(const Eigen::Vector3d& v) {
  return r_w_ned() * v;  // R_W_NED is its own inverse
}
Eigen::Vector3d frd_to_b(const Eigen::Vector3d& v) {
  return r_frd_b() * v;
}

Eigen::Quaterniond ned_frd_to_w_b(const Eigen::Quaterniond& q) {
  const Eigen::Matrix3d r = r_w_ned() * q.normalized().toRotationMatrix() * r_frd_b();
  return Eigen::Quaterniond(r).normalized();
}
Eigen::Quaterniond w_b_to_ned_frd(const Eigen::Quaterniond& q) {
  const Eigen::Matrix3d r = r_w_ned() * q.normalized().toRotationMatrix() * r_frd_b();
  return Eigen::Quaterniond(r).normalized();
}

double yaw_w_to_ned(double yaw_w) {
  return wrap(kPi / 2 - yaw_w);
}
double yaw_ned_to_w(double yaw_ned) {
  return wrap(kPi / 2 - yaw_ned);
}

Transform pose_from_ned(const Eigen::Vector3d& p_ned, const Eigen::Quaterniond& q_ned_frd) {
  Transform T = Transform::Identity();
  T.linear() = ned_frd_to_w_b(q_ned_frd).toRotationMatrix();
  T.translation() = ned_to_w(p_ned);
  return T;
}

}  // namespace alight::drivers::mavlink

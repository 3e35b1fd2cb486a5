// The vehicle's pose from the autopilot's messages (stage_common.hpp).
#include <cmath>

#include "alight/drivers/mavlink_frames.hpp"
#include "stage_common.hpp"

namespace alight::drivers {

namespace mav = mavlink;

namespace {
constexpr std::uint8_t kFrameLocalNed = 1, kFrameLocalFrd = 20, kFrameBodyFrd = 12;
bool unit(const Eigen::Quaterniond& q) {
  return std::abs(q.norm() - 1.0) < 0.1;  // false for NaN too
}
}  // namespace

PoseDecoder::Result PoseDecoder::decode(const mav::Frame& f, AutopilotPose* out) {
  switch (f.msgid) {
    case mav::Odometry::kId: {
      if (source_ == "local_position") return Result::kNone;
      mav::Odometry m;
      (void)mav::decode(f, &m);
      const bool local = m.frame_id == kFrameLocalNed || m.frame_id == kFrameLocalFrd;
      const bool body_v = m.child_frame_id == kFrameBodyFrd;
      const bool local_v = m.child_frame_id == kFrameLocalNed || m.child_frame_id == kFrameLocalFrd;
      const Eigen::Quaterniond q_ned_frd(m.q[0], m.q[1], m.q[2], m.q[3]);
      if (!local || !(body_v || local_v) || !unit(q_ned_frd)) return Result::kRejected;
      odometry_seen_ = true;
      out->stamp_ns = static_cast<TimeNs>(m.time_usec) * 1000;
      out->q_W_B = mav::ned_frd_to_w_b(q_ned_frd);
      out->p_W = mav::ned_to_w(Eigen::Vector3d(m.x, m.y, m.z));
      const Eigen::Vector3d v(m.vx, m.vy, m.vz);
      // A body-frame velocity is FRD: into the local NED frame first.
      out->v_W = mav::ned_to_w(body_v ? Eigen::Vector3d(q_ned_frd.normalized() * v) : v);
      out->w_B = mav::frd_to_b(Eigen::Vector3d(m.rollspeed, m.pitchspeed, m.yawspeed));
      return Result::kPose;
    }
    case mav::LocalPositionNed::kId: {
      if (source_ == "odometry" || (source_ == "auto" && odometry_seen_) || !have_attitude_)
        return Result::kNone;  // the pair needs an attitude first
      mav::LocalPositionNed m;
      (void)mav::decode(f, &m);
      out->stamp_ns = static_cast<TimeNs>(m.time_boot_ms) * kNsPerMs;
      out->p_W = mav::ned_to_w(Eigen::Vector3d(m.x, m.y, m.z));
      out->v_W = mav::ned_to_w(Eigen::Vector3d(m.vx, m.vy, m.vz));
      out->q_W_B = attitude_W_B_;
      out->w_B = rates_B_;
      return Result::kPose;
    }
    case mav::AttitudeQuaternion::kId: {
      mav::AttitudeQuaternion m;
      (void)mav::decode(f, &m);
      const Eigen::Quaterniond q(m.q1, m.q2, m.q3, m.q4);
      if (!unit(q)) return Result::kRejected;
      attitude_W_B_ = mav::ned_frd_to_w_b(q);
      rates_B_ = mav::frd_to_b(Eigen::Vector3d(m.rollspeed, m.pitchspeed, m.yawspeed));
      have_attitude_ = true;
      return Result::kNone;
    }
    default:
      return Result::kNone;
  }
}

}  // namespace alight::drivers

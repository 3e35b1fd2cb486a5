// What the MAVLink stages share: their link parameters, the link's report, a frame copy.
#pragma once

#include <sstream>
#include <string>

#include "alight/drivers/mavlink_stages.hpp"
#include "alight/engine/params.hpp"
#include "alight/frame.hpp"

namespace alight::drivers {

template <class C>
void declare_link_params(engine::ParamTable<C>& t) {
  t.add("url", &C::url,
        "the autopilot link: udpin://HOST:PORT, udpout://HOST:PORT or serial:///dev/NAME[:BAUD]");
  t.add("baud", &C::baud, "baud", "serial rate when the url names none", 9600, 3000000);
  t.add("sysid", &C::sysid, "", "our MAVLink system id", 1, 255);
  t.add("compid", &C::compid, "", "our MAVLink component id", 1, 255);
  t.add("link_timeout_s", &C::link_timeout_s, "s",
        "no HEARTBEAT from the autopilot this long: the link is lost", 0.05, 60);
}

inline Status check_link_params(const MavlinkLinkParams& p) {
  mavlink::LinkAddress a;
  return mavlink::parse_link_url(p.url, static_cast<int>(p.baud), &a);
}

// The companion computer's link for these parameters.
inline mavlink::Link::Config link_config(const MavlinkLinkParams& p) {
  mavlink::Link::Config c;
  c.url = p.url;
  c.baud = static_cast<int>(p.baud);
  c.sysid = static_cast<std::uint8_t>(p.sysid);
  c.compid = static_cast<std::uint8_t>(p.compid);
  c.link_timeout_s = p.link_timeout_s;
  return c;
}

inline std::string link_json(const mavlink::Link::Counters& l) {
  std::ostringstream os;
  os << "{\"frames_in\": " << l.frames_in << ", \"frames_out\": " << l.frames_out
     << ", \"send_dropped\": " << l.send_dropped << ", \"heartbeats_in\": " << l.heartbeats_in
     << ", \"losses\": " << l.losses << ", \"timesync_samples\": " << l.timesync_samples
     << ", \"bad_crc\": " << l.parser.bad_crc << ", \"truncated\": " << l.parser.truncated
     << ", \"unknown_msgid\": " << l.parser.unknown_msgid
     << ", \"unknown_resync\": " << l.parser.unknown_resync
     << ", \"v1_frames\": " << l.parser.v1_frames
     << ", \"garbage_bytes\": " << l.parser.garbage_bytes << "}";
  return os.str();
}

// The vehicle's pose from the autopilot's messages, in W/B (mavlink_frames.hpp): ODOMETRY
// (frame_id LOCAL_NED or LOCAL_FRD, child BODY_FRD or a local frame), or LOCAL_POSITION_NED
// with the newest ATTITUDE_QUATERNION. source: auto (ODOMETRY once one is seen, else the
// pair), odometry or local_position. On the link thread; allocates nothing.
class PoseDecoder {
 public:
  enum class Result { kNone, kPose, kRejected };  // rejected: a pose message we cannot use
  explicit PoseDecoder(const std::string& source) : source_(source) {}
  // kPose: *out holds the pose, stamped with the autopilot's clock (ns).
  Result decode(const mavlink::Frame& f, AutopilotPose* out);

 private:
  const std::string& source_;
  bool odometry_seen_ = false, have_attitude_ = false;
  Eigen::Quaterniond attitude_W_B_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d rates_B_ = Eigen::Vector3d::Zero();
};

// Copies the images of `in` into `out`'s buffers: no allocation once `out` has their sizes. An
// image `in` lacks is released in `out` (a stream a camera lacks stays absent).
inline void copy_frame_images(const Frame& in, Frame& out) {
  const cv::Mat* src[5] = {&in.left, &in.right, &in.rgb, &in.depth, &in.labels};
  cv::Mat* dst[5] = {&out.left, &out.right, &out.rgb, &out.depth, &out.labels};
  for (int k = 0; k < 5; ++k) {
    if (src[k]->empty())
      dst[k]->release();
    else
      src[k]->copyTo(*dst[k]);
  }
}

}  // namespace alight::drivers

// mavlink_odometry: the vehicle's pose and state from the autopilot (mavlink_stages.hpp).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <thread>

#include "../driver_internal.hpp"
#include "alight/drivers/mavlink_frames.hpp"
#include "alight/drivers/mavlink_stages.hpp"
#include "alight/engine/clock.hpp"
#include "alight/messages.hpp"
#include "stage_common.hpp"

namespace alight::drivers {

using engine::ParamTable;
namespace mav = mavlink;

namespace {
constexpr std::uint16_t kCmdSetMessageInterval = 511;
constexpr std::uint8_t kLandedOnGround = 1;
constexpr std::uint8_t kMissionComplete = 5;
}  // namespace

// The driver half, on the link thread: decodes the pose messages, stamps them on our clock,
// queues them for process(); keeps the landed and mission states; asks for the streams.
class MavlinkOdometryStage::Client final : public mav::LinkClient {
 public:
  Client(const Config& c, const mav::Link& link, engine::SpscQueue<AutopilotPose>& q)
      : config_(c), link_(link), q_(q) {
    const bool odometry = c.source != "local_position";
    const bool pair = c.source != "odometry";
    const auto interval_us = static_cast<float>(1e6 / std::max(c.request_hz, 1e-3));
    if (c.request_hz > 0) {
      if (odometry) requests_[n_requests_++] = {mav::Odometry::kId, interval_us};
      if (pair) {
        requests_[n_requests_++] = {mav::LocalPositionNed::kId, interval_us};
        requests_[n_requests_++] = {mav::AttitudeQuaternion::kId, interval_us};
      }
      requests_[n_requests_++] = {mav::ExtendedSysState::kId, 2e5f};  // 5 Hz
    }
  }

  void on_frame(const mav::Frame& f, TimeNs rx, mav::LinkSender&) override {
    AutopilotPose p;
    switch (decoder_.decode(f, &p)) {
      case PoseDecoder::Result::kPose:
        push(p, rx);
        return;
      case PoseDecoder::Result::kRejected:
        rejected.fetch_add(1, std::memory_order_relaxed);
        return;
      case PoseDecoder::Result::kNone:
        break;
    }
    switch (f.msgid) {
      case mav::ExtendedSysState::kId: {
        mav::ExtendedSysState m;
        (void)mav::decode(f, &m);
        landed_state.store(m.landed_state, std::memory_order_relaxed);
        return;
      }
      case mav::MissionCurrent::kId: {
        mav::MissionCurrent m;
        (void)mav::decode(f, &m);
        mission_state.store(m.mission_state, std::memory_order_relaxed);
        return;
      }
      case mav::CommandAck::kId: {
        mav::CommandAck m;
        (void)mav::decode(f, &m);
        if (m.command == kCmdSetMessageInterval && next_request_ < n_requests_) {
          ++next_request_;  // accepted or not, the autopilot has answered: the next one
          tries_ = 0;
        }
        return;
      }
      default:
        return;
    }
  }

  // Asks for the streams, one message at a time, each until the autopilot answers (5 tries).
  void on_tick(TimeNs, mav::LinkSender& out) override {
    if (next_request_ >= n_requests_ || !link_.up()) return;
    if (tries_ >= 5) {
      ++next_request_;
      tries_ = 0;
      return;
    }
    mav::CommandLong c;
    c.command = kCmdSetMessageInterval;
    c.param[0] = static_cast<float>(requests_[next_request_].msgid);
    c.param[1] = requests_[next_request_].interval_us;
    c.target_system = link_.peer_sysid();
    c.target_component = link_.peer_compid();
    c.confirmation = static_cast<std::uint8_t>(tries_);
    ++tries_;
    (void)out.send(c);
  }
  double tick_hz() const override { return 2.0; }

  std::atomic<std::uint8_t> landed_state{0}, mission_state{0};
  std::atomic<std::uint64_t> rejected{0}, unstamped{0}, queue_full{0};

 private:
  // Onto our clock, and to process().
  void push(AutopilotPose& p, TimeNs rx) {
    if (config_.timesync && !link_.remote_to_local_ns(p.stamp_ns, &p.stamp_ns)) {
      p.stamp_ns = rx;  // no TIMESYNC answer yet: stamped on arrival
      unstamped.fetch_add(1, std::memory_order_relaxed);
    }
    if (!q_.try_push(p)) queue_full.fetch_add(1, std::memory_order_relaxed);
  }

  const Config& config_;
  const mav::Link& link_;
  engine::SpscQueue<AutopilotPose>& q_;
  PoseDecoder decoder_{config_.source};
  struct Request {
    std::uint32_t msgid = 0;
    float interval_us = 0;
  };
  std::array<Request, 4> requests_{};
  std::size_t n_requests_ = 0, next_request_ = 0;
  int tries_ = 0;
};

MavlinkOdometryStage::MavlinkOdometryStage() = default;
MavlinkOdometryStage::~MavlinkOdometryStage() {
  stop();
}

void MavlinkOdometryStage::declare(ParamTable<Config>& t) {
  declare_link_params(t);
  t.add("source", &Config::source,
        "pose messages: ODOMETRY, LOCAL_POSITION_NED with ATTITUDE_QUATERNION, or ODOMETRY once "
        "seen and else the pair",
        {"auto", "odometry", "local_position"});
  t.add("timesync", &Config::timesync,
        "map the autopilot's stamps with TIMESYNC (false: they are the frames' clock already)");
  t.add("request_hz", &Config::request_hz, "Hz",
        "ask the autopilot for the pose messages at this rate (0: do not ask)", 0, 1000);
  t.add("pose_wait_ms", &Config::pose_wait_ms, "ms",
        "a frame newer than the newest pose waits this long for one", 0, 1000);
  t.add("max_extrapolation_s", &Config::max_extrapolation_s, "s",
        "longest extrapolation past the newest pose before it is stale", 0, 10);
  t.add("takeoff_height_m", &Config::takeoff_height_m, "m",
        "on the ground, the survey starts this far above the vehicle", 0, 100);
}

Status MavlinkOdometryStage::configure(const Config& c) {
  config_ = c;
  return check_link_params(c);
}

Status MavlinkOdometryStage::start(engine::StartContext& sc) {
  if (auto rig = sc.board().get<RigCalibration>(kBoardRig))
    frame.set_slot_init([r = *rig](Frame& f) { init_frame(f, r); });
  poses_ = std::make_unique<engine::SpscQueue<AutopilotPose>>(512);
  head_ = size_ = 0;
  counts_ = {};
  ALIGHT_RETURN_IF_ERROR(mav::Link::open(link_config(config_), &link_));
  client_ = std::make_unique<Client>(config_, *link_, *poses_);
  link_->attach(client_.get());
  return Status::ok();
}

void MavlinkOdometryStage::stop() {
  if (!link_) return;
  link_->detach(client_.get());
  link_counters_ = link_->counters();
  timesync_valid_ = link_->timesync(&timesync_offset_ns_, &timesync_rtt_ns_);
  link_.reset();
}

bool MavlinkOdometryStage::timesync(TimeNs* offset_ns, TimeNs* rtt_ns) const {
  if (link_) return link_->timesync(offset_ns, rtt_ns);
  *offset_ns = timesync_offset_ns_;
  *rtt_ns = timesync_rtt_ns_;
  return timesync_valid_;
}

void MavlinkOdometryStage::drain() {
  AutopilotPose p;
  while (poses_->try_pop(p)) {
    ++counts_.poses;
    if (size_ > 0 && p.stamp_ns <= history_[(head_ + size_ - 1) % history_.size()].stamp_ns) {
      ++counts_.out_of_order;
      continue;
    }
    if (size_ == history_.size()) {
      head_ = (head_ + 1) % history_.size();
      --size_;
    }
    history_[(head_ + size_) % history_.size()] = p;
    ++size_;
  }
}

bool MavlinkOdometryStage::pose_at(TimeNs t, AutopilotPose* out) {
  if (size_ == 0) {
    ++counts_.no_pose;
    return false;
  }
  const auto at = [&](std::size_t i) -> const AutopilotPose& {
    return history_[(head_ + i) % history_.size()];
  };
  const AutopilotPose& newest = at(size_ - 1);
  if (t >= newest.stamp_ns) {
    const double dt = (t - newest.stamp_ns) / 1e9;
    *out = newest;
    out->stamp_ns = t;
    if (dt > config_.max_extrapolation_s) {
      ++counts_.stale;
      return false;
    }
    if (dt > 0) {
      out->p_W += newest.v_W * dt;
      const Eigen::Vector3d turn = newest.w_B * dt;  // body rates: a rotation in B
      if (turn.norm() > 0)
        out->q_W_B =
            newest.q_W_B * Eigen::Quaterniond(Eigen::AngleAxisd(turn.norm(), turn.normalized()));
      ++counts_.extrapolated;
    } else {
      ++counts_.interpolated;
    }
    return true;
  }
  if (t <= at(0).stamp_ns) {
    *out = at(0);
    out->stamp_ns = t;
    ++counts_.before_first;
    return true;
  }
  // The first pose after t: a binary search over the ring.
  std::size_t lo = 0, hi = size_ - 1;  // at(lo) < t <= at(hi)
  while (hi - lo > 1) {
    const std::size_t mid = (lo + hi) / 2;
    (at(mid).stamp_ns < t ? lo : hi) = mid;
  }
  const AutopilotPose &a = at(lo), &b = at(hi);
  const double u =
      static_cast<double>(t - a.stamp_ns) / static_cast<double>(b.stamp_ns - a.stamp_ns);
  out->stamp_ns = t;
  out->p_W = (1.0 - u) * a.p_W + u * b.p_W;
  out->v_W = (1.0 - u) * a.v_W + u * b.v_W;
  out->w_B = (1.0 - u) * a.w_B + u * b.w_B;
  out->q_W_B = a.q_W_B.slerp(u, b.q_W_B);
  ++counts_.interpolated;
  return true;
}

Status MavlinkOdometryStage::process(engine::Context&) {
  const Frame& in = frame_in.get();
  const TimeNs t = in.stamp_ns;
  drain();
  // The autopilot's pose for this stamp may still be on its way: wait a little for it.
  if (config_.pose_wait_ms > 0 &&
      (size_ == 0 || history_[(head_ + size_ - 1) % history_.size()].stamp_ns < t)) {
    const TimeNs until =
        engine::monotonic_now_ns() + static_cast<TimeNs>(config_.pose_wait_ms * 1e6);
    while (engine::monotonic_now_ns() < until) {
      std::this_thread::sleep_for(std::chrono::microseconds(100));
      drain();
      if (size_ > 0 && history_[(head_ + size_ - 1) % history_.size()].stamp_ns >= t) break;
    }
  }
  ++counts_.frames;
  AutopilotPose p;
  const bool fresh = pose_at(t, &p);

  auto f = frame.acquire();
  auto st = status.acquire();
  if (!f || !st) return Status(StatusCode::kResourceExhausted, "mavlink_odometry: pool exhausted");
  copy_frame_images(in, *f);
  f->seq = in.seq;
  f->stamp_ns = t;
  f->pose.stamp_ns = t;
  f->pose.T_W_B = Transform::Identity();
  if (size_ > 0) {
    f->pose.T_W_B.linear() = p.q_W_B.normalized().toRotationMatrix();
    f->pose.T_W_B.translation() = p.p_W;
  }
  st->odometry = f->pose;
  st->velocity_W = p.v_W;
  const std::uint8_t landed = client_->landed_state.load(std::memory_order_relaxed);
  st->on_ground = landed != 0 ? landed == kLandedOnGround
                              : (link_->peer_base_mode() & mav::kMavModeFlagSafetyArmed) == 0;
  st->crashed = false;
  st->survey_done = client_->mission_state.load(std::memory_order_relaxed) == kMissionComplete;
  st->survey_start_W = p.p_W + Eigen::Vector3d(0, 0, st->on_ground ? config_.takeoff_height_m : 0);
  st->survey_duration_s = 0.0;
  st->link_lost = !link_->up() || !fresh;
  counts_.link_lost_frames += st->link_lost;
  frame.publish(std::move(f));
  status.publish(std::move(st));
  return Status::ok();
}

std::string MavlinkOdometryStage::report_text() const {
  const Counts& c = counts_;
  const mav::Link::Counters& l = link_ ? link_->counters() : link_counters_;
  char buf[700];
  std::snprintf(
      buf, sizeof buf,
      "mavlink_odometry: %llu frames posed (%llu interpolated, %llu extrapolated, "
      "%llu stale, %llu with no pose yet); %llu poses (%llu stamped on arrival, "
      "%llu rejected frames); link losses %llu, %llu frames with the link lost; "
      "%llu frames in, %llu bad CRC, %llu garbage bytes\n",
      static_cast<unsigned long long>(c.frames), static_cast<unsigned long long>(c.interpolated),
      static_cast<unsigned long long>(c.extrapolated), static_cast<unsigned long long>(c.stale),
      static_cast<unsigned long long>(c.no_pose), static_cast<unsigned long long>(c.poses),
      static_cast<unsigned long long>(client_ ? client_->unstamped.load() : 0),
      static_cast<unsigned long long>(client_ ? client_->rejected.load() : 0),
      static_cast<unsigned long long>(l.losses),
      static_cast<unsigned long long>(c.link_lost_frames),
      static_cast<unsigned long long>(l.frames_in),
      static_cast<unsigned long long>(l.parser.bad_crc),
      static_cast<unsigned long long>(l.parser.garbage_bytes));
  return buf;
}

std::string MavlinkOdometryStage::report_json() const {
  const Counts& c = counts_;
  const mav::Link::Counters& l = link_ ? link_->counters() : link_counters_;
  std::ostringstream os;
  os << "{\"frames\": " << c.frames << ", \"interpolated\": " << c.interpolated
     << ", \"extrapolated\": " << c.extrapolated << ", \"stale\": " << c.stale
     << ", \"before_first_pose\": " << c.before_first << ", \"no_pose\": " << c.no_pose
     << ", \"poses\": " << c.poses << ", \"out_of_order\": " << c.out_of_order
     << ", \"stamped_on_arrival\": " << (client_ ? client_->unstamped.load() : 0)
     << ", \"rejected\": " << (client_ ? client_->rejected.load() : 0)
     << ", \"queue_full\": " << (client_ ? client_->queue_full.load() : 0)
     << ", \"link_lost_frames\": " << c.link_lost_frames;
  TimeNs offset = 0, rtt = 0;
  if (timesync(&offset, &rtt))
    os << ", \"timesync_offset_ns\": " << offset << ", \"timesync_rtt_ns\": " << rtt;
  os << ", \"link\": " << link_json(l) << "}";
  return os.str();
}

}  // namespace alight::drivers

// v4l2_source: see v4l2_source.hpp.
#include "alight/drivers/v4l2_source.hpp"

#include <sys/epoll.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "../driver_internal.hpp"
#include "alight/drivers/dataset.hpp"
#include "alight/messages.hpp"

namespace alight::drivers {

using engine::ParamTable;

V4l2SourceStage::V4l2SourceStage() : dev_(&linux_v4l2_device()) {}
V4l2SourceStage::~V4l2SourceStage() {
  release_captures();
}

void V4l2SourceStage::declare(ParamTable<Config>& t) {
  t.add("calibration", &Config::calibration, "alight calib.yaml of the rig (required)");
  t.add("device", &Config::device, "V4L2 node: the left camera, or both side by side");
  t.add("device_right", &Config::device_right,
        "the right camera's node, paired by timestamp; empty = side by side in `device`");
  t.add("format", &Config::format, "pixel format asked of the device", {"GREY", "Y16", "YUYV"});
  t.add("width", &Config::width, "px", "capture width per device; 0 = from the calibration", 0,
        16384);
  t.add("height", &Config::height, "px", "capture height; 0 = from the calibration", 0, 16384);
  t.add("fps", &Config::fps, "Hz", "frame rate asked of the driver; 0 = the driver's", 0, 1000);
  t.add("buffers", &Config::buffers, "buffers", "mmap buffers per device", 2, 32);
  t.add("exposure_us", &Config::exposure_us, "us", "manual exposure; 0 = auto", 0, 10'000'000);
  t.add("gain", &Config::gain, "", "V4L2 gain; -1 = the camera's", -1, 1'000'000);
  t.add("y16_shift", &Config::y16_shift, "bits", "Y16 to 8 bit: value >> shift", 0, 8);
  t.add("pair_tolerance_ms", &Config::pair_tolerance_ms, "ms",
        "two devices: stamps this close pair; 0 = half a frame period", 0, 1000);
  t.add("frames", &Config::frames, "frames", "frames to emit; 0 = until stopped or unplugged", 0,
        1e12);
  t.add("timeout_ms", &Config::timeout_ms, "ms", "a call with no frame in this long fails", 1,
        600'000);
  t.add("rgb_from_left", &Config::rgb_from_left,
        "fill the Frame's rgb with the left image (a rig whose colour camera is the left one)");
}

Status V4l2SourceStage::configure(const Config& c) {
  config_ = c;
  if (c.calibration.empty())
    return Status(StatusCode::kInvalidArgument,
                  "calibration: a calib.yaml of the rig is needed (see docs/cameras.md)");
  ALIGHT_RETURN_IF_ERROR(read_calibration(c.calibration, &rig_));
  pair_ = !c.device_right.empty();
  const int w = pair_ ? rig_.left.width : 2 * rig_.left.width;
  const int h = rig_.left.height;
  if (rig_.right.width != rig_.left.width || rig_.right.height != rig_.left.height)
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: the left (%dx%d) and right (%dx%d) cameras differ in size",
                        c.calibration.c_str(), rig_.left.width, rig_.left.height, rig_.right.width,
                        rig_.right.height);
  if ((c.width != 0 && c.width != w) || (c.height != 0 && c.height != h))
    return Status::make(StatusCode::kInvalidArgument,
                        "width/height: %lldx%lld per device, but %s's cameras are %dx%d, so the "
                        "device must give %dx%d%s",
                        static_cast<long long>(c.width), static_cast<long long>(c.height),
                        c.calibration.c_str(), rig_.left.width, rig_.left.height, w, h,
                        pair_ ? "" : " (side by side)");
  if (c.rgb_from_left && (rig_.rgb.width != rig_.left.width || rig_.rgb.height != rig_.left.height))
    return Status::make(StatusCode::kInvalidArgument,
                        "rgb_from_left: %s's rgb camera (%dx%d) is not the left one's size (%dx%d)",
                        c.calibration.c_str(), rig_.rgb.width, rig_.rgb.height, rig_.left.width,
                        rig_.left.height);
  return Status::ok();
}

Status V4l2SourceStage::start(engine::StartContext& sc) {
  start_camera_source(sc, rig_, config_.rgb_from_left, frame);
  V4l2CaptureConfig cc;
  cc.fourcc = v4l2_fourcc_from_name(config_.format);
  cc.width = pair_ ? rig_.left.width : 2 * rig_.left.width;
  cc.height = rig_.left.height;
  cc.fps = config_.fps;
  cc.buffers = static_cast<int>(config_.buffers);
  cc.exposure_us = static_cast<int>(config_.exposure_us);
  cc.gain = static_cast<int>(config_.gain);
  cc.y16_shift = static_cast<int>(config_.y16_shift);
  const int n = pair_ ? 2 : 1;
  for (int side = 0; side < n; ++side) {
    cc.device = side == 0 ? config_.device : config_.device_right;
    ALIGHT_RETURN_IF_ERROR(V4l2Capture::open(*dev_, cc, &cap_[side]));
    dmabuf_[side] = cap_[side]->dmabuf_exported();
  }
  epoll_fd_ = epoll_create1(EPOLL_CLOEXEC);
  if (epoll_fd_ < 0) return Status(StatusCode::kInternal, "epoll_create1 failed");
  for (int side = 0; side < n; ++side) {
    epoll_event ev{};
    ev.events = EPOLLIN | EPOLLERR | EPOLLHUP;
    ev.data.u32 = static_cast<std::uint32_t>(side);
    if (epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, cap_[side]->fd(), &ev) != 0)
      return Status::make(StatusCode::kInternal, "%s: epoll_ctl failed",
                          cap_[side]->device().c_str());
  }
  if (pair_) {
    for (int side = 0; side < 2; ++side) {
      for (int k = 0; k < kSlots; ++k) {
        slot_[side][static_cast<std::size_t>(k)].create(cc.height, cc.width, CV_8UC1);
        free_[side][static_cast<std::size_t>(k)] = k;
      }
      num_free_[side] = kSlots;
    }
    TimeNs tol = static_cast<TimeNs>(config_.pair_tolerance_ms * 1e6);
    if (tol == 0) {
      TimeNs period = cap_[0]->frame_period_ns();
      if (period <= 0 && config_.fps > 0) period = static_cast<TimeNs>(1e9 / config_.fps);
      if (period <= 0)
        return Status::make(StatusCode::kFailedPrecondition,
                            "%s: the driver gives no frame period; set pair_tolerance_ms or fps",
                            config_.device.c_str());
      tol = period / 2;
    }
    pairer_ = std::make_unique<StereoPairer>(tol);
  } else {
    sbs_.create(cc.height, cc.width, CV_8UC1);
  }
  emitted_ = 0;
  timeouts_ = 0;
  ended_ = false;
  end_reason_ = Status::ok();
  for (int side = 0; side < n; ++side) ALIGHT_RETURN_IF_ERROR(cap_[side]->start());
  return Status::ok();
}

Status V4l2SourceStage::emit(engine::Context& ctx, const cv::Mat& left, const cv::Mat& right,
                             TimeNs stamp) {
  auto f = frame.acquire();
  if (!f) return Status(StatusCode::kResourceExhausted, "v4l2_source: pool exhausted");
  left.copyTo(f->left);  // same size and type: no allocation
  right.copyTo(f->right);
  if (config_.rgb_from_left) cv::cvtColor(f->left, f->rgb, cv::COLOR_GRAY2BGR);
  f->seq = static_cast<std::uint64_t>(emitted_);
  f->stamp_ns = stamp;
  f->pose = Pose{stamp, Transform::Identity()};
  ctx.set_stamp_ns(stamp);
  frame.publish(std::move(f));
  ++emitted_;
  return Status::ok();
}

// One readiness event of a device: dequeue one buffer; emit a frame if one is complete.
Status V4l2SourceStage::on_ready(engine::Context& ctx, int side, bool* emitted) {
  *emitted = false;
  V4l2Capture& cap = *cap_[side];
  std::uint32_t seq = 0;
  TimeNs stamp = 0;
  bool got = false;
  if (!pair_) {
    ALIGHT_RETURN_IF_ERROR(cap.dequeue_into(sbs_, &seq, &stamp, &got, ctx.now_ns()));
    if (!got) return Status::ok();
    const int w = rig_.left.width;
    ALIGHT_RETURN_IF_ERROR(emit(ctx, sbs_.colRange(0, w), sbs_.colRange(w, 2 * w), stamp));
    *emitted = true;
    return Status::ok();
  }
  // num_free_ > 0 always: the pairer holds at most kDepth slots of a side. The pairer sees
  // slot ids side * kSlots + k, so a dropped id names its side.
  const int k = free_[side][static_cast<std::size_t>(num_free_[side] - 1)];
  ALIGHT_RETURN_IF_ERROR(
      cap.dequeue_into(slot_[side][static_cast<std::size_t>(k)], &seq, &stamp, &got, ctx.now_ns()));
  if (!got) return Status::ok();
  --num_free_[side];
  StereoPairer::Pair p;
  bool paired = false;
  std::array<int, StereoPairer::kDepth + 1> dropped;
  int num_dropped = 0;
  pairer_->offer(side, side * kSlots + k, stamp, &p, &paired, &dropped, &num_dropped);
  auto release = [this](int id) {
    const int s = id / kSlots;
    free_[s][static_cast<std::size_t>(num_free_[s]++)] = id % kSlots;
  };
  for (int d = 0; d < num_dropped; ++d) release(dropped[static_cast<std::size_t>(d)]);
  if (!paired) return Status::ok();
  const cv::Mat& left = slot_[0][static_cast<std::size_t>(p.left % kSlots)];
  const cv::Mat& right = slot_[1][static_cast<std::size_t>(p.right % kSlots)];
  Status s = emit(ctx, left, right, p.left_ns);
  release(p.left);
  release(p.right);
  ALIGHT_RETURN_IF_ERROR(s);
  *emitted = true;
  return Status::ok();
}

Status V4l2SourceStage::process(engine::Context& ctx) {
  if (ended_ || (config_.frames > 0 && emitted_ >= config_.frames))
    return Status(StatusCode::kEndOfStream, "");
  const TimeNs deadline = engine::monotonic_now_ns() + config_.timeout_ms * kNsPerMs;
  for (;;) {
    const TimeNs left_ns = deadline - engine::monotonic_now_ns();
    if (left_ns <= 0) {
      ++timeouts_;
      return Status::make(StatusCode::kDataLoss, "v4l2_source: %s: no frame in %lld ms",
                          config_.device.c_str(), static_cast<long long>(config_.timeout_ms));
    }
    epoll_event ev[2];
    const int n =
        epoll_wait(epoll_fd_, ev, 2, static_cast<int>((left_ns + kNsPerMs - 1) / kNsPerMs));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return Status(StatusCode::kInternal, "v4l2_source: epoll_wait failed");
    for (int k = 0; k < n; ++k) {
      bool emitted = false;
      Status s = on_ready(ctx, static_cast<int>(ev[k].data.u32), &emitted);
      if (s.code() == StatusCode::kEndOfStream) {
        ended_ = true;
        end_reason_ = s;
        return s;
      }
      if (!s.is_ok()) return s;
      if (emitted) return Status::ok();
    }
  }
}

void V4l2SourceStage::release_captures() {
  for (int side = 0; side < 2; ++side) {
    if (cap_[side]) final_stats_[side] = cap_[side]->stats();
    cap_[side].reset();
  }
  if (epoll_fd_ >= 0) ::close(epoll_fd_);
  epoll_fd_ = -1;
}

void V4l2SourceStage::stop() {
  if (!end_reason_.is_ok())
    std::fprintf(stderr, "alight: v4l2_source: %s after %lld frames; the graph ends\n",
                 end_reason_.message(), static_cast<long long>(emitted_));
  release_captures();
}

V4l2Stats V4l2SourceStage::stats(int side) const {
  return cap_[side] ? cap_[side]->stats() : final_stats_[side];
}

std::string V4l2SourceStage::report_text() const {
  std::ostringstream os;
  const int n = pair_ ? 2 : 1;
  for (int side = 0; side < n; ++side) {
    const V4l2Stats s = stats(side);
    os << "v4l2_source: " << (side == 0 ? config_.device : config_.device_right) << ": " << s.frames
       << " frames, " << s.dropped << " dropped by the driver, " << s.errors << " with errors, "
       << s.empty << " empty, " << s.nonmonotonic << " with stamps going back"
       << (dmabuf_[side] ? "; buffers exported as DMABUF" : "") << "\n";
  }
  os << "v4l2_source: " << emitted_ << " frames emitted";
  if (pair_) os << ", " << unmatched() << " unmatched";
  os << ", " << timeouts_ << " timeouts";
  if (!end_reason_.is_ok()) os << "; ended: " << end_reason_.message();
  os << "\nv4l2_source: poses are identity (no odometry reaches this stage: a still rig)\n";
  return os.str();
}

std::string V4l2SourceStage::report_json() const {
  std::ostringstream os;
  os << "{\"emitted\": " << emitted_ << ", \"poses\": \"identity\", \"unmatched\": " << unmatched()
     << ", \"timeouts\": " << timeouts_
     << ", \"disconnected\": " << (disconnected() ? "true" : "false") << ", \"devices\": [";
  const int n = pair_ ? 2 : 1;
  for (int side = 0; side < n; ++side) {
    const V4l2Stats s = stats(side);
    os << (side ? ", " : "") << "{\"device\": \""
       << (side == 0 ? config_.device : config_.device_right) << "\", \"frames\": " << s.frames
       << ", \"dropped\": " << s.dropped << ", \"errors\": " << s.errors
       << ", \"empty\": " << s.empty << ", \"nonmonotonic\": " << s.nonmonotonic
       << ", \"dmabuf\": " << (dmabuf_[side] ? "true" : "false") << "}";
  }
  os << "]}";
  return os.str();
}

void register_v4l2_stages(engine::StageRegistry& r) {
  r.add<V4l2SourceStage>("v4l2_source", "stereo Frames from V4L2 cameras");
}

}  // namespace alight::drivers

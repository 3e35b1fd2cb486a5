// The v4l2_source stage: a stereo camera through V4L2 (capture loop in v4l2.hpp).
#pragma once

#include <array>
#include <memory>
#include <string>

#include "alight/drivers/v4l2.hpp"
#include "alight/engine/registry.hpp"
#include "alight/engine/reporter.hpp"
#include "alight/engine/stage.hpp"
#include "alight/frame.hpp"

namespace alight::drivers {

// v4l2_source — stereo Frames from V4L2 cameras, paced by the camera.
//   outputs: frame (Frame: left, right CV_8UC1 of the calibration's sizes; rgb only with
//            rgb_from_left; no depth or labels; pose identity at the frame's stamp: no
//            odometry reaches this stage, so the map assumes a rig that does not move)
//   params:  calibration (alight calib.yaml of the rig, required), device (/dev/video0),
//            device_right ("" = one device whose image holds left | right side by side, as
//            ZED and ELP stereo cameras send; else a second camera paired by timestamp),
//            format (GREY | Y16 | YUYV, default GREY; Y16 keeps value >> y16_shift, default
//            8; YUYV keeps the luma), width/height (0 = from the calibration: 2 × left width
//            side by side), fps (0 = the driver's), buffers (mmap buffers, default 4),
//            exposure_us (0 = the camera's auto exposure), gain (-1 = the camera's),
//            pair_tolerance_ms (0 = half a frame period), frames (0 = until stopped or
//            unplugged), timeout_ms (default 1000: a call with no frame in this long fails,
//            counted, and the next call waits again), rgb_from_left (false)
//   publishes on the board: "rig" (RigCalibration from the calibration file)
//   timestamps: the driver's CLOCK_MONOTONIC buffer stamps (the live engine clock's base);
//            the left camera's for a pair; the engine clock at dequeue for a driver without
//            monotonic stamps. Frames whose stamp does not increase are dropped and counted.
//   pacing:  process() waits in epoll_wait for the camera (give the node rate_hz 0); buffers
//            are re-queued as soon as their image is copied out
//   counted: frames, dropped (sequence gaps), errors (V4L2_BUF_FLAG_ERROR), empty
//            (bytesused 0), nonmonotonic, unmatched (pair frames without a partner within
//            the tolerance), timeouts; printed at the end of a run (report)
//   unplug:  a camera that goes away ends the stream (kEndOfStream): the graph drains and
//            every stage's stop() runs, so recorders flush; stop() reports which camera went
//   memory:  the drivers' mmap buffers (also exported as DMABUF fds where the driver can: see
//            V4l2Capture::dmabuf_fd), one staging image per device (pair: 5 per side);
//            process() allocates nothing, takes no lock and throws nothing
//   example: {name: driver, stage: v4l2_source, rate_hz: 0,
//             params: {calibration: rig/calib.yaml, device: /dev/video0, format: YUYV}}
class V4l2SourceStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config {
    std::string calibration;
    std::string device = "/dev/video0";
    std::string device_right;
    std::string format = "GREY";
    std::int64_t width = 0, height = 0;
    double fps = 0.0;
    std::int64_t buffers = 4;
    std::int64_t exposure_us = 0;
    std::int64_t gain = -1;
    std::int64_t y16_shift = 8;
    double pair_tolerance_ms = 0.0;
    std::int64_t frames = 0;
    std::int64_t timeout_ms = 1000;
    bool rgb_from_left = false;
  };
  V4l2SourceStage();
  ~V4l2SourceStage() override;
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  void stop() override;
  std::string report_text() const override;
  std::string report_json() const override;
  engine::Output<Frame> frame{this, "frame"};

  // Tests: the device calls go here instead of the kernel (set before start()).
  void set_device(V4l2Device* dev) { dev_ = dev; }
  V4l2Stats stats(int side) const;
  std::uint64_t unmatched() const { return pairer_ ? pairer_->unmatched() : 0; }
  std::uint64_t timeouts() const { return timeouts_; }
  bool disconnected() const { return !end_reason_.is_ok(); }

 private:
  static constexpr int kSlots = StereoPairer::kDepth + 1;
  Status emit(engine::Context& ctx, const cv::Mat& left, const cv::Mat& right, TimeNs stamp);
  Status on_ready(engine::Context& ctx, int side, bool* emitted);
  void release_captures();

  Config config_;
  RigCalibration rig_;
  V4l2Device* dev_ = nullptr;
  bool pair_ = false;
  std::unique_ptr<V4l2Capture> cap_[2];
  int epoll_fd_ = -1;
  cv::Mat sbs_;                          // side by side: the device's whole image
  std::array<cv::Mat, kSlots> slot_[2];  // pair: staging images per side
  std::array<int, kSlots> free_[2];
  int num_free_[2] = {0, 0};
  std::unique_ptr<StereoPairer> pairer_;
  std::int64_t emitted_ = 0;
  std::uint64_t timeouts_ = 0;
  Status end_reason_;  // why the stream ended early (a camera gone), reported in stop()
  bool ended_ = false;
  V4l2Stats final_stats_[2];
  bool dmabuf_[2] = {false, false};
};

void register_v4l2_stages(engine::StageRegistry& registry);

}  // namespace alight::drivers

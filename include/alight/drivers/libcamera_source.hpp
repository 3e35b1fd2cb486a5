// The libcamera_source stage, the completion hand-off it uses, and libcamera camera listing.
// libcamera's own headers stay in drivers/libcamera/: nothing here needs them.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "alight/engine/registry.hpp"
#include "alight/engine/reporter.hpp"
#include "alight/engine/spsc_queue.hpp"
#include "alight/engine/stage.hpp"
#include "alight/frame.hpp"

namespace alight::drivers {

// CompletionQueue — hands completed requests from libcamera's thread to the engine's.
//   producer (libcamera's thread, in the requestCompleted handler): push(item): a lock-free
//   SPSC push and an 8-byte write to an eventfd; nothing else runs there.
//   consumer (the stage's thread): wait(timeout_ms) polls the eventfd, pop() takes the oldest
//   item or nullptr. The eventfd is reset before the queue is read, so an item pushed while
//   the consumer drains wakes the next wait (at worst one spurious wake-up).
//   memory: the ring of `capacity` pointers and the eventfd, made in the constructor.
class CompletionQueue {
 public:
  explicit CompletionQueue(std::size_t capacity);
  ~CompletionQueue();
  CompletionQueue(const CompletionQueue&) = delete;
  CompletionQueue& operator=(const CompletionQueue&) = delete;
  bool valid() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  bool push(void* item);  // false when full (more in flight than the capacity)
  // True when the eventfd fired (items may be ready), false on timeout.
  bool wait(int timeout_ms);
  void* pop();

 private:
  int fd_ = -1;
  engine::SpscQueue<void*> queue_;
};

// What `alight cameras` lists for one libcamera camera.
struct LibcameraCameraInfo {
  std::string id, model;
  struct Format {
    std::string pixel_format;
    std::vector<std::pair<int, int>> sizes;
  };
  std::vector<Format> formats;  // of a VideoRecording stream
};
// Starts a CameraManager, lists its cameras, stops it. *error is set when it cannot start.
std::vector<LibcameraCameraInfo> list_libcamera_cameras(std::string* error);
// The libcamera version the build uses ("0.0.3").
std::string libcamera_version();

// libcamera_source — stereo Frames from a libcamera camera whose image holds left | right
// side by side (one sensor or a combined stereo pipeline).
//   outputs: frame (Frame: left, right CV_8UC1 of the calibration's sizes; rgb only with
//            rgb_from_left; pose identity at the stamp: no odometry reaches this stage)
//   params:  calibration (alight calib.yaml, required), camera (libcamera id; "" = the
//            first), pixel_format (YUV420 | NV12 | R8, default YUV420: the luma plane is
//            used), buffers (requests in flight, default 4), exposure_us (0 = auto exposure),
//            analogue_gain (0 = auto), frames (0 = until stopped), timeout_ms (1000: a call
//            with no frame in this long fails and is counted), rgb_from_left (false)
//   publishes on the board: "rig"
//   threads: libcamera's thread only pushes the completed Request onto a CompletionQueue and
//            writes its eventfd; process() (the engine's thread) waits on the eventfd,
//            copies the luma out, marks the Request for reuse with its buffer and queues it
//            again. Requests and buffers (FrameBufferAllocator) are made once in start().
//   timestamps: the sensor timestamp of the buffer (CLOCK_MONOTONIC, the live engine
//            clock's base); a stamp that does not increase drops the frame (counted)
//   counted: frames, dropped (sequence gaps), errors (FrameError / failed requests),
//            nonmonotonic, timeouts
//   memory: the allocator's buffers mapped once; process() allocates nothing of its own, but
//            Camera::queueRequest posts a message inside libcamera (the run's alloc column
//            shows it)
//   example: {name: driver, stage: libcamera_source, rate_hz: 0,
//             params: {calibration: rig/calib.yaml}}
class LibcameraSourceStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config {
    std::string calibration;
    std::string camera;
    std::string pixel_format = "YUV420";
    std::int64_t buffers = 4;
    std::int64_t exposure_us = 0;
    double analogue_gain = 0.0;
    std::int64_t frames = 0;
    std::int64_t timeout_ms = 1000;
    bool rgb_from_left = false;
  };
  LibcameraSourceStage();
  ~LibcameraSourceStage() override;
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  void stop() override;
  std::string report_text() const override;
  std::string report_json() const override;
  engine::Output<Frame> frame{this, "frame"};

 private:
  struct Impl;
  Config config_;
  RigCalibration rig_;
  std::unique_ptr<Impl> impl_;
};

void register_libcamera_stages(engine::StageRegistry& registry);

}  // namespace alight::drivers

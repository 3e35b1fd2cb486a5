// V4L2 capture: the device seam, the streaming capture loop, stereo pairing by timestamp and
// device enumeration. The v4l2_source stage (v4l2_source.hpp) is built from these pieces.
//
// ==Seam== every device call (open, close, ioctl, mmap, munmap) goes through V4l2Device.
// linux_v4l2_device() is the kernel; FakeV4l2 (v4l2_fake.hpp) follows the kernel's V4L2
// semantics in memory, so the real capture loop runs in CTest without a camera. Readiness is
// waited on with the real epoll in both cases: the fake's file descriptors are eventfds.
//
// ==Capture== mmap streaming: the device is opened non-blocking, N buffers are requested,
// mapped, exported as DMABUF fds where the driver can (VIDIOC_EXPBUF), and queued, and the loop
// dequeues one buffer when epoll says the fd is readable, converts it to 8-bit grey into a caller's
// preallocated image, and queues it again at once. Counted: sequence gaps (frames the driver
// dropped; 32-bit sequence numbers that wrap are handled), buffers flagged V4L2_BUF_FLAG_ERROR,
// empty buffers (bytesused 0), and timestamps that do not increase; such buffers are re-queued and
// not delivered. A device that goes away (ENODEV, EPOLLERR) is reported as kEndOfStream with a
// message naming it.
//
// ==Time== buffers stamped by the driver with V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC carry
// CLOCK_MONOTONIC, the live engine clock's own base, and are used as they are; buffers with
// another timestamp source are stamped with the engine clock when they are dequeued.
//
// ==Thread safety== one V4l2Capture per thread. ==Memory== the N mmap'd buffers, mapped in
// open(); dequeue_into() allocates nothing.
#pragma once

#include <linux/videodev2.h>
#include <sys/types.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::drivers {

// The system calls a V4L2 client makes. Each follows its POSIX contract: -1 (or MAP_FAILED)
// and errno on failure.
class V4l2Device {
 public:
  virtual ~V4l2Device() = default;
  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(std::size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int munmap(void* addr, std::size_t length) = 0;
};

// The kernel's V4L2 (open(2), ioctl(2) retried on EINTR, mmap(2)).
V4l2Device& linux_v4l2_device();

// "GREY", "Y16", "YUYV" <-> V4L2 fourcc; 0 for an unknown name.
std::uint32_t v4l2_fourcc_from_name(const std::string& name);
std::string v4l2_fourcc_name(std::uint32_t fourcc);  // "GREY", "Y16 ", "MJPG", ...

struct V4l2CaptureConfig {
  std::string device = "/dev/video0";
  std::uint32_t fourcc = V4L2_PIX_FMT_GREY;  // GREY, Y16 or YUYV
  int width = 640, height = 480;             // the device's image (both halves side by side)
  double fps = 0.0;                          // 0 = leave the driver's rate
  int buffers = 4;                           // mmap buffers asked for (the driver may adjust)
  int exposure_us = 0;                       // > 0: manual exposure (V4L2 100 us units)
  int gain = -1;                             // >= 0: V4L2_CID_GAIN
  int y16_shift = 8;                         // Y16 -> 8 bit: value >> y16_shift
};

struct V4l2Stats {
  std::uint64_t frames = 0;        // buffers delivered
  std::uint64_t dropped = 0;       // frames missing from the sequence numbers (driver drops)
  std::uint64_t errors = 0;        // buffers with V4L2_BUF_FLAG_ERROR
  std::uint64_t empty = 0;         // buffers with bytesused 0
  std::uint64_t nonmonotonic = 0;  // timestamps not after the previous one
};

// One streaming capture device.
class V4l2Capture {
 public:
  // Opens, checks the capabilities, sets the format (the device must give exactly the asked
  // size and pixel format), the frame rate and the controls, requests, maps and queues the
  // buffers. Errors name the device and what it refused.
  static Status open(V4l2Device& dev, const V4l2CaptureConfig& config,
                     std::unique_ptr<V4l2Capture>* out);
  ~V4l2Capture();
  V4l2Capture(const V4l2Capture&) = delete;
  V4l2Capture& operator=(const V4l2Capture&) = delete;

  Status start();  // VIDIOC_STREAMON
  void stop();     // VIDIOC_STREAMOFF (every buffer returns to the application)
  // The fd to wait on for EPOLLIN (a buffer is ready) and EPOLLERR (the device went away).
  int fd() const { return fd_; }
  const std::string& device() const { return config_.device; }
  const V4l2CaptureConfig& config() const { return config_; }
  std::size_t num_buffers() const { return buffers_.size(); }
  const V4l2Stats& stats() const { return stats_; }
  bool disconnected() const { return disconnected_; }
  // The driver's frame period (VIDIOC_G_PARM), 0 when it does not say.
  TimeNs frame_period_ns() const { return frame_period_ns_; }
  // DMABUF fds of the buffers (VIDIOC_EXPBUF), for zero-copy consumers such as a GPU import;
  // -1 each when the driver cannot export. Owned by the capture, closed with it.
  bool dmabuf_exported() const { return !dmabuf_fds_.empty() && dmabuf_fds_[0] >= 0; }
  int dmabuf_fd(std::size_t buffer) const {
    return buffer < dmabuf_fds_.size() ? dmabuf_fds_[buffer] : -1;
  }

  // Dequeues at most one buffer without blocking. A good buffer is converted into grey
  // (CV_8UC1 of the device's size, preallocated by the caller) with its sequence number and
  // timestamp, re-queued, and *got is set. No buffer ready: OK with *got false. A bad buffer
  // (error flag, empty, timestamp going back) is counted, re-queued, and *got is false.
  // The device gone: kEndOfStream naming it. now_ns stamps buffers whose timestamps are not
  // on CLOCK_MONOTONIC.
  Status dequeue_into(cv::Mat& grey, std::uint32_t* sequence, TimeNs* stamp_ns, bool* got,
                      TimeNs now_ns);

 private:
  V4l2Capture(V4l2Device& dev, const V4l2CaptureConfig& c) : dev_(dev), config_(c) {}
  Status setup();
  Status set_control(std::uint32_t id, std::int32_t value, const char* name);
  Status convert(const unsigned char* data, std::size_t bytes, cv::Mat& grey) const;
  Status fail_errno(const char* what) const;

  struct Buffer {
    void* data = nullptr;
    std::size_t length = 0;
  };
  V4l2Device& dev_;
  V4l2CaptureConfig config_;
  int fd_ = -1;
  std::uint32_t bytesperline_ = 0, sizeimage_ = 0;
  std::vector<Buffer> buffers_;
  std::vector<int> dmabuf_fds_;
  bool streaming_ = false, disconnected_ = false;
  bool have_last_ = false;
  std::uint32_t last_sequence_ = 0;
  TimeNs last_stamp_ns_ = 0;
  TimeNs frame_period_ns_ = 0;
  V4l2Stats stats_;
};

// Pairs the frames of two free-running cameras by timestamp. Each side keeps a small FIFO of
// frames waiting for a partner (slot indices the caller owns); the oldest frames of the two
// sides pair when their stamps are within the tolerance (half a frame period), otherwise the
// older of the two can never pair (the other side only gets newer) and is dropped. A side whose
// FIFO is full drops its oldest. Every drop is counted. No allocation after construction.
class StereoPairer {
 public:
  static constexpr int kDepth = 4;  // frames a side may wait
  explicit StereoPairer(TimeNs tolerance_ns) : tolerance_ns_(tolerance_ns) {}

  struct Pair {
    int left = -1, right = -1;  // slots
    TimeNs left_ns = 0, right_ns = 0;
  };
  // Offers a new frame of side 0 (left) or 1 (right) held in `slot`. Slots that are dropped
  // are written to dropped[] (at most kDepth + 1 of them) with their count; a completed pair
  // is returned with *paired true. A slot that is neither dropped nor paired is still held.
  void offer(int side, int slot, TimeNs stamp_ns, Pair* pair, bool* paired,
             std::array<int, kDepth + 1>* dropped, int* num_dropped);
  std::uint64_t unmatched() const { return unmatched_; }
  std::uint64_t pairs() const { return pairs_; }
  // Frames waiting on a side (for tests and for returning their slots).
  int waiting(int side) const { return count_[side]; }
  int waiting_slot(int side, int k) const { return fifo_[side][(head_[side] + k) % kDepth].slot; }

 private:
  struct Entry {
    int slot = -1;
    TimeNs stamp_ns = 0;
  };
  void pop(int side) {
    head_[side] = (head_[side] + 1) % kDepth;
    --count_[side];
  }
  const Entry& front(int side) const { return fifo_[side][head_[side]]; }
  TimeNs tolerance_ns_;
  Entry fifo_[2][kDepth];
  int head_[2] = {0, 0}, count_[2] = {0, 0};
  std::uint64_t unmatched_ = 0, pairs_ = 0;
};

// What `alight cameras` lists for one V4L2 node.
struct V4l2FrameSize {
  int width = 0, height = 0;  // a discrete size, or the maximum of a stepwise range
  int min_width = 0, min_height = 0;
  bool stepwise = false;
};
struct V4l2FormatInfo {
  std::uint32_t fourcc = 0;
  std::string description;
  std::vector<V4l2FrameSize> sizes;
};
struct V4l2DeviceInfo {
  std::string path, driver, card, bus_info;
  bool capture = false, streaming = false;  // a video capture node with streaming I/O
  std::vector<V4l2FormatInfo> formats;
  std::string error;  // why the node could not be queried (busy, permission), else empty
};
// Queries one node: VIDIOC_QUERYCAP, ENUM_FMT, ENUM_FRAMESIZES.
V4l2DeviceInfo query_v4l2_device(V4l2Device& dev, const std::string& path);
// /dev/video* in numeric order (paths only).
std::vector<std::string> v4l2_device_paths(const std::string& dev_dir = "/dev");

}  // namespace alight::drivers

// A fake V4L2 device that follows the kernel's semantics, for tests without a camera.
//
// Each node added with add_node() answers open(path): the returned fd is a non-blocking
// eventfd that is readable exactly when a filled buffer waits to be dequeued or the device is
// gone (level-triggered, as the kernel's poll), so the capture loop waits on it with the real
// epoll. Buffers are memfds, mapped with the real mmap at the offsets VIDIOC_QUERYBUF gives.
//
// Implemented: QUERYCAP, ENUM_FMT, ENUM_FRAMESIZES, G_FMT, S_FMT (the nearest supported size,
// as drivers do), S_PARM, G_CTRL/S_CTRL (exposure, gain), REQBUFS (count 0 frees; a count
// below min_buffers is raised), QUERYBUF, EXPBUF, QBUF (EINVAL for a buffer already queued or out
// of range), DQBUF (EAGAIN when none is done, EINVAL when not streaming), STREAMON, STREAMOFF
// (every buffer back to the application); other requests fail with ENOTTY. After a
// disconnect every call fails with ENODEV and the fd stays readable.
//
// The camera is scripted: each frame of the script is captured into the oldest queued buffer
// as soon as one is queued while streaming (a camera faster than its reader), with the
// script's sequence number, timestamp, flags and bytesused; the pixels are a pattern of the
// frame's index and the node's seed (pattern_pixel()), stored in the node's format (Y16
// MSB-aligned, YUYV with neutral chroma), with each line padded to bytesperline. A script entry
// may also unplug the device.
//
// ==Thread safety== one mutex guards every node: calls may come from any thread, and the test
// may script frames while a graph captures.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "alight/drivers/v4l2.hpp"

namespace alight::drivers {

class FakeV4l2 final : public V4l2Device {
 public:
  struct NodeSpec {
    std::string card = "alight fake camera";
    std::uint32_t fourcc = V4L2_PIX_FMT_GREY;  // the one pixel format offered
    std::vector<std::pair<int, int>> sizes = {{640, 480}};
    int line_padding = 0;  // bytes at the end of every line (bytesperline > width * bpp)
    int min_buffers = 2;
    int seed = 0;                      // varies the pixel pattern between nodes
    bool monotonic_timestamps = true;  // V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, else _UNKNOWN
    bool dmabuf_export = true;         // VIDIOC_EXPBUF (a dup of the buffer's memfd), else ENOTTY
  };
  struct ScriptFrame {
    std::uint32_t sequence = 0;
    TimeNs stamp_ns = 0;
    bool error = false;   // V4L2_BUF_FLAG_ERROR
    bool empty = false;   // bytesused 0
    bool unplug = false;  // the device goes away here (no frame)
  };

  FakeV4l2();
  ~FakeV4l2() override;

  void add_node(const std::string& path, const NodeSpec& spec);
  // Appends frames to a node's script; they are captured as buffers get queued.
  void script(const std::string& path, const std::vector<ScriptFrame>& frames);
  // n frames of seq first_sequence.. stamped first_ns + k * period_ns.
  static std::vector<ScriptFrame> steady(int n, std::uint32_t first_sequence, TimeNs first_ns,
                                         TimeNs period_ns);
  // The 8-bit grey value the camera shows at (x, y) of the k-th scripted frame of a node.
  static std::uint8_t pattern_pixel(int seed, std::uint64_t k, int x, int y) {
    return static_cast<std::uint8_t>((x + 3 * y + 7 * static_cast<int>(k % 64) + 41 * seed) & 0xff);
  }
  // What the application has set through S_CTRL (0 if never set).
  std::int32_t control(const std::string& path, std::uint32_t id) const;
  int open_count(const std::string& path) const;  // fds currently open on the node

  int open(const char* path, int flags) override;
  int close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  void* mmap(std::size_t length, int prot, int flags, int fd, off_t offset) override;
  int munmap(void* addr, std::size_t length) override;

 private:
  struct Node;
  Node* node_of_fd(int fd);
  int do_ioctl(Node& n, unsigned long request, void* arg);
  void capture(Node& n);           // fills queued buffers from the script
  void update_readiness(Node& n);  // the eventfd readable iff a buffer is done or gone
  void free_buffers(Node& n);

  mutable std::mutex mu_;
  std::map<std::string, std::unique_ptr<Node>> nodes_;
  std::map<int, Node*> fds_;
};

}  // namespace alight::drivers

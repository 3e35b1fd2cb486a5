// V4l2Capture (mmap streaming) and StereoPairer; see v4l2.hpp.
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "alight/drivers/v4l2.hpp"

namespace alight::drivers {

Status V4l2Capture::fail_errno(const char* what) const {
  const int e = errno;
  return Status::make(e == ENODEV ? StatusCode::kEndOfStream : StatusCode::kFailedPrecondition,
                      "%s: %s: %s", config_.device.c_str(), what, std::strerror(e));
}

Status V4l2Capture::open(V4l2Device& dev, const V4l2CaptureConfig& config,
                         std::unique_ptr<V4l2Capture>* out) {
  std::unique_ptr<V4l2Capture> c(new V4l2Capture(dev, config));
  ALIGHT_RETURN_IF_ERROR(c->setup());
  *out = std::move(c);
  return Status::ok();
}

V4l2Capture::~V4l2Capture() {
  stop();
  for (const Buffer& b : buffers_)
    if (b.data) dev_.munmap(b.data, b.length);
  buffers_.clear();
  for (int fd : dmabuf_fds_)
    if (fd >= 0) ::close(fd);
  dmabuf_fds_.clear();
  if (fd_ >= 0) {
    if (!disconnected_) {  // give the buffers back to the driver
      v4l2_requestbuffers r{};
      r.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      r.memory = V4L2_MEMORY_MMAP;
      (void)dev_.ioctl(fd_, VIDIOC_REQBUFS, &r);
    }
    dev_.close(fd_);
  }
}

Status V4l2Capture::set_control(std::uint32_t id, std::int32_t value, const char* name) {
  v4l2_control c{};
  c.id = id;
  c.value = value;
  if (dev_.ioctl(fd_, VIDIOC_S_CTRL, &c) != 0) {
    const int e = errno;
    return Status::make(StatusCode::kFailedPrecondition, "%s: cannot set %s to %d: %s",
                        config_.device.c_str(), name, static_cast<int>(value), std::strerror(e));
  }
  return Status::ok();
}

Status V4l2Capture::setup() {
  const V4l2CaptureConfig& c = config_;
  const char* dev = c.device.c_str();
  if (c.fourcc != V4L2_PIX_FMT_GREY && c.fourcc != V4L2_PIX_FMT_Y16 &&
      c.fourcc != V4L2_PIX_FMT_YUYV)
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: pixel format %s: not one of GREY, Y16, YUYV", dev,
                        v4l2_fourcc_name(c.fourcc).c_str());
  if (c.buffers < 2 || c.buffers > 32)
    return Status::make(StatusCode::kOutOfRange, "%s: buffers: %d not in [2, 32]", dev, c.buffers);
  fd_ = dev_.open(dev, O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    const int e = errno;
    return Status::make(StatusCode::kNotFound, "%s: cannot open: %s", dev, std::strerror(e));
  }
  v4l2_capability cap{};
  if (dev_.ioctl(fd_, VIDIOC_QUERYCAP, &cap) != 0)
    return fail_errno("VIDIOC_QUERYCAP (not a V4L2 device?)");
  const std::uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE))
    return Status::make(StatusCode::kFailedPrecondition, "%s: not a video capture device", dev);
  if (!(caps & V4L2_CAP_STREAMING))
    return Status::make(StatusCode::kFailedPrecondition, "%s: no streaming I/O", dev);

  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = static_cast<__u32>(c.width);
  fmt.fmt.pix.height = static_cast<__u32>(c.height);
  fmt.fmt.pix.pixelformat = c.fourcc;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (dev_.ioctl(fd_, VIDIOC_S_FMT, &fmt) != 0) return fail_errno("VIDIOC_S_FMT");
  // Drivers adjust what they cannot do instead of failing: check what we got.
  if (fmt.fmt.pix.pixelformat != c.fourcc || static_cast<int>(fmt.fmt.pix.width) != c.width ||
      static_cast<int>(fmt.fmt.pix.height) != c.height)
    return Status::make(StatusCode::kFailedPrecondition,
                        "%s: asked for %dx%d %s, the device gives %ux%u %s (see alight cameras)",
                        dev, c.width, c.height, v4l2_fourcc_name(c.fourcc).c_str(),
                        fmt.fmt.pix.width, fmt.fmt.pix.height,
                        v4l2_fourcc_name(fmt.fmt.pix.pixelformat).c_str());
  const std::uint32_t bpp = c.fourcc == V4L2_PIX_FMT_GREY ? 1 : 2;
  bytesperline_ = std::max<std::uint32_t>(fmt.fmt.pix.bytesperline, bpp * fmt.fmt.pix.width);
  sizeimage_ = bytesperline_ * fmt.fmt.pix.height;

  if (c.fps > 0) {
    v4l2_streamparm p{};
    p.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    p.parm.capture.timeperframe.numerator = 1000;
    p.parm.capture.timeperframe.denominator = static_cast<__u32>(std::lround(c.fps * 1000));
    if (dev_.ioctl(fd_, VIDIOC_S_PARM, &p) != 0) return fail_errno("VIDIOC_S_PARM (frame rate)");
  }
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (dev_.ioctl(fd_, VIDIOC_G_PARM, &parm) == 0 && parm.parm.capture.timeperframe.denominator > 0)
    frame_period_ns_ = static_cast<TimeNs>(parm.parm.capture.timeperframe.numerator) * kNsPerSec /
                       parm.parm.capture.timeperframe.denominator;
  if (c.exposure_us > 0) {
    ALIGHT_RETURN_IF_ERROR(
        set_control(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, "exposure_auto (manual)"));
    // V4L2_CID_EXPOSURE_ABSOLUTE counts 100 us units.
    ALIGHT_RETURN_IF_ERROR(set_control(
        V4L2_CID_EXPOSURE_ABSOLUTE, std::max(1, (c.exposure_us + 50) / 100), "exposure_absolute"));
  }
  if (c.gain >= 0) ALIGHT_RETURN_IF_ERROR(set_control(V4L2_CID_GAIN, c.gain, "gain"));

  v4l2_requestbuffers req{};
  req.count = static_cast<__u32>(c.buffers);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (dev_.ioctl(fd_, VIDIOC_REQBUFS, &req) != 0) return fail_errno("VIDIOC_REQBUFS (mmap)");
  if (req.count < 2)
    return Status::make(StatusCode::kResourceExhausted, "%s: only %u buffers", dev, req.count);
  buffers_.resize(req.count);
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (dev_.ioctl(fd_, VIDIOC_QUERYBUF, &b) != 0) return fail_errno("VIDIOC_QUERYBUF");
    if (b.length < sizeimage_)
      return Status::make(StatusCode::kFailedPrecondition, "%s: buffer %u holds %u bytes, not %u",
                          dev, i, b.length, sizeimage_);
    void* p = dev_.mmap(b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (p == MAP_FAILED) return fail_errno("mmap");
    buffers_[i] = Buffer{p, b.length};
  }
  // DMABUF export where the driver supports it; a driver without it is no error.
  dmabuf_fds_.assign(req.count, -1);
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_exportbuffer e{};
    e.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    e.index = i;
    e.flags = O_RDONLY | O_CLOEXEC;
    if (dev_.ioctl(fd_, VIDIOC_EXPBUF, &e) != 0) break;
    dmabuf_fds_[i] = e.fd;
  }
  if (!dmabuf_fds_.empty() && dmabuf_fds_.back() < 0) {  // all or none
    for (int& fd : dmabuf_fds_)
      if (fd >= 0) ::close(fd);
    dmabuf_fds_.assign(req.count, -1);
  }
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (dev_.ioctl(fd_, VIDIOC_QBUF, &b) != 0) return fail_errno("VIDIOC_QBUF");
  }
  return Status::ok();
}

Status V4l2Capture::start() {
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (dev_.ioctl(fd_, VIDIOC_STREAMON, &type) != 0) return fail_errno("VIDIOC_STREAMON");
  streaming_ = true;
  return Status::ok();
}

void V4l2Capture::stop() {
  if (!streaming_ || fd_ < 0) return;
  streaming_ = false;
  if (disconnected_) return;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  (void)dev_.ioctl(fd_, VIDIOC_STREAMOFF, &type);
}

Status V4l2Capture::convert(const unsigned char* data, std::size_t bytes, cv::Mat& grey) const {
  const int w = config_.width, h = config_.height;
  if (grey.type() != CV_8UC1 || grey.cols != w || grey.rows != h)
    return Status::make(StatusCode::kInternal, "%s: image buffer is not %dx%d CV_8UC1",
                        config_.device.c_str(), w, h);
  if (bytes < static_cast<std::size_t>(bytesperline_) * (h - 1) +
                  static_cast<std::size_t>(w) * (config_.fourcc == V4L2_PIX_FMT_GREY ? 1 : 2))
    return Status::make(StatusCode::kDataLoss, "%s: short buffer (%zu bytes)",
                        config_.device.c_str(), bytes);
  const int shift = config_.y16_shift;
  for (int y = 0; y < h; ++y) {
    const unsigned char* src = data + static_cast<std::size_t>(y) * bytesperline_;
    unsigned char* dst = grey.ptr<unsigned char>(y);
    switch (config_.fourcc) {
      case V4L2_PIX_FMT_GREY:
        std::memcpy(dst, src, static_cast<std::size_t>(w));
        break;
      case V4L2_PIX_FMT_Y16:  // little-endian 16 bit
        for (int x = 0; x < w; ++x) {
          const unsigned v = (src[2 * x] | (src[2 * x + 1] << 8)) >> shift;
          dst[x] = static_cast<unsigned char>(v > 255 ? 255 : v);
        }
        break;
      default:  // YUYV: the luma of every pixel
        for (int x = 0; x < w; ++x) dst[x] = src[2 * x];
        break;
    }
  }
  return Status::ok();
}

Status V4l2Capture::dequeue_into(cv::Mat& grey, std::uint32_t* sequence, TimeNs* stamp_ns,
                                 bool* got, TimeNs now_ns) {
  *got = false;
  if (disconnected_)
    return Status::make(StatusCode::kEndOfStream, "%s: disconnected", config_.device.c_str());
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  if (dev_.ioctl(fd_, VIDIOC_DQBUF, &b) != 0) {
    if (errno == EAGAIN) return Status::ok();
    if (errno == ENODEV) {
      disconnected_ = true;
      return Status::make(StatusCode::kEndOfStream, "%s: camera disconnected (ENODEV)",
                          config_.device.c_str());
    }
    return fail_errno("VIDIOC_DQBUF");
  }
  // Sequence numbers are 32 bits and wrap: the difference in unsigned arithmetic is the step.
  if (have_last_) stats_.dropped += static_cast<std::uint32_t>(b.sequence - last_sequence_ - 1u);
  have_last_ = true;
  last_sequence_ = b.sequence;

  const bool monotonic =
      (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
  const TimeNs t = monotonic ? static_cast<TimeNs>(b.timestamp.tv_sec) * kNsPerSec +
                                   static_cast<TimeNs>(b.timestamp.tv_usec) * 1000
                             : now_ns;
  Status s = Status::ok();
  bool good = false;
  if (b.flags & V4L2_BUF_FLAG_ERROR) {
    ++stats_.errors;
  } else if (b.bytesused == 0) {
    ++stats_.empty;
  } else if (b.index >= buffers_.size()) {
    s = Status::make(StatusCode::kInternal, "%s: buffer index %u out of range",
                     config_.device.c_str(), b.index);
  } else if (stats_.frames > 0 && t <= last_stamp_ns_) {
    ++stats_.nonmonotonic;
  } else {
    s = convert(static_cast<const unsigned char*>(buffers_[b.index].data), b.bytesused, grey);
    good = s.is_ok();
  }
  // Back to the driver at once: the image is already copied out.
  if (b.index < buffers_.size()) {
    v4l2_buffer q{};
    q.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    q.memory = V4L2_MEMORY_MMAP;
    q.index = b.index;
    if (dev_.ioctl(fd_, VIDIOC_QBUF, &q) != 0) {
      if (errno == ENODEV) {
        disconnected_ = true;
        return Status::make(StatusCode::kEndOfStream, "%s: camera disconnected (ENODEV)",
                            config_.device.c_str());
      }
      return fail_errno("VIDIOC_QBUF");
    }
  }
  if (!good) return s;
  ++stats_.frames;
  last_stamp_ns_ = t;
  *sequence = b.sequence;
  *stamp_ns = t;
  *got = true;
  return Status::ok();
}

// --- StereoPairer -------------------------------------------------------------------------

void StereoPairer::offer(int side, int slot, TimeNs stamp_ns, Pair* pair, bool* paired,
                         std::array<int, kDepth + 1>* dropped, int* num_dropped) {
  *paired = false;
  *num_dropped = 0;
  if (count_[side] == kDepth) {  // waited too long: the oldest can go
    (*dropped)[(*num_dropped)++] = front(side).slot;
    pop(side);
    ++unmatched_;
  }
  fifo_[side][(head_[side] + count_[side]) % kDepth] = Entry{slot, stamp_ns};
  ++count_[side];
  while (count_[0] > 0 && count_[1] > 0) {
    const Entry a = front(0), b = front(1);
    const TimeNs d = a.stamp_ns - b.stamp_ns;
    if (d <= tolerance_ns_ && -d <= tolerance_ns_) {
      *pair = Pair{a.slot, b.slot, a.stamp_ns, b.stamp_ns};
      *paired = true;
      pop(0);
      pop(1);
      ++pairs_;
      return;
    }
    // The older one has no partner: the other side's next frames are newer still.
    const int older = d < 0 ? 0 : 1;
    (*dropped)[(*num_dropped)++] = front(older).slot;
    pop(older);
    ++unmatched_;
  }
}

}  // namespace alight::drivers

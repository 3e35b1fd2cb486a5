// The V4L2 capture loop against FakeV4l2 (memfd buffers, eventfd readiness, real epoll):
// the fake's kernel semantics, frames and their pixels through every format with padded
// lines, sequence gaps, error and empty buffers, 32-bit sequence wrap, timestamps going back,
// controls, a wrong size, and unplugging; the stereo pairer on its own.
#if ALIGHT_WITH_V4L2
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/epoll.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>

#include "alight/drivers/v4l2.hpp"
#include "alight/drivers/v4l2_fake.hpp"

namespace alight::drivers {
namespace {

using Script = std::vector<FakeV4l2::ScriptFrame>;
constexpr TimeNs kPeriod = 33'333'000;  // whole microseconds: V4L2 stamps are timevals
constexpr TimeNs kT0 = 1'000'000'000'000;

struct Rig {
  FakeV4l2 fake;
  std::unique_ptr<V4l2Capture> cap;
  cv::Mat grey;
  int epfd = -1;
  ~Rig() {
    cap.reset();
    if (epfd >= 0) ::close(epfd);
  }
  Status open(const V4l2CaptureConfig& c) {
    ALIGHT_RETURN_IF_ERROR(V4l2Capture::open(fake, c, &cap));
    grey.create(c.height, c.width, CV_8UC1);
    epfd = epoll_create1(0);
    epoll_event ev{};
    ev.events = EPOLLIN;
    epoll_ctl(epfd, EPOLL_CTL_ADD, cap->fd(), &ev);
    return cap->start();
  }
  // Waits for readiness like the stage does, then dequeues once.
  Status next(std::uint32_t* seq, TimeNs* stamp, bool* got) {
    epoll_event ev;
    if (epoll_wait(epfd, &ev, 1, 200) != 1) {
      *got = false;
      return Status(StatusCode::kDataLoss, "no readiness");
    }
    return cap->dequeue_into(grey, seq, stamp, got, 7);
  }
};

V4l2CaptureConfig small(std::uint32_t fourcc = V4L2_PIX_FMT_GREY) {
  V4l2CaptureConfig c;
  c.device = "/dev/video0";
  c.fourcc = fourcc;
  c.width = 64;
  c.height = 48;
  return c;
}
FakeV4l2::NodeSpec spec(std::uint32_t fourcc = V4L2_PIX_FMT_GREY, int padding = 0) {
  FakeV4l2::NodeSpec s;
  s.fourcc = fourcc;
  s.sizes = {{64, 48}, {320, 240}};
  s.line_padding = padding;
  s.seed = 3;
  return s;
}
bool is_pattern(const cv::Mat& m, int seed, std::uint64_t k) {
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      if (m.at<std::uint8_t>(y, x) != FakeV4l2::pattern_pixel(seed, k, x, y)) return false;
  return true;
}

TEST(FakeV4l2, FollowsTheKernelsBufferRules) {
  FakeV4l2 fake;
  fake.add_node("/dev/video0", spec());
  EXPECT_EQ(fake.open("/dev/video9", O_RDWR | O_NONBLOCK), -1);
  EXPECT_EQ(errno, ENOENT);
  const int fd = fake.open("/dev/video0", O_RDWR | O_NONBLOCK);
  ASSERT_GE(fd, 0);
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  f.fmt.pix.width = 300;
  f.fmt.pix.height = 200;
  f.fmt.pix.pixelformat = V4L2_PIX_FMT_YUYV;
  ASSERT_EQ(fake.ioctl(fd, VIDIOC_S_FMT, &f), 0);  // adjusted, not refused
  EXPECT_EQ(f.fmt.pix.width, 320u);
  EXPECT_EQ(f.fmt.pix.pixelformat, V4L2_PIX_FMT_GREY);
  v4l2_requestbuffers r{};
  r.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  r.memory = V4L2_MEMORY_MMAP;
  r.count = 1;
  ASSERT_EQ(fake.ioctl(fd, VIDIOC_REQBUFS, &r), 0);
  EXPECT_EQ(r.count, 2u);  // raised to the driver's minimum
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  EXPECT_EQ(fake.ioctl(fd, VIDIOC_DQBUF, &b), -1);  // not streaming
  EXPECT_EQ(errno, EINVAL);
  b.index = 0;
  ASSERT_EQ(fake.ioctl(fd, VIDIOC_QBUF, &b), 0);
  EXPECT_EQ(fake.ioctl(fd, VIDIOC_QBUF, &b), -1);  // already queued
  EXPECT_EQ(errno, EINVAL);
  b.index = 2;
  EXPECT_EQ(fake.ioctl(fd, VIDIOC_QBUF, &b), -1);  // out of range
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  ASSERT_EQ(fake.ioctl(fd, VIDIOC_STREAMON, &type), 0);
  EXPECT_EQ(fake.ioctl(fd, VIDIOC_DQBUF, &b), -1);  // nothing captured yet
  EXPECT_EQ(errno, EAGAIN);
  EXPECT_EQ(fake.ioctl(fd, VIDIOC_S_FMT, &f), -1);  // busy while streaming
  EXPECT_EQ(errno, EBUSY);
  EXPECT_EQ(fake.ioctl(fd, VIDIOC_LOG_STATUS, nullptr), -1);
  EXPECT_EQ(errno, ENOTTY);
  fake.script("/dev/video0", {FakeV4l2::ScriptFrame{5, kT0}});
  ASSERT_EQ(fake.ioctl(fd, VIDIOC_DQBUF, &b), 0);
  EXPECT_EQ(b.sequence, 5u);
  EXPECT_EQ(b.index, 0u);
  EXPECT_TRUE(b.flags & V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC);
  fake.script("/dev/video0", {FakeV4l2::ScriptFrame{0, 0, false, false, true}});
  EXPECT_EQ(fake.ioctl(fd, VIDIOC_QBUF, &b), -1);
  EXPECT_EQ(errno, ENODEV);
  EXPECT_EQ(fake.close(fd), 0);
  EXPECT_EQ(fake.open("/dev/video0", O_RDWR | O_NONBLOCK), -1);  // gone from /dev
}

TEST(V4l2Capture, DeliversFramesThroughPaddedLinesAndCountsGaps) {
  Rig rig;
  rig.fake.add_node("/dev/video0", spec(V4L2_PIX_FMT_GREY, 16));
  Script s = FakeV4l2::steady(4, 100, kT0, kPeriod);
  Script later = FakeV4l2::steady(3, 107, kT0 + 7 * kPeriod, kPeriod);  // 103..106 lost
  s.insert(s.end(), later.begin(), later.end());
  rig.fake.script("/dev/video0", s);
  ASSERT_TRUE(rig.open(small()).is_ok());
  EXPECT_EQ(rig.cap->num_buffers(), 4u);
  for (std::uint64_t k = 0; k < 7; ++k) {
    std::uint32_t seq = 0;
    TimeNs stamp = 0;
    bool got = false;
    ASSERT_TRUE(rig.next(&seq, &stamp, &got).is_ok()) << k;
    ASSERT_TRUE(got) << k;
    EXPECT_EQ(seq, s[k].sequence);
    EXPECT_EQ(stamp, s[k].stamp_ns);  // CLOCK_MONOTONIC stamps pass as they are
    EXPECT_TRUE(is_pattern(rig.grey, 3, k)) << k;
  }
  EXPECT_EQ(rig.cap->stats().frames, 7u);
  EXPECT_EQ(rig.cap->stats().dropped, 3u);
}

TEST(V4l2Capture, ErrorAndEmptyBuffersAreCountedSkippedAndRequeued) {
  Rig rig;
  rig.fake.add_node("/dev/video0", spec());
  Script s = FakeV4l2::steady(12, 0, kT0, kPeriod);
  s[2].error = true;
  s[5].empty = true;
  s[6].empty = true;
  rig.fake.script("/dev/video0", s);
  ASSERT_TRUE(rig.open(small()).is_ok());
  int delivered = 0;
  for (int k = 0; k < 12; ++k) {
    std::uint32_t seq = 0;
    TimeNs stamp = 0;
    bool got = false;
    ASSERT_TRUE(rig.next(&seq, &stamp, &got).is_ok()) << k;
    delivered += got;
    if (got) {
      EXPECT_TRUE(is_pattern(rig.grey, 3, seq));
    }
  }
  // 12 frames through 4 buffers: the bad ones went back to the driver too.
  EXPECT_EQ(delivered, 9);
  EXPECT_EQ(rig.cap->stats().errors, 1u);
  EXPECT_EQ(rig.cap->stats().empty, 2u);
  EXPECT_EQ(rig.cap->stats().dropped, 0u);  // a bad buffer is not a lost frame
}

TEST(V4l2Capture, WrappedSequenceNumbersAreNoGap) {
  Rig rig;
  rig.fake.add_node("/dev/video0", spec());
  Script s = FakeV4l2::steady(4, 0xfffffffeu, kT0, kPeriod);          // ...fe, ff, 0, 1
  Script after = FakeV4l2::steady(1, 3, kT0 + 5 * kPeriod, kPeriod);  // 2 lost
  s.push_back(after[0]);
  rig.fake.script("/dev/video0", s);
  ASSERT_TRUE(rig.open(small()).is_ok());
  for (int k = 0; k < 5; ++k) {
    std::uint32_t seq = 0;
    TimeNs stamp = 0;
    bool got = false;
    ASSERT_TRUE(rig.next(&seq, &stamp, &got).is_ok());
    ASSERT_TRUE(got);
    if (k == 3) {
      EXPECT_EQ(rig.cap->stats().dropped, 0u);
    }
  }
  EXPECT_EQ(rig.cap->stats().dropped, 1u);
}

TEST(V4l2Capture, TimestampsGoingBackAreDroppedAndCounted) {
  Rig rig;
  rig.fake.add_node("/dev/video0", spec());
  Script s = FakeV4l2::steady(5, 0, kT0, kPeriod);
  s[2].stamp_ns = s[1].stamp_ns;         // repeated
  s[3].stamp_ns = s[0].stamp_ns - 1000;  // back in time
  rig.fake.script("/dev/video0", s);
  ASSERT_TRUE(rig.open(small()).is_ok());
  std::vector<TimeNs> stamps;
  for (int k = 0; k < 5; ++k) {
    std::uint32_t seq = 0;
    TimeNs stamp = 0;
    bool got = false;
    ASSERT_TRUE(rig.next(&seq, &stamp, &got).is_ok());
    if (got) stamps.push_back(stamp);
  }
  EXPECT_EQ(stamps, (std::vector<TimeNs>{s[0].stamp_ns, s[1].stamp_ns, s[4].stamp_ns}));
  EXPECT_EQ(rig.cap->stats().nonmonotonic, 2u);
}

TEST(V4l2Capture, DriverWithoutMonotonicStampsIsStampedOnTheEngineClock) {
  Rig rig;
  FakeV4l2::NodeSpec sp = spec();
  sp.monotonic_timestamps = false;
  rig.fake.add_node("/dev/video0", sp);
  rig.fake.script("/dev/video0", FakeV4l2::steady(1, 0, kT0, kPeriod));
  ASSERT_TRUE(rig.open(small()).is_ok());
  std::uint32_t seq = 0;
  TimeNs stamp = 0;
  bool got = false;
  ASSERT_TRUE(rig.next(&seq, &stamp, &got).is_ok());
  ASSERT_TRUE(got);
  EXPECT_EQ(stamp, 7);  // the now_ns Rig::next passes
}

TEST(V4l2Capture, Y16AndYuyvGiveTheirLuma) {
  for (const std::uint32_t fourcc : {V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_YUYV}) {
    Rig rig;
    rig.fake.add_node("/dev/video0", spec(fourcc, 6));
    rig.fake.script("/dev/video0", FakeV4l2::steady(2, 0, kT0, kPeriod));
    ASSERT_TRUE(rig.open(small(fourcc)).is_ok());
    for (std::uint64_t k = 0; k < 2; ++k) {
      std::uint32_t seq = 0;
      TimeNs stamp = 0;
      bool got = false;
      ASSERT_TRUE(rig.next(&seq, &stamp, &got).is_ok());
      ASSERT_TRUE(got);
      EXPECT_TRUE(is_pattern(rig.grey, 3, k)) << v4l2_fourcc_name(fourcc) << " " << k;
    }
  }
}

TEST(V4l2Capture, UnplugEndsTheStreamNamingTheDevice) {
  Rig rig;
  rig.fake.add_node("/dev/video0", spec());
  Script s = FakeV4l2::steady(6, 0, kT0, kPeriod);
  s.push_back(FakeV4l2::ScriptFrame{0, 0, false, false, true});
  rig.fake.script("/dev/video0", s);
  V4l2CaptureConfig c = small();
  c.buffers = 2;
  ASSERT_TRUE(rig.open(c).is_ok());
  int frames = 0;
  Status st;
  for (int k = 0; k < 10 && st.is_ok(); ++k) {
    std::uint32_t seq = 0;
    TimeNs stamp = 0;
    bool got = false;
    st = rig.next(&seq, &stamp, &got);
    frames += got;
  }
  // Two buffers: each re-queue captures the next frame, and the unplug follows the sixth
  // frame's capture at once. The fifth and sixth are then in done buffers, lost: a device
  // that is gone answers ENODEV even for those.
  EXPECT_EQ(st.code(), StatusCode::kEndOfStream);
  EXPECT_NE(std::string(st.message()).find("/dev/video0"), std::string::npos) << st.message();
  EXPECT_NE(std::string(st.message()).find("disconnected"), std::string::npos) << st.message();
  EXPECT_TRUE(rig.cap->disconnected());
  EXPECT_EQ(frames, 4);
  rig.cap.reset();  // close after an unplug: no ioctl needed, the fd is released
  EXPECT_EQ(rig.fake.open_count("/dev/video0"), 0);
}

TEST(V4l2Capture, ASizeTheDeviceCannotGiveIsAClearError) {
  Rig rig;
  FakeV4l2::NodeSpec sp = spec();
  sp.sizes = {{640, 480}};
  rig.fake.add_node("/dev/video0", sp);
  const Status s = rig.open(small());
  ASSERT_FALSE(s.is_ok());
  const std::string m = s.message();
  EXPECT_NE(m.find("/dev/video0"), std::string::npos) << m;
  EXPECT_NE(m.find("64x48"), std::string::npos) << m;
  EXPECT_NE(m.find("640x480"), std::string::npos) << m;
  EXPECT_EQ(rig.fake.open_count("/dev/video0"), 0);  // nothing left open
  const Status missing = V4l2Capture::open(
      rig.fake,
      [] {
        V4l2CaptureConfig c = small();
        c.device = "/dev/video7";
        return c;
      }(),
      &rig.cap);
  EXPECT_EQ(missing.code(), StatusCode::kNotFound);
  EXPECT_NE(std::string(missing.message()).find("/dev/video7"), std::string::npos);
}

TEST(V4l2Capture, ExposureAndGainReachTheDriver) {
  Rig rig;
  rig.fake.add_node("/dev/video0", spec());
  V4l2CaptureConfig c = small();
  c.exposure_us = 5000;
  c.gain = 12;
  ASSERT_TRUE(rig.open(c).is_ok());
  EXPECT_EQ(rig.fake.control("/dev/video0", V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  EXPECT_EQ(rig.fake.control("/dev/video0", V4L2_CID_EXPOSURE_ABSOLUTE), 50);  // 100 us units
  EXPECT_EQ(rig.fake.control("/dev/video0", V4L2_CID_GAIN), 12);
}

TEST(V4l2Capture, BuffersAreExportedAsDmabufWhereTheDriverCan) {
  for (const bool can : {true, false}) {
    Rig rig;
    FakeV4l2::NodeSpec sp = spec();
    sp.dmabuf_export = can;
    rig.fake.add_node("/dev/video0", sp);
    rig.fake.script("/dev/video0", FakeV4l2::steady(1, 0, kT0, kPeriod));
    ASSERT_TRUE(rig.open(small()).is_ok());
    EXPECT_EQ(rig.cap->dmabuf_exported(), can);
    for (std::size_t i = 0; i < rig.cap->num_buffers(); ++i) {
      const int fd = rig.cap->dmabuf_fd(i);
      EXPECT_EQ(fd >= 0, can) << i;
      if (fd < 0) continue;
      // The exported fd is the buffer: the frame the camera wrote into buffer 0 shows there.
      if (i == 0) {
        void* p = ::mmap(nullptr, 64 * 48, PROT_READ, MAP_SHARED, fd, 0);
        ASSERT_NE(p, MAP_FAILED);
        EXPECT_EQ(static_cast<const std::uint8_t*>(p)[5], FakeV4l2::pattern_pixel(3, 0, 5, 0));
        ::munmap(p, 64 * 48);
      }
    }
    std::uint32_t seq = 0;
    TimeNs stamp = 0;
    bool got = false;
    ASSERT_TRUE(rig.next(&seq, &stamp, &got).is_ok());
    EXPECT_TRUE(got);
  }
}

// --- StereoPairer -----------------------------------------------------------------------------

struct PairLog {
  std::vector<std::pair<int, int>> pairs;
  std::vector<int> dropped;
};
void offer(StereoPairer& p, int side, int slot, TimeNs t, PairLog* log) {
  StereoPairer::Pair pair;
  bool paired = false;
  std::array<int, StereoPairer::kDepth + 1> d;
  int nd = 0;
  p.offer(side, slot, t, &pair, &paired, &d, &nd);
  for (int k = 0; k < nd; ++k) log->dropped.push_back(d[static_cast<std::size_t>(k)]);
  if (paired) log->pairs.emplace_back(pair.left, pair.right);
}

TEST(StereoPairer, PairsWithinHalfAPeriodAndDropsFramesWithoutPartner) {
  const TimeNs period = 10'000'000;
  StereoPairer p(period / 2);
  PairLog log;
  offer(p, 0, 0, 100'000'000, &log);
  offer(p, 1, 100, 100'000'000 + 3'000'000, &log);  // 3 ms late: pairs
  offer(p, 0, 1, 110'000'000, &log);                // its right frame is lost
  offer(p, 0, 2, 120'000'000, &log);
  offer(p, 1, 102, 120'000'000 - 4'000'000, &log);  // pairs with left 2; left 1 dropped
  offer(p, 1, 103, 130'000'000 + 6'000'000, &log);  // 6 ms off: beyond the tolerance
  offer(p, 0, 3, 130'000'000, &log);                // too early for right 103: dropped
  offer(p, 0, 4, 140'000'000, &log);                // right 103 (136 ms) pairs with it
  EXPECT_EQ(log.pairs, (std::vector<std::pair<int, int>>{{0, 100}, {2, 102}, {4, 103}}));
  EXPECT_EQ(log.dropped, (std::vector<int>{1, 3}));
  EXPECT_EQ(p.unmatched(), 2u);
  EXPECT_EQ(p.pairs(), 3u);
}

TEST(StereoPairer, ASideThatRunsAheadWaitsUpToItsDepth) {
  StereoPairer p(5'000'000);
  PairLog log;
  // The left camera's frames arrive before the right's first (a slower USB path).
  for (int k = 0; k < StereoPairer::kDepth; ++k) offer(p, 0, k, k * 10'000'000, &log);
  EXPECT_EQ(p.waiting(0), StereoPairer::kDepth);
  for (int k = 0; k < StereoPairer::kDepth; ++k) offer(p, 1, 100 + k, k * 10'000'000 + 1, &log);
  EXPECT_EQ(log.pairs.size(), static_cast<std::size_t>(StereoPairer::kDepth));
  EXPECT_TRUE(log.dropped.empty());
  // One more than the depth: the oldest waiting frame gives way.
  for (int k = 0; k <= StereoPairer::kDepth; ++k) offer(p, 0, 10 + k, 1'000'000'000 + k, &log);
  EXPECT_EQ(log.dropped, (std::vector<int>{10}));
}

}  // namespace
}  // namespace alight::drivers
#endif  // ALIGHT_WITH_V4L2

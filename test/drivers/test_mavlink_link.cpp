// The autopilot link: URLs, UDP over loopback (listen and connect ends, the peer learnt from
// its first datagram), a serial port (a pty), heartbeats, TIMESYNC, clients, sharing and the
// detection of a lost link.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "alight/drivers/mavlink_link.hpp"
#include "alight/engine/clock.hpp"
#include "mavlink_test_util.hpp"

namespace mav = alight::drivers::mavlink;
using alight::TimeNs;
using alight::engine::monotonic_now_ns;
using mav::testing::autopilot_config;
using mav::testing::free_udp_port;
using mav::testing::wait_until;

namespace {

TEST(MavlinkLinkUrl, ParsesTheUsualSetUpsAndNamesWhatIsWrong) {
  mav::LinkAddress a;
  ASSERT_TRUE(mav::parse_link_url("udpin://0.0.0.0:14540", 0, &a).is_ok());
  EXPECT_EQ(a.kind, mav::LinkAddress::Kind::kUdpIn);
  EXPECT_EQ(a.host, "0.0.0.0");
  EXPECT_EQ(a.port, 14540);
  ASSERT_TRUE(mav::parse_link_url("udp://:14550", 0, &a).is_ok());
  EXPECT_EQ(a.kind, mav::LinkAddress::Kind::kUdpIn);
  EXPECT_EQ(a.port, 14550);
  ASSERT_TRUE(mav::parse_link_url("udpout://127.0.0.1:14580", 0, &a).is_ok());
  EXPECT_EQ(a.kind, mav::LinkAddress::Kind::kUdpOut);
  ASSERT_TRUE(mav::parse_link_url("serial:///dev/ttyTHS1:921600", 57600, &a).is_ok());
  EXPECT_EQ(a.kind, mav::LinkAddress::Kind::kSerial);
  EXPECT_EQ(a.device, "/dev/ttyTHS1");
  EXPECT_EQ(a.baud, 921600);
  ASSERT_TRUE(mav::parse_link_url("serial:///dev/ttyACM0", 57600, &a).is_ok());
  EXPECT_EQ(a.baud, 57600);

  for (const char* bad :
       {"tcp://1.2.3.4:5760", "udpin://0.0.0.0", "udpin://h:99999", "udpout://:14550",
        "serial://ttyS0", "serial:///dev/ttyS0:12345", "serial:///dev/ttyS0:fast"}) {
    SCOPED_TRACE(bad);
    const alight::Status s = mav::parse_link_url(bad, 57600, &a);
    EXPECT_FALSE(s.is_ok());
    EXPECT_NE(std::string(s.message()).find(bad), std::string::npos) << s.message();
  }
}

// Counts what it gets and sends a STATUSTEXT on each tick.
class CountingClient final : public mav::LinkClient {
 public:
  explicit CountingClient(double hz) : hz_(hz) {}
  void on_frame(const mav::Frame& f, TimeNs, mav::LinkSender&) override {
    if (f.msgid == mav::StatusText::kId) statustext.fetch_add(1);
    if (f.msgid == mav::Heartbeat::kId) heartbeats.fetch_add(1);
  }
  void on_tick(TimeNs, mav::LinkSender& out) override {
    mav::StatusText t;
    t.severity = 6;
    t.text[0] = 'x';
    if (out.send(t)) ticks.fetch_add(1);
  }
  double tick_hz() const override { return hz_; }
  std::atomic<int> statustext{0}, heartbeats{0}, ticks{0};

 private:
  double hz_;
};

TEST(MavlinkLinkUdp, CompanionAndAutopilotTalkOverLoopback) {
  const int port = free_udp_port();
  mav::Link::Config cc;  // the companion: listens, learns the peer from its first datagram
  cc.url = "udpin://127.0.0.1:" + std::to_string(port);
  cc.heartbeat_hz = 10;
  cc.timesync_hz = 20;
  cc.quiet = true;
  std::shared_ptr<mav::Link> companion, autopilot;
  ASSERT_TRUE(mav::Link::open(cc, &companion).is_ok());
  EXPECT_FALSE(companion->connected());
  ASSERT_TRUE(mav::Link::open(autopilot_config(port), &autopilot).is_ok());

  CountingClient on_companion(0), on_autopilot(50);
  companion->attach(&on_companion);
  autopilot->attach(&on_autopilot);
  ASSERT_TRUE(wait_until([&] { return companion->up() && companion->timesync_valid(); }, 3.0));
  EXPECT_EQ(companion->peer_sysid(), 1);
  EXPECT_EQ(companion->peer_compid(), 1);
  // The autopilot hears the companion's heartbeats but takes no companion for an autopilot.
  ASSERT_TRUE(wait_until([&] { return on_autopilot.heartbeats.load() >= 2; }, 3.0));
  EXPECT_FALSE(autopilot->connected());
  // One clock on both ends: the offset is the error of the estimate (half the RTT at most).
  EXPECT_LT(std::abs(companion->timesync_offset_ns()), 2'000'000);
  EXPECT_LE(std::abs(companion->timesync_offset_ns()), companion->timesync_rtt_ns() / 2 + 1);
  TimeNs local = 0;
  ASSERT_TRUE(companion->remote_to_local_ns(5'000'000'000, &local));
  EXPECT_NEAR(static_cast<double>(local), 5e9, 2e6);
  ASSERT_TRUE(wait_until([&] { return on_companion.statustext.load() >= 20; }, 3.0));
  companion->detach(&on_companion);
  autopilot->detach(&on_autopilot);
  const int seen = on_companion.statustext.load();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(on_companion.statustext.load(), seen) << "a detached client still got frames";

  const auto c = companion->counters();
  EXPECT_GT(c.frames_in, 20u);
  EXPECT_EQ(c.parser.bad_crc + c.parser.truncated + c.parser.garbage_bytes, 0u);
  EXPECT_GT(c.timesync_samples, 0u);
  EXPECT_EQ(c.losses, 0u);
}

TEST(MavlinkLinkUdp, OneLinkPerUrlAndTheirConfigurationsMustAgree) {
  const int port = free_udp_port();
  mav::Link::Config c;
  c.url = "udpin://127.0.0.1:" + std::to_string(port);
  c.quiet = true;
  std::shared_ptr<mav::Link> a, b, d;
  ASSERT_TRUE(mav::Link::open(c, &a).is_ok());
  ASSERT_TRUE(mav::Link::open(c, &b).is_ok());
  EXPECT_EQ(a.get(), b.get());
  c.link_timeout_s = 3.0;
  const alight::Status s = mav::Link::open(c, &d);
  EXPECT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("another configuration"), std::string::npos);
  // Another program (here: another URL spelling) on the same port is refused by the OS.
  c.url = "udpin://0.0.0.0:" + std::to_string(port);
  c.link_timeout_s = 1.5;
  EXPECT_FALSE(mav::Link::open(c, &d).is_ok());
}

TEST(MavlinkLinkUdp, ALostLinkIsDetectedAtItsTimeoutAndComesBack) {
  const int port = free_udp_port();
  mav::Link::Config cc;
  cc.url = "udpin://127.0.0.1:" + std::to_string(port);
  cc.link_timeout_s = 0.5;
  cc.quiet = true;
  std::shared_ptr<mav::Link> companion, autopilot;
  ASSERT_TRUE(mav::Link::open(cc, &companion).is_ok());
  mav::Link::Config ac = autopilot_config(port);
  ac.heartbeat_hz = 20;
  ASSERT_TRUE(mav::Link::open(ac, &autopilot).is_ok());
  ASSERT_TRUE(wait_until([&] { return companion->up(); }, 3.0));
  autopilot.reset();  // the autopilot goes silent
  const TimeNs last = companion->last_heartbeat_ns();
  ASSERT_TRUE(wait_until([&] { return companion->lost(); }, 3.0));
  const TimeNs detected = monotonic_now_ns();
  const double after_s = (detected - last) / 1e9;
  EXPECT_GE(after_s, 0.5);
  EXPECT_LT(after_s, 0.5 + 0.1) << "the loss must be seen at the timeout, not later";
  EXPECT_EQ(companion->counters().losses, 1u);
  // The autopilot returns (a new socket: the companion learns the new peer address).
  ASSERT_TRUE(mav::Link::open(ac, &autopilot).is_ok());
  ASSERT_TRUE(wait_until([&] { return companion->up(); }, 3.0));
  EXPECT_EQ(companion->counters().losses, 1u);
}

TEST(MavlinkLinkSerial, FramesBothWaysThroughAPty) {
  const int master = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
  ASSERT_GE(master, 0);
  ASSERT_EQ(::grantpt(master), 0);
  ASSERT_EQ(::unlockpt(master), 0);
  const std::string slave = ::ptsname(master);
  mav::Link::Config c;
  c.url = "serial://" + slave + ":115200";
  c.heartbeat_hz = 20;
  c.timesync_hz = 0;
  c.quiet = true;
  std::shared_ptr<mav::Link> link;
  const alight::Status s = mav::Link::open(c, &link);
  ASSERT_TRUE(s.is_ok()) << s.message();
  CountingClient client(0);
  link->attach(&client);

  // The autopilot's end: heartbeats in, the companion's heartbeats out, byte by byte.
  mav::Heartbeat hb;
  hb.type = mav::kMavTypeQuadrotor;
  hb.autopilot = mav::kMavAutopilotPx4;
  std::uint8_t frame[mav::kMaxFrame];
  mav::Parser from_link;
  int companion_heartbeats = 0;
  const TimeNs until = monotonic_now_ns() + 3 * alight::kNsPerSec;
  std::uint8_t seq = 0;
  while (monotonic_now_ns() < until && (companion_heartbeats < 5 || !link->up())) {
    mav::Header h;
    h.seq = seq++;
    const std::size_t n = mav::encode(hb, h, frame, sizeof frame);
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(::write(master, frame + i, 1), 1);
    std::uint8_t buf[512];
    const ssize_t k = ::read(master, buf, sizeof buf);
    if (k > 0)
      from_link.parse(buf, static_cast<std::size_t>(k), [&](const mav::Frame& f) {
        companion_heartbeats += f.msgid == mav::Heartbeat::kId;
      });
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(link->up());
  EXPECT_GE(companion_heartbeats, 5);
  EXPECT_GT(client.heartbeats.load(), 0);
  EXPECT_EQ(from_link.counters().bad_crc, 0u);
  link->detach(&client);
  link.reset();
  ::close(master);
}

TEST(MavlinkLinkSerial, ABadPortOrRateIsAClearError) {
  mav::Link::Config c;
  c.url = "serial:///dev/alight-no-such-port:57600";
  std::shared_ptr<mav::Link> link;
  const alight::Status s = mav::Link::open(c, &link);
  EXPECT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("/dev/alight-no-such-port"), std::string::npos);
  c.url = "serial:///dev/null:57600";  // not a tty
  EXPECT_FALSE(mav::Link::open(c, &link).is_ok());
}

}  // namespace

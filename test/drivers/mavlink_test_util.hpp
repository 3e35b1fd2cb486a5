// Helpers shared by the MAVLink link, stage and peer tests.
#pragma once

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "alight/drivers/mavlink_link.hpp"
#include "alight/engine/clock.hpp"
#include "alight/engine/params.hpp"
#include "alight/engine/stage.hpp"
#include "alight/flight.hpp"
#include "alight/messages.hpp"

namespace alight::drivers::mavlink::testing {

// A UDP port nobody holds right now (the kernel's pick for port 0).
inline int free_udp_port() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

// Polls `done` every millisecond for at most timeout_s.
template <class F>
bool wait_until(F&& done, double timeout_s) {
  const TimeNs until = engine::monotonic_now_ns() + static_cast<TimeNs>(timeout_s * 1e9);
  while (!done()) {
    if (engine::monotonic_now_ns() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

// An autopilot's end of a loopback link to a companion listening on `port`: PX4's ids (1, 1)
// and heartbeat, as PX4 SITL's onboard link.
inline Link::Config autopilot_config(int port) {
  Link::Config c;
  c.url = "udpout://127.0.0.1:" + std::to_string(port);
  c.sysid = 1;
  c.compid = 1;
  c.mav_type = kMavTypeQuadrotor;
  c.autopilot = kMavAutopilotPx4;
  c.heartbeat_hz = 10;
  c.timesync_hz = 0;
  c.quiet = true;
  return c;
}

// --- test stages for graphs around the MAVLink stages -------------------------------------

// `count` frames without images, stamped with the engine's clock (as a live camera's); with
// kStampHeader the message header carries the same stamp.
template <bool kStampHeader>
class EngineClockCamera final : public engine::Stage {
 public:
  struct Config {
    std::int64_t count = 40;
  };
  static void declare(engine::ParamTable<Config>& t) {
    t.add("count", &Config::count, "", "frames");
  }
  Status configure(const Config& c) {
    config_ = c;
    return Status::ok();
  }
  Status process(engine::Context& ctx) override {
    if (next_ >= config_.count) return Status(StatusCode::kEndOfStream, "");
    auto f = frame.acquire();
    if (!f) return Status(StatusCode::kResourceExhausted, "pool");
    f->seq = static_cast<std::uint64_t>(next_++);
    f->stamp_ns = ctx.now_ns();
    if (kStampHeader) ctx.set_stamp_ns(f->stamp_ns);
    frame.publish(std::move(f));
    return Status::ok();
  }
  engine::Output<alight::Frame> frame{this, "frame"};

 private:
  Config config_;
  std::int64_t next_ = 0;
};

// Keeps every posed frame with the status beside it, and when it arrived.
class PoseSink final : public engine::Stage {
 public:
  struct Seen {
    TimeNs stamp_ns = 0, at_mono_ns = 0;
    Transform T_W_B;
    alight::VehicleStatus status;
  };
  struct Config {};
  static void declare(engine::ParamTable<Config>&) {}
  Status configure(const Config&) {
    seen.reserve(2000);
    return Status::ok();
  }
  Status process(engine::Context&) override {
    seen.push_back(
        {frame.get().stamp_ns, engine::monotonic_now_ns(), frame.get().pose.T_W_B, status.get()});
    return Status::ok();
  }
  engine::Input<alight::Frame> frame{this, "frame"};
  engine::Input<alight::VehicleStatus> status{this, "status"};
  std::vector<Seen> seen;
};

}  // namespace alight::drivers::mavlink::testing

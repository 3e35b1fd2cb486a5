// Helpers shared by the MAVLink link, stage and peer tests.
#pragma once

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

#include "alight/drivers/mavlink_link.hpp"
#include "alight/engine/clock.hpp"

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

}  // namespace alight::drivers::mavlink::testing

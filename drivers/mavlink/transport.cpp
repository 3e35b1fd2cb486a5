// The link's byte transports: UDP (listening or connecting) and a serial port (termios).
#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "alight/drivers/mavlink_link.hpp"

namespace alight::drivers::mavlink {

namespace {

bool parse_port(const std::string& s, int* port) {
  if (s.empty() || s.size() > 5) return false;
  for (char ch : s)
    if (ch < '0' || ch > '9') return false;
  *port = std::atoi(s.c_str());
  return *port > 0 && *port < 65536;
}

// The termios constant of a standard rate; 0 when the rate is not one.
speed_t baud_constant(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    case 500000:
      return B500000;
    case 921600:
      return B921600;
    case 1000000:
      return B1000000;
    case 1500000:
      return B1500000;
    case 2000000:
      return B2000000;
    case 3000000:
      return B3000000;
    default:
      return 0;
  }
}

Status resolve(const std::string& host, int port, sockaddr_in* out) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  const std::string service = std::to_string(port);
  const int rc =
      getaddrinfo(host.empty() ? "0.0.0.0" : host.c_str(), service.c_str(), &hints, &res);
  if (rc != 0 || res == nullptr)
    return Status::make(StatusCode::kInvalidArgument, "cannot resolve '%s': %s", host.c_str(),
                        gai_strerror(rc));
  std::memcpy(out, res->ai_addr, sizeof(sockaddr_in));
  freeaddrinfo(res);
  return Status::ok();
}

std::string address_text(const sockaddr_in& a) {
  char ip[INET_ADDRSTRLEN] = "?";
  inet_ntop(AF_INET, &a.sin_addr, ip, sizeof ip);
  return std::string(ip) + ":" + std::to_string(ntohs(a.sin_port));
}

bool same_address(const sockaddr_in& a, const sockaddr_in& b) {
  return a.sin_addr.s_addr == b.sin_addr.s_addr && a.sin_port == b.sin_port;
}

class UdpTransport final : public Transport {
 public:
  UdpTransport(int fd, bool listening, const sockaddr_in& local, const sockaddr_in& remote)
      : fd_(fd), listening_(listening), local_(local), peer_(remote), has_peer_(!listening) {}
  ~UdpTransport() override { ::close(fd_); }

  int fd() const override { return fd_; }
  long read(std::uint8_t* buf, std::size_t cap) override {
    for (;;) {
      sockaddr_in from{};
      socklen_t len = sizeof from;
      const ssize_t n = ::recvfrom(fd_, buf, cap, 0, reinterpret_cast<sockaddr*>(&from), &len);
      if (n < 0) {
        if (errno == EINTR) continue;
        // ECONNREFUSED: an ICMP port-unreachable for an earlier send (no one listens yet).
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == ECONNREFUSED) return 0;
        return -1;
      }
      if (listening_) {
        if (!has_peer_) {
          peer_ = from;  // the first datagram names the peer
          has_peer_ = true;
        } else if (!same_address(from, peer_)) {
          continue;  // another sender: not our peer (counted by nobody: it is not the link)
        }
      } else if (!same_address(from, peer_)) {
        continue;
      }
      return static_cast<long>(n);
    }
  }
  bool write(const std::uint8_t* p, std::size_t n) override {
    if (!has_peer_) return false;
    const ssize_t k =
        ::sendto(fd_, p, n, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&peer_), sizeof peer_);
    return k == static_cast<ssize_t>(n);
  }
  bool has_peer() const override { return has_peer_; }
  void forget_peer() override {
    if (listening_) has_peer_ = false;
  }
  std::string describe() const override {
    return listening_ ? "udpin " + address_text(local_) +
                            (has_peer_ ? " (peer " + address_text(peer_) + ")" : "")
                      : "udpout " + address_text(peer_);
  }

 private:
  int fd_;
  bool listening_;
  sockaddr_in local_, peer_;
  bool has_peer_;
};

class SerialTransport final : public Transport {
 public:
  SerialTransport(int fd, std::string device, int baud)
      : fd_(fd), device_(std::move(device)), baud_(baud) {}
  ~SerialTransport() override { ::close(fd_); }

  int fd() const override { return fd_; }
  long read(std::uint8_t* buf, std::size_t cap) override {
    for (;;) {
      const ssize_t n = ::read(fd_, buf, cap);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return (errno == EAGAIN || errno == EWOULDBLOCK) ? 0 : -1;
      return static_cast<long>(n);
    }
  }
  // A frame goes into the output ring whole or not at all: a partial frame would corrupt
  // the stream for the frames after it.
  bool write(const std::uint8_t* p, std::size_t n) override {
    if (n > out_.size() - pending_) {
      flush();
      if (n > out_.size() - pending_) return false;
    }
    for (std::size_t i = 0; i < n; ++i) out_[(head_ + pending_ + i) % out_.size()] = p[i];
    pending_ += n;
    flush();
    return true;
  }
  bool wants_write() const override { return pending_ > 0; }
  void flush() override {
    while (pending_ > 0) {
      const std::size_t run = std::min(pending_, out_.size() - head_);
      const ssize_t k = ::write(fd_, out_.data() + head_, run);
      if (k < 0 && errno == EINTR) continue;
      if (k <= 0) return;  // EAGAIN: the port is full; poll() says when it drains
      head_ = (head_ + static_cast<std::size_t>(k)) % out_.size();
      pending_ -= static_cast<std::size_t>(k);
    }
  }
  std::string describe() const override {
    return "serial " + device_ + " at " + std::to_string(baud_) + " baud";
  }

 private:
  int fd_;
  std::string device_;
  int baud_;
  std::array<std::uint8_t, 8192> out_{};  // about 90 ms of a 921600-baud port
  std::size_t head_ = 0, pending_ = 0;
};

Status open_udp(const LinkAddress& a, std::unique_ptr<Transport>* out) {
  sockaddr_in addr{};
  ALIGHT_RETURN_IF_ERROR(resolve(a.host, a.port, &addr));
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0)
    return Status::make(StatusCode::kFailedPrecondition, "socket: %s", std::strerror(errno));
  const bool listening = a.kind == LinkAddress::Kind::kUdpIn;
  sockaddr_in local{};
  local.sin_family = AF_INET;
  // No SO_REUSEADDR: two programs on one UDP port would split its datagrams silently.
  if (listening) local = addr;
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&local), sizeof local) != 0) {
    const int e = errno;
    ::close(fd);
    return Status::make(StatusCode::kFailedPrecondition, "cannot bind %s: %s",
                        address_text(local).c_str(), std::strerror(e));
  }
  socklen_t len = sizeof local;
  (void)::getsockname(fd, reinterpret_cast<sockaddr*>(&local), &len);
  *out = std::make_unique<UdpTransport>(fd, listening, local, addr);
  return Status::ok();
}

Status open_serial(const LinkAddress& a, std::unique_ptr<Transport>* out) {
  const speed_t speed = baud_constant(a.baud);
  if (speed == 0)
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: %d baud is not a standard rate (9600 ... 3000000)", a.device.c_str(),
                        a.baud);
  const int fd = ::open(a.device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0)
    return Status::make(StatusCode::kNotFound, "cannot open %s: %s", a.device.c_str(),
                        std::strerror(errno));
  termios t{};
  if (::tcgetattr(fd, &t) != 0) {
    const int e = errno;
    ::close(fd);
    return Status::make(StatusCode::kFailedPrecondition, "%s is not a serial port: %s",
                        a.device.c_str(), std::strerror(e));
  }
  ::cfmakeraw(&t);  // 8 data bits, no parity, no echo, no line editing
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~(CSTOPB | CRTSCTS);
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  if (::cfsetispeed(&t, speed) != 0 || ::cfsetospeed(&t, speed) != 0 ||
      ::tcsetattr(fd, TCSANOW, &t) != 0) {
    const int e = errno;
    ::close(fd);
    return Status::make(StatusCode::kFailedPrecondition, "%s: cannot set %d baud: %s",
                        a.device.c_str(), a.baud, std::strerror(e));
  }
  (void)::tcflush(fd, TCIOFLUSH);  // whatever the port held before us
  *out = std::make_unique<SerialTransport>(fd, a.device, a.baud);
  return Status::ok();
}

}  // namespace

Status parse_link_url(const std::string& url, int default_baud, LinkAddress* out) {
  LinkAddress a;
  auto host_port = [&](const std::string& rest) {
    const auto colon = rest.rfind(':');
    if (colon == std::string::npos || !parse_port(rest.substr(colon + 1), &a.port))
      return Status::make(StatusCode::kInvalidArgument,
                          "link url '%s': expected HOST:PORT after the scheme (port 1-65535)",
                          url.c_str());
    a.host = rest.substr(0, colon);
    return Status::ok();
  };
  if (url.rfind("udpin://", 0) == 0 || url.rfind("udp://", 0) == 0) {
    a.kind = LinkAddress::Kind::kUdpIn;
    ALIGHT_RETURN_IF_ERROR(host_port(url.substr(url.find("://") + 3)));
  } else if (url.rfind("udpout://", 0) == 0) {
    a.kind = LinkAddress::Kind::kUdpOut;
    ALIGHT_RETURN_IF_ERROR(host_port(url.substr(9)));
    if (a.host.empty() || a.host == "0.0.0.0")
      return Status::make(StatusCode::kInvalidArgument,
                          "link url '%s': udpout needs the peer's address", url.c_str());
  } else if (url.rfind("serial://", 0) == 0) {
    a.kind = LinkAddress::Kind::kSerial;
    std::string rest = url.substr(9);
    a.baud = default_baud;
    const auto colon = rest.rfind(':');
    if (colon != std::string::npos) {
      const std::string b = rest.substr(colon + 1);
      char* end = nullptr;
      const long v = std::strtol(b.c_str(), &end, 10);
      if (b.empty() || *end != '\0' || v <= 0 || v > 100000000)
        return Status::make(StatusCode::kInvalidArgument, "link url '%s': bad baud rate '%s'",
                            url.c_str(), b.c_str());
      a.baud = static_cast<int>(v);
      rest = rest.substr(0, colon);
    }
    if (rest.empty() || rest[0] != '/')
      return Status::make(StatusCode::kInvalidArgument,
                          "link url '%s': expected serial:///dev/NAME[:BAUD]", url.c_str());
    a.device = rest;
    if (baud_constant(a.baud) == 0)
      return Status::make(StatusCode::kInvalidArgument,
                          "link url '%s': %d baud is not a standard rate", url.c_str(), a.baud);
  } else {
    return Status::make(StatusCode::kInvalidArgument,
                        "link url '%s': expected udpin://HOST:PORT, udpout://HOST:PORT or "
                        "serial:///dev/NAME[:BAUD]",
                        url.c_str());
  }
  *out = a;
  return Status::ok();
}

Status Transport::open(const LinkAddress& a, std::unique_ptr<Transport>* out) {
  return a.kind == LinkAddress::Kind::kSerial ? open_serial(a, out) : open_udp(a, out);
}

}  // namespace alight::drivers::mavlink

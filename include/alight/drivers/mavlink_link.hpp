// The autopilot link: a MAVLink v2 byte transport (UDP or serial) driven by its own thread.
//
// Datasheet
//   urls       udpin://HOST:PORT     bind HOST:PORT and talk to whoever sent the first
//                                    datagram (re-learnt after link_timeout_s of silence).
//                                    PX4 SITL: udpin://0.0.0.0:14540 (its onboard link);
//                                    a GCS-style link: udpin://0.0.0.0:14550
//              udpout://HOST:PORT    send to HOST:PORT from an ephemeral port and take
//                                    datagrams from it only (PX4 SITL's own end:
//                                    udpout://127.0.0.1:14580; mavlink-router's endpoints)
//              serial:///dev/ttyX[:BAUD]   termios raw 8N1, no flow control; BAUD (or the
//                                    stage's `baud` parameter) one of the standard rates
//   sharing    one Link per URL in the process (Link::open): the stages that name the same
//              URL share its socket or port (a serial port opens once, a UDP port binds once),
//              its parser and its thread
//   thread     poll() on the transport and an eventfd; wakes at the next periodic job (its
//              HEARTBEAT, its TIMESYNC, each client's tick) or when a frame arrives. All I/O,
//              all encoding and all decoding happen here; nothing blocks (non-blocking fds; a
//              frame the transport cannot take now is dropped and counted)
//   clients    a stage attaches a LinkClient (its driver half): on_frame() for every frame
//              received and on_tick() at its own rate, both on the link thread, with a
//              LinkSender to reply. The client hands data to its stage's process() through
//              lock-free SPSC queues and atomics, never a lock; process() never does I/O
//   heartbeat  HEARTBEAT at heartbeat_hz as `self` (a companion computer by default:
//              MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, compid 191)
//   peer       the autopilot: the first system whose HEARTBEAT names a real autopilot (not
//              MAV_AUTOPILOT_INVALID) and is no GCS or companion. Its sysid/compid are the
//              commands' target
//   link loss  no HEARTBEAT from the peer for link_timeout_s: lost() turns true at that
//              deadline (the thread wakes for it), it is said once on stderr and counted
//              (losses); a later HEARTBEAT restores the link (said too)
//   timesync   TIMESYNC requests (tc1 = 0) are answered with our CLOCK_MONOTONIC in ns. Ours
//              go out at timesync_hz; each answer gives offset = tc1 - (ts1 + now) / 2 and
//              RTT = now - ts1; the estimate is the sample of least RTT among the last 8 (a
//              late answer only widens the RTT). remote_to_local_ns() maps the peer's clock
//              (ODOMETRY's time_usec, in ns) onto the engine's realtime clock
//   memory     everything is allocated in open(); the thread allocates nothing after that
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "alight/drivers/mavlink.hpp"
#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::drivers::mavlink {

// MAVLink enum values the link and its stages use (common.xml / minimal.xml).
inline constexpr std::uint8_t kMavTypeQuadrotor = 2;
inline constexpr std::uint8_t kMavTypeGcs = 6;
inline constexpr std::uint8_t kMavTypeOnboardController = 18;
inline constexpr std::uint8_t kMavAutopilotPx4 = 12;
inline constexpr std::uint8_t kMavAutopilotInvalid = 8;
inline constexpr std::uint8_t kMavStateActive = 4;
inline constexpr std::uint8_t kMavModeFlagSafetyArmed = 128;
inline constexpr std::uint8_t kMavCompIdOnboardComputer = 191;

struct LinkAddress {
  enum class Kind { kUdpIn, kUdpOut, kSerial };
  Kind kind = Kind::kUdpIn;
  std::string host;    // udp
  int port = 0;        // udp
  std::string device;  // serial
  int baud = 0;        // serial
};
// `default_baud` applies to a serial URL without one. Errors name the URL and what is wrong.
Status parse_link_url(const std::string& url, int default_baud, LinkAddress* out);

// A non-blocking byte transport. Owned and used by one thread.
class Transport {
 public:
  virtual ~Transport() = default;
  static Status open(const LinkAddress& a, std::unique_ptr<Transport>* out);

  virtual int fd() const = 0;
  // Reads what has arrived into buf (at most cap): > 0 bytes, 0 nothing now, < 0 an error.
  // A datagram transport returns one datagram per call.
  virtual long read(std::uint8_t* buf, std::size_t cap) = 0;
  // Queues one whole frame; false (nothing sent) when it cannot now: no peer yet (udpin),
  // or the serial output buffer is full.
  virtual bool write(const std::uint8_t* p, std::size_t n) = 0;
  // Serial: bytes queued that the port has not taken yet; write them as it can.
  virtual bool wants_write() const { return false; }
  virtual void flush() {}
  // udpin: whether a peer is known, and forgetting it (a new one is learnt from the next
  // datagram).
  virtual bool has_peer() const { return true; }
  virtual void forget_peer() {}
  virtual std::string describe() const = 0;
};

// Sends frames from the link thread, each with the link's next sequence number.
class LinkSender {
 public:
  virtual ~LinkSender() = default;
  template <class M>
  bool send(const M& m) {
    std::uint8_t buf[kMaxFrame];
    Header h = self_header();
    const std::size_t n = encode(m, h, buf, sizeof buf);
    return n > 0 && send_frame(buf, n);
  }

 protected:
  virtual Header self_header() = 0;  // sysid, compid and the next seq
  virtual bool send_frame(const std::uint8_t* p, std::size_t n) = 0;
};

// A stage's driver half: runs on the link thread. It must not block or allocate.
class LinkClient {
 public:
  virtual ~LinkClient() = default;
  // Every good frame of ours (CRC checked) the link receives, stamped with the monotonic
  // time it was read.
  virtual void on_frame(const Frame& f, TimeNs rx_ns, LinkSender& out) = 0;
  // Called at tick_hz() (0: never), from the first tick after attach().
  virtual void on_tick(TimeNs now_ns, LinkSender& out) = 0;
  virtual double tick_hz() const = 0;
};

class Link {
 public:
  struct Config {
    std::string url = "udpin://0.0.0.0:14540";
    int baud = 921600;  // serial URLs without a baud rate
    std::uint8_t sysid = 1, compid = kMavCompIdOnboardComputer;
    std::uint8_t mav_type = kMavTypeOnboardController, autopilot = kMavAutopilotInvalid;
    double heartbeat_hz = 1.0;
    double timesync_hz = 1.0;  // 0: never ask (requests from the peer are still answered)
    double link_timeout_s = 1.5;
    bool quiet = false;  // no link-loss lines on stderr
  };
  struct Counters {
    std::uint64_t bytes_in = 0, datagrams_in = 0, frames_in = 0, frames_out = 0;
    std::uint64_t send_dropped = 0;  // frames the transport could not take
    std::uint64_t read_errors = 0;
    std::uint64_t heartbeats_in = 0, losses = 0;
    std::uint64_t timesync_samples = 0;
    Parser::Counters parser;
  };

  // The link for c.url, shared with every other holder of that URL (which must agree on
  // the rest of the configuration); opened and its thread started on first use.
  static Status open(const Config& c, std::shared_ptr<Link>* out);
  ~Link();
  Link(const Link&) = delete;
  Link& operator=(const Link&) = delete;

  // From start()/stop() (not process()): a client's callbacks run from attach() until
  // detach() returns.
  void attach(LinkClient* client);
  void detach(LinkClient* client);

  // Any thread.
  const Config& config() const { return config_; }
  const std::string& describe() const { return described_; }
  bool connected() const { return last_heartbeat_ns_.load(std::memory_order_acquire) > 0; }
  bool lost() const { return lost_.load(std::memory_order_acquire); }
  bool up() const { return connected() && !lost(); }  // a heartbeat within link_timeout_s
  TimeNs last_heartbeat_ns() const { return last_heartbeat_ns_.load(std::memory_order_acquire); }
  std::uint8_t peer_sysid() const { return peer_sysid_.load(std::memory_order_relaxed); }
  std::uint8_t peer_compid() const { return peer_compid_.load(std::memory_order_relaxed); }
  // The peer's HEARTBEAT base_mode (armed flag) and its last time.
  std::uint8_t peer_base_mode() const { return peer_base_mode_.load(std::memory_order_relaxed); }
  bool timesync_valid() const { return timesync_valid_.load(std::memory_order_acquire); }
  // The estimate: false when no answer came yet.
  bool timesync(TimeNs* offset_ns, TimeNs* rtt_ns) const {
    *offset_ns = timesync_offset_ns();
    *rtt_ns = timesync_rtt_ns();
    return timesync_valid();
  }
  TimeNs timesync_offset_ns() const { return offset_ns_.load(std::memory_order_acquire); }
  TimeNs timesync_rtt_ns() const { return rtt_ns_.load(std::memory_order_relaxed); }
  // The peer's clock onto ours: remote - offset (false, and *local untouched, before the
  // first TIMESYNC answer).
  bool remote_to_local_ns(TimeNs remote_ns, TimeNs* local) const;
  Counters counters() const;  // a snapshot, refreshed by the thread every wake-up

 private:
  class Sender;
  explicit Link(const Config& c);
  Status start(const LinkAddress& a);
  void run();
  void handle(const Frame& f, TimeNs now);
  void wake();
  bool send_frame(const std::uint8_t* p, std::size_t n);
  void publish_counters();

  Config config_;
  std::string described_;
  std::unique_ptr<Transport> transport_;
  int wake_fd_ = -1;
  std::thread thread_;
  std::atomic<bool> stop_{false};

  // The link thread's own state.
  Parser parser_;
  std::uint8_t seq_ = 0;
  Counters c_;
  TimeNs next_heartbeat_ns_ = 0, next_timesync_ns_ = 0;
  struct TimesyncSample {
    TimeNs offset = 0, rtt = 0;
  };
  std::array<TimesyncSample, 8> samples_{};
  std::size_t n_samples_ = 0;
  std::array<TimeNs, 8> sent_ts1_{};  // our last requests, to tell our answers apart
  std::size_t n_sent_ = 0;

  // Clients, guarded by clients_mu_ (taken by the link thread around the callbacks and by
  // attach/detach; never by a stage's process()).
  std::mutex clients_mu_;
  struct ClientSlot {
    LinkClient* client = nullptr;
    TimeNs next_tick_ns = 0;
  };
  std::vector<ClientSlot> clients_;

  // Shared with other threads.
  std::atomic<TimeNs> last_heartbeat_ns_{0};
  std::atomic<bool> lost_{false};
  std::atomic<std::uint8_t> peer_sysid_{0}, peer_compid_{0}, peer_base_mode_{0};
  std::atomic<bool> timesync_valid_{false};
  std::atomic<TimeNs> offset_ns_{0}, rtt_ns_{0};
  mutable std::mutex counters_mu_;  // the snapshot only (thread vs counters())
  Counters published_;
};

}  // namespace alight::drivers::mavlink

// The autopilot link's thread: poll, parse, heartbeat, timesync, clients (mavlink_link.hpp).
#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <map>

#include "alight/drivers/mavlink_link.hpp"
#include "alight/engine/clock.hpp"

namespace alight::drivers::mavlink {

namespace {

TimeNs period_ns(double hz) {
  return hz > 0 ? static_cast<TimeNs>(std::llround(1e9 / hz)) : 0;
}

// One Link per URL in the process.
std::mutex g_links_mu;
std::map<std::string, std::weak_ptr<Link>>& links() {
  static std::map<std::string, std::weak_ptr<Link>> m;
  return m;
}

bool same_config(const Link::Config& a, const Link::Config& b) {
  return a.baud == b.baud && a.sysid == b.sysid && a.compid == b.compid &&
         a.mav_type == b.mav_type && a.autopilot == b.autopilot &&
         a.heartbeat_hz == b.heartbeat_hz && a.timesync_hz == b.timesync_hz &&
         a.link_timeout_s == b.link_timeout_s;
}

}  // namespace

class Link::Sender final : public LinkSender {
 public:
  explicit Sender(Link& l) : link_(l) {}

 protected:
  Header self_header() override {
    Header h;
    h.seq = link_.seq_++;
    h.sysid = link_.config_.sysid;
    h.compid = link_.config_.compid;
    return h;
  }
  bool send_frame(const std::uint8_t* p, std::size_t n) override { return link_.send_frame(p, n); }

 private:
  Link& link_;
};

Status Link::open(const Config& c, std::shared_ptr<Link>* out) {
  LinkAddress a;
  ALIGHT_RETURN_IF_ERROR(parse_link_url(c.url, c.baud, &a));
  if (!(c.link_timeout_s > 0))
    return Status::make(StatusCode::kInvalidArgument, "link %s: link_timeout_s must be > 0",
                        c.url.c_str());
  std::lock_guard<std::mutex> lock(g_links_mu);
  if (auto existing = links()[c.url].lock()) {
    if (!same_config(existing->config_, c))
      return Status::make(StatusCode::kInvalidArgument,
                          "link %s: already open with another configuration (its stages must "
                          "agree on baud, ids, rates and link_timeout_s)",
                          c.url.c_str());
    *out = existing;
    return Status::ok();
  }
  std::shared_ptr<Link> link(new Link(c));
  ALIGHT_RETURN_IF_ERROR(link->start(a));
  links()[c.url] = link;
  *out = std::move(link);
  return Status::ok();
}

Link::Link(const Config& c) : config_(c) {}

Status Link::start(const LinkAddress& a) {
  Status s = Transport::open(a, &transport_);
  if (!s.is_ok()) return Status::make(s.code(), "link %s: %s", config_.url.c_str(), s.message());
  described_ = config_.url + " (" + transport_->describe() + ")";
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0)
    return Status::make(StatusCode::kFailedPrecondition, "link %s: eventfd failed",
                        config_.url.c_str());
  clients_.reserve(8);
  thread_ = std::thread([this] { run(); });
  return Status::ok();
}

Link::~Link() {
  stop_.store(true, std::memory_order_release);
  wake();
  if (thread_.joinable()) thread_.join();
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

void Link::wake() {
  if (wake_fd_ < 0) return;
  const std::uint64_t one = 1;
  (void)!::write(wake_fd_, &one, sizeof one);
}

void Link::attach(LinkClient* client) {
  {
    std::lock_guard<std::mutex> lock(clients_mu_);
    clients_.push_back({client, 0});
  }
  wake();
}

void Link::detach(LinkClient* client) {
  // The thread holds the lock for every callback: once we have it, none is running.
  std::lock_guard<std::mutex> lock(clients_mu_);
  clients_.erase(std::remove_if(clients_.begin(), clients_.end(),
                                [client](const ClientSlot& s) { return s.client == client; }),
                 clients_.end());
}

bool Link::remote_to_local_ns(TimeNs remote_ns, TimeNs* local) const {
  if (!timesync_valid()) return false;
  *local = remote_ns - timesync_offset_ns();
  return true;
}

Link::Counters Link::counters() const {
  std::lock_guard<std::mutex> lock(counters_mu_);
  return published_;
}

void Link::publish_counters() {
  c_.parser = parser_.counters();
  std::lock_guard<std::mutex> lock(counters_mu_);
  published_ = c_;
}

bool Link::send_frame(const std::uint8_t* p, std::size_t n) {
  if (!transport_->has_peer()) return false;  // udpin before the first datagram: no one to tell
  if (!transport_->write(p, n)) {
    ++c_.send_dropped;
    return false;
  }
  ++c_.frames_out;
  return true;
}

// Link-level messages: the peer's HEARTBEAT and TIMESYNC.
void Link::handle(const Frame& f, TimeNs now) {
  if (f.msgid == Heartbeat::kId) {
    Heartbeat hb;
    (void)decode(f, &hb);
    const bool autopilot = hb.autopilot != kMavAutopilotInvalid && hb.type != kMavTypeGcs &&
                           hb.type != kMavTypeOnboardController;
    if (!autopilot) return;
    const std::uint8_t sys = peer_sysid_.load(std::memory_order_relaxed);
    if (sys != 0 && (sys != f.header.sysid || peer_compid_.load() != f.header.compid)) return;
    if (sys == 0) {
      peer_sysid_.store(f.header.sysid, std::memory_order_relaxed);
      peer_compid_.store(f.header.compid, std::memory_order_relaxed);
    }
    peer_base_mode_.store(hb.base_mode, std::memory_order_relaxed);
    ++c_.heartbeats_in;
    last_heartbeat_ns_.store(now, std::memory_order_release);
    if (lost_.load(std::memory_order_relaxed)) {
      lost_.store(false, std::memory_order_release);
      if (!config_.quiet)
        std::fprintf(stderr, "alight: mavlink %s: link to the autopilot back (HEARTBEAT again)\n",
                     described_.c_str());
    }
    return;
  }
  if (f.msgid != Timesync::kId) return;
  Timesync ts;
  (void)decode(f, &ts);
  Sender out(*this);
  if (ts.tc1 == 0) {  // a request: our clock in ns
    Timesync reply;
    reply.tc1 = now;
    reply.ts1 = ts.ts1;
    reply.target_system = f.header.sysid;
    reply.target_component = f.header.compid;
    (void)out.send(reply);
    return;
  }
  // An answer to one of ours (ts1 is the stamp we sent)?
  const bool ours = std::find(sent_ts1_.begin(), sent_ts1_.end(), ts.ts1) != sent_ts1_.end();
  if (!ours || ts.ts1 <= 0 || ts.ts1 > now) return;
  const TimeNs rtt = now - ts.ts1;
  const TimeNs offset = ts.tc1 - (ts.ts1 + now) / 2;
  samples_[n_samples_ % samples_.size()] = {offset, rtt};
  ++n_samples_;
  ++c_.timesync_samples;
  const std::size_t n = std::min(n_samples_, samples_.size());
  const TimesyncSample* best = &samples_[0];
  for (std::size_t i = 1; i < n; ++i)
    if (samples_[i].rtt < best->rtt) best = &samples_[i];
  offset_ns_.store(best->offset, std::memory_order_release);
  rtt_ns_.store(best->rtt, std::memory_order_relaxed);
  timesync_valid_.store(true, std::memory_order_release);
}

void Link::run() {
  Sender out(*this);
  std::array<std::uint8_t, 2048> buf{};
  const TimeNs hb_period = period_ns(config_.heartbeat_hz);
  const TimeNs ts_period = period_ns(config_.timesync_hz);
  const TimeNs timeout = static_cast<TimeNs>(config_.link_timeout_s * 1e9);
  TimeNs now = engine::monotonic_now_ns();
  next_heartbeat_ns_ = now;
  next_timesync_ns_ = now;
  while (!stop_.load(std::memory_order_acquire)) {
    // Sleep until the next job: heartbeat, timesync, a client's tick, the loss deadline.
    TimeNs next = now + 100 * kNsPerMs;
    if (hb_period > 0) next = std::min(next, next_heartbeat_ns_);
    if (ts_period > 0) next = std::min(next, next_timesync_ns_);
    {
      std::lock_guard<std::mutex> lock(clients_mu_);
      for (const ClientSlot& s : clients_)
        if (s.client->tick_hz() > 0) next = std::min(next, std::max(s.next_tick_ns, now));
    }
    const TimeNs hb = last_heartbeat_ns_.load(std::memory_order_relaxed);
    if (hb > 0 && !lost_.load(std::memory_order_relaxed)) next = std::min(next, hb + timeout + 1);
    pollfd fds[2] = {{transport_->fd(), static_cast<short>(POLLIN), 0}, {wake_fd_, POLLIN, 0}};
    if (transport_->wants_write()) fds[0].events |= POLLOUT;
    const TimeNs wait_ns = std::max<TimeNs>(0, next - now);
    const int wait_ms = static_cast<int>((wait_ns + kNsPerMs - 1) / kNsPerMs);
    const int rc = ::poll(fds, 2, wait_ms);
    if (rc < 0 && errno != EINTR) {
      ++c_.read_errors;
    }
    if (rc > 0 && (fds[1].revents & POLLIN)) {
      std::uint64_t v;
      (void)!::read(wake_fd_, &v, sizeof v);
    }
    if (rc > 0 && (fds[0].revents & POLLOUT)) transport_->flush();
    if (rc > 0 && (fds[0].revents & (POLLIN | POLLERR))) {
      for (;;) {
        const long n = transport_->read(buf.data(), buf.size());
        if (n <= 0) {
          if (n < 0) ++c_.read_errors;
          break;
        }
        const TimeNs rx = engine::monotonic_now_ns();
        c_.bytes_in += static_cast<std::uint64_t>(n);
        ++c_.datagrams_in;
        std::lock_guard<std::mutex> lock(clients_mu_);
        parser_.parse(buf.data(), static_cast<std::size_t>(n), [&](const Frame& f) {
          if (!f.known) return;
          ++c_.frames_in;
          handle(f, rx);
          for (const ClientSlot& s : clients_) s.client->on_frame(f, rx, out);
        });
      }
    }
    now = engine::monotonic_now_ns();
    if (hb_period > 0 && now >= next_heartbeat_ns_) {
      Heartbeat h;
      h.type = config_.mav_type;
      h.autopilot = config_.autopilot;
      h.system_status = kMavStateActive;
      (void)out.send(h);
      next_heartbeat_ns_ = std::max(next_heartbeat_ns_ + hb_period, now);
    }
    if (ts_period > 0 && now >= next_timesync_ns_ && transport_->has_peer()) {
      Timesync req;
      req.tc1 = 0;
      req.ts1 = now;
      req.target_system = peer_sysid_.load(std::memory_order_relaxed);
      req.target_component = peer_compid_.load(std::memory_order_relaxed);
      sent_ts1_[n_sent_++ % sent_ts1_.size()] = now;
      (void)out.send(req);
      // Faster until the first answers, so that stamps are mapped soon after start.
      next_timesync_ns_ = now + (n_samples_ < 4 ? std::min(ts_period, 100 * kNsPerMs) : ts_period);
    }
    {
      std::lock_guard<std::mutex> lock(clients_mu_);
      for (ClientSlot& s : clients_) {
        const TimeNs p = period_ns(s.client->tick_hz());
        if (p <= 0 || now < s.next_tick_ns) continue;
        s.client->on_tick(now, out);
        // On schedule, not from now: the rate holds on average; a late wake-up catches up
        // once, never in a burst.
        s.next_tick_ns = s.next_tick_ns == 0 ? now + p : std::max(s.next_tick_ns + p, now);
      }
    }
    if (hb > 0 && !lost_.load(std::memory_order_relaxed) &&
        now - last_heartbeat_ns_.load(std::memory_order_relaxed) > timeout) {
      lost_.store(true, std::memory_order_release);
      ++c_.losses;
      if (!config_.quiet)
        std::fprintf(stderr,
                     "alight: mavlink %s: link to the autopilot LOST: no HEARTBEAT for %.1f s; "
                     "commanding stops and the mission holds\n",
                     described_.c_str(), config_.link_timeout_s);
      transport_->forget_peer();  // udpin: the next datagram's sender is the peer
    }
    publish_counters();
  }
}

}  // namespace alight::drivers::mavlink

// alight's MAVLink link against a test autopilot written with npm's node-mavlink
// (test/peer/peer.js), over loopback UDP: every message of the codec both ways (encoded here
// and decoded there, and the reverse, byte for byte), the link's heartbeats and TIMESYNC, the
// autopilot's odometry on frames, LANDING_TARGET at its set rate over 10 s, and a lost link
// seen at its timeout. Skips, saying why, when node or node-mavlink is missing (the
// MavlinkPeerSetup test installs it into the build folder).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "../drivers/mavlink_test_util.hpp"
#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/mavlink_frames.hpp"
#include "alight/drivers/mavlink_stages.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "alight/messages.hpp"
#include "alight/stages/builtin.hpp"

namespace alight::drivers {
namespace {

namespace mav = mavlink;
using json = nlohmann::json;
using engine::ParamTable;
using mav::testing::free_udp_port;
using mav::testing::wait_until;

std::string which_node() {
  FILE* p = ::popen("command -v node 2>/dev/null", "r");
  if (!p) return "";
  char buf[512] = {};
  const bool got = std::fgets(buf, sizeof buf, p) != nullptr;
  ::pclose(p);
  std::string s = got ? buf : "";
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

// The peer as a child process: JSON lines both ways.
class NodePeer {
 public:
  // An empty string when it started; else why not (the test then skips).
  std::string start(int alight_port) {
    const std::string node = which_node();
    if (node.empty()) return "node is not installed (Debian: apt-get install nodejs npm)";
    const std::string modules = ALIGHT_PEER_MODULES;
    if (!std::filesystem::exists(modules + "/node-mavlink/package.json"))
      return "node-mavlink is not installed in " + modules +
             " (the MavlinkPeerSetup test runs npm ci there; it needs the npm registry)";
    const std::string script = std::string(ALIGHT_SOURCE_DIR) + "/test/peer/peer.js";
    int in[2], out[2];
    if (::pipe(in) != 0 || ::pipe(out) != 0) return "pipe failed";
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(in[0], 0);
      ::dup2(out[1], 1);
      ::close(in[1]);
      ::close(out[0]);
      const std::string port = std::to_string(alight_port);
      ::execl(node.c_str(), node.c_str(), script.c_str(), "--modules", modules.c_str(), "--to",
              port.c_str(), static_cast<char*>(nullptr));
      std::_Exit(127);
    }
    ::close(in[0]);
    ::close(out[1]);
    to_ = in[1];
    from_ = out[0];
    json ready;
    if (!wait("ready", &ready, 10.0)) return "the peer did not start (node " + node + ")";
    port_ = ready["port"];
    boot_mono_ns_ = std::stoll(ready["boot_mono_ns"].get<std::string>());
    std::printf("peer: node %s, node-mavlink %s, port %d\n",
                ready["node"].get<std::string>().c_str(),
                ready["node_mavlink"].get<std::string>().c_str(), port_);
    return "";
  }
  ~NodePeer() {
    if (pid_ <= 0) return;
    send({{"cmd", "quit"}});
    ::close(to_);
    for (int i = 0; i < 100; ++i) {
      if (::waitpid(pid_, nullptr, WNOHANG) == pid_) {
        pid_ = 0;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(from_);
  }
  void send(const json& j) {
    const std::string line = j.dump() + "\n";
    (void)!::write(to_, line.data(), line.size());
  }
  // The next line with this event (others are kept for later waits).
  bool wait(const std::string& event, json* out, double timeout_s) {
    for (auto it = kept_.begin(); it != kept_.end(); ++it)
      if ((*it)["event"] == event) {
        *out = *it;
        kept_.erase(it);
        return true;
      }
    const TimeNs until = engine::monotonic_now_ns() + static_cast<TimeNs>(timeout_s * 1e9);
    for (;;) {
      std::string line;
      while (next_line(&line)) {
        json j = json::parse(line, nullptr, false);
        if (j.is_discarded()) continue;
        if (j["event"] == "error") ADD_FAILURE() << "peer: " << j.dump();
        if (j["event"] == event) {
          *out = j;
          return true;
        }
        kept_.push_back(j);
      }
      const TimeNs now = engine::monotonic_now_ns();
      if (now > until) return false;
      pollfd p{from_, POLLIN, 0};
      const int ms = static_cast<int>((until - now) / kNsPerMs) + 1;
      if (::poll(&p, 1, ms) <= 0) return false;
      char buf[65536];
      const ssize_t n = ::read(from_, buf, sizeof buf);
      if (n <= 0) return false;
      buffer_.append(buf, static_cast<std::size_t>(n));
    }
  }
  json ask(const json& cmd, const std::string& event) {
    send(cmd);
    json j;
    EXPECT_TRUE(wait(event, &j, 10.0)) << "no '" << event << "' for " << cmd.dump();
    return j;
  }
  int port() const { return port_; }
  // The autopilot's clock is CLOCK_MONOTONIC - boot (process.hrtime is CLOCK_MONOTONIC).
  TimeNs boot_mono_ns() const { return boot_mono_ns_; }

 private:
  bool next_line(std::string* line) {
    const auto nl = buffer_.find('\n');
    if (nl == std::string::npos) return false;
    *line = buffer_.substr(0, nl);
    buffer_.erase(0, nl + 1);
    return true;
  }
  pid_t pid_ = -1;
  int to_ = -1, from_ = -1, port_ = 0;
  TimeNs boot_mono_ns_ = 0;
  std::string buffer_;
  std::deque<json> kept_;
};

#define START_PEER(peer, port)                                 \
  do {                                                         \
    const std::string why = (peer).start(port);                \
    if (!why.empty()) GTEST_SKIP() << "MAVLink peer: " << why; \
  } while (0)

// --- every message, both ways ----------------------------------------------------------

std::string u64(std::uint64_t v) {
  return std::to_string(v);
}
std::string i64(std::int64_t v) {
  return std::to_string(v);
}
template <class T, std::size_t N>
json arr(const std::array<T, N>& a) {
  json j = json::array();
  for (const T& v : a) j.push_back(v);
  return j;
}

// Each message with every field set (nothing truncated), by common.xml's field names.
struct Case {
  const char* name;
  std::function<std::size_t(const mav::Header&, std::uint8_t*)> encode;
  json fields;
  std::function<bool(const mav::Frame&)> decodes_equal;
};
template <class M>
Case make_case(const char* name, const M& m, json fields) {
  return {name,
          [m](const mav::Header& h, std::uint8_t* out) {
            return mav::encode(m, h, out, mav::kMaxFrame);
          },
          std::move(fields),
          [m](const mav::Frame& f) {
            M got;
            return mav::decode(f, &got) && got == m;
          }};
}

std::vector<Case> cases() {
  std::vector<Case> c;
  mav::Heartbeat hb{0xDEADBEEF, 2, 12, 0x51, 4, 3};
  c.push_back(make_case("HEARTBEAT", hb,
                        {{"custom_mode", hb.custom_mode},
                         {"type", hb.type},
                         {"autopilot", hb.autopilot},
                         {"base_mode", hb.base_mode},
                         {"system_status", hb.system_status},
                         {"mavlink_version", hb.mavlink_version}}));
  mav::SystemTime st{1'700'000'000'123'456ULL, 0x12345678};
  c.push_back(
      make_case("SYSTEM_TIME", st,
                {{"time_unix_usec", u64(st.time_unix_usec)}, {"time_boot_ms", st.time_boot_ms}}));
  mav::AttitudeQuaternion aq{1111, 0.9f, 0.1f, -0.2f, 0.3f, 0.01f, -0.02f, 0.03f, {1, 2, 3, 4}};
  c.push_back(make_case("ATTITUDE_QUATERNION", aq,
                        {{"time_boot_ms", aq.time_boot_ms},
                         {"q1", aq.q1},
                         {"q2", aq.q2},
                         {"q3", aq.q3},
                         {"q4", aq.q4},
                         {"rollspeed", aq.rollspeed},
                         {"pitchspeed", aq.pitchspeed},
                         {"yawspeed", aq.yawspeed},
                         {"repr_offset_q", arr(aq.repr_offset_q)}}));
  mav::MissionCurrent mc{17, 23, 5, 1, 0xA1B2C3D4, 0x07060504, 0x0D0C0B0A};
  c.push_back(make_case("MISSION_CURRENT", mc,
                        {{"seq", mc.seq},
                         {"total", mc.total},
                         {"mission_state", mc.mission_state},
                         {"mission_mode", mc.mission_mode},
                         {"mission_id", mc.mission_id},
                         {"fence_id", mc.fence_id},
                         {"rally_points_id", mc.rally_points_id}}));
  mav::LocalPositionNed lp{2222, 1.5f, -2.5f, -10.f, 0.1f, 0.2f, -0.3f};
  c.push_back(make_case("LOCAL_POSITION_NED", lp,
                        {{"time_boot_ms", lp.time_boot_ms},
                         {"x", lp.x},
                         {"y", lp.y},
                         {"z", lp.z},
                         {"vx", lp.vx},
                         {"vy", lp.vy},
                         {"vz", lp.vz}}));
  mav::CommandLong cl{{1, 2, 3, 4, 5, 6, 7}, 400, 1, 1, 2};
  c.push_back(make_case("COMMAND_LONG", cl,
                        {{"param1", 1.0},
                         {"param2", 2.0},
                         {"param3", 3.0},
                         {"param4", 4.0},
                         {"param5", 5.0},
                         {"param6", 6.0},
                         {"param7", 7.0},
                         {"command", cl.command},
                         {"target_system", cl.target_system},
                         {"target_component", cl.target_component},
                         {"confirmation", cl.confirmation}}));
  mav::CommandAck ca{400, 4, 50, -123456, 255, 190};
  c.push_back(make_case("COMMAND_ACK", ca,
                        {{"command", ca.command},
                         {"result", ca.result},
                         {"progress", ca.progress},
                         {"result_param2", ca.result_param2},
                         {"target_system", ca.target_system},
                         {"target_component", ca.target_component}}));
  mav::SetPositionTargetLocalNed sp{3333, 1,    2,     -3,   0.1f,   0.2f, 0.3f, 0.4f,
                                    0.5f, 0.6f, 1.57f, 0.2f, 0x0DF8, 1,    1,    1};
  c.push_back(make_case("SET_POSITION_TARGET_LOCAL_NED", sp,
                        {{"time_boot_ms", sp.time_boot_ms},
                         {"x", sp.x},
                         {"y", sp.y},
                         {"z", sp.z},
                         {"vx", sp.vx},
                         {"vy", sp.vy},
                         {"vz", sp.vz},
                         {"afx", sp.afx},
                         {"afy", sp.afy},
                         {"afz", sp.afz},
                         {"yaw", sp.yaw},
                         {"yaw_rate", sp.yaw_rate},
                         {"type_mask", sp.type_mask},
                         {"target_system", sp.target_system},
                         {"target_component", sp.target_component},
                         {"coordinate_frame", sp.coordinate_frame}}));
  mav::Timesync ts{-1234567890123LL, 9876543210LL, 7, 8};
  c.push_back(make_case("TIMESYNC", ts,
                        {{"tc1", i64(ts.tc1)},
                         {"ts1", i64(ts.ts1)},
                         {"target_system", ts.target_system},
                         {"target_component", ts.target_component}}));
  mav::LandingTarget lt{
      4444, 0.1f, -0.2f, 5.f, 0.3f, 0.4f, 2, 12, 1.f, -2.f, 3.f, {1, 0.5f, 0.25f, 0.125f}, 3, 1};
  c.push_back(make_case("LANDING_TARGET", lt,
                        {{"time_usec", u64(lt.time_usec)},
                         {"angle_x", lt.angle_x},
                         {"angle_y", lt.angle_y},
                         {"distance", lt.distance},
                         {"size_x", lt.size_x},
                         {"size_y", lt.size_y},
                         {"target_num", lt.target_num},
                         {"frame", lt.frame},
                         {"x", lt.x},
                         {"y", lt.y},
                         {"z", lt.z},
                         {"q", arr(lt.q)},
                         {"type", lt.type},
                         {"position_valid", lt.position_valid}}));
  mav::ExtendedSysState es{3, 2};
  c.push_back(make_case("EXTENDED_SYS_STATE", es,
                        {{"vtol_state", es.vtol_state}, {"landed_state", es.landed_state}}));
  mav::StatusText tx{6, {}, 77, 2};
  const std::string text = "alight: landing site found, 0.42 m from the plan!";  // 49 chars
  std::memcpy(tx.text.data(), text.data(), text.size());
  c.push_back(make_case(
      "STATUSTEXT", tx,
      {{"severity", tx.severity}, {"text", text}, {"id", tx.id}, {"chunk_seq", tx.chunk_seq}}));
  mav::Odometry od;
  od.time_usec = 5555;
  od.x = 1, od.y = 2, od.z = -3;
  od.q = {0.7f, 0.1f, 0.1f, 0.7f};
  od.vx = 0.4f, od.vy = -0.5f, od.vz = 0.6f;
  od.rollspeed = 0.01f, od.pitchspeed = 0.02f, od.yawspeed = 0.03f;
  for (int i = 0; i < 21; ++i) {
    od.pose_covariance[i] = 0.5f + i;
    od.velocity_covariance[i] = -0.25f - i;
  }
  od.frame_id = 20, od.child_frame_id = 12, od.reset_counter = 3, od.estimator_type = 5;
  od.quality = -1;
  c.push_back(make_case("ODOMETRY", od,
                        {{"time_usec", u64(od.time_usec)},
                         {"x", od.x},
                         {"y", od.y},
                         {"z", od.z},
                         {"q", arr(od.q)},
                         {"vx", od.vx},
                         {"vy", od.vy},
                         {"vz", od.vz},
                         {"rollspeed", od.rollspeed},
                         {"pitchspeed", od.pitchspeed},
                         {"yawspeed", od.yawspeed},
                         {"pose_covariance", arr(od.pose_covariance)},
                         {"velocity_covariance", arr(od.velocity_covariance)},
                         {"frame_id", od.frame_id},
                         {"child_frame_id", od.child_frame_id},
                         {"reset_counter", od.reset_counter},
                         {"estimator_type", od.estimator_type},
                         {"quality", od.quality}}));
  return c;
}

// Values as node-mavlink decoded them against ours: numbers equal as floats (a float field's
// value is exact in a double), strings and 64-bit strings equal.
void expect_fields(const json& want, const json& got, const std::string& where) {
  for (auto it = want.begin(); it != want.end(); ++it) {
    SCOPED_TRACE(where + "." + it.key());
    ASSERT_TRUE(got.contains(it.key())) << got.dump();
    const json& g = got[it.key()];
    if (it->is_array()) {
      ASSERT_TRUE(g.is_array()) << g.dump();
      ASSERT_EQ(g.size(), it->size());
      for (std::size_t i = 0; i < g.size(); ++i)
        EXPECT_EQ(static_cast<float>(g[i].get<double>()),
                  static_cast<float>((*it)[i].get<double>()));
    } else if (it->is_string()) {
      EXPECT_EQ(g.is_string() ? g.get<std::string>() : g.dump(), it->get<std::string>());
    } else if (it->is_number_integer()) {
      ASSERT_TRUE(g.is_number_integer()) << g.dump();
      EXPECT_EQ(g.get<std::int64_t>(), it->get<std::int64_t>());
    } else {
      ASSERT_TRUE(g.is_number()) << g.dump();
      EXPECT_EQ(g.get<double>(), static_cast<double>(static_cast<float>(it->get<double>())))
          << "not the float that was sent";
    }
  }
}

std::string hex(const std::uint8_t* p, std::size_t n) {
  std::string s;
  char b[3];
  for (std::size_t i = 0; i < n; ++i) {
    std::snprintf(b, sizeof b, "%02x", p[i]);
    s += b;
  }
  return s;
}

TEST(MavlinkPeer, EveryMessageOfTheCodecBothWaysAgainstNodeMavlink) {
  // A plain UDP socket of ours stands for alight's end here: the codec, not the link.
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK, 0);
  sockaddr_in me{};
  me.sin_family = AF_INET;
  me.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&me), sizeof me), 0);
  socklen_t len = sizeof me;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&me), &len);
  const int my_port = ntohs(me.sin_port);
  NodePeer peer;
  START_PEER(peer, my_port);
  peer.send({{"cmd", "echo"}, {"on", true}, {"passive", true}});
  json j;
  ASSERT_TRUE(peer.wait("echoing", &j, 5));
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  to.sin_port = htons(static_cast<std::uint16_t>(peer.port()));

  std::uint8_t seq = 10;
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.name);
    // 1. Encoded here, decoded by node-mavlink (its splitter checks the CRC).
    mav::Header h;
    h.seq = seq;
    h.sysid = 42;
    h.compid = 191;
    std::uint8_t buf[mav::kMaxFrame];
    const std::size_t n = c.encode(h, buf);
    ASSERT_GT(n, 0u);
    ASSERT_EQ(::sendto(fd, buf, n, 0, reinterpret_cast<sockaddr*>(&to), sizeof to),
              static_cast<ssize_t>(n));
    json dec;
    ASSERT_TRUE(peer.wait("decoded", &dec, 5)) << "node-mavlink dropped the frame (CRC?)";
    EXPECT_EQ(dec["name"], c.name);
    EXPECT_EQ(dec["seq"], seq);
    EXPECT_EQ(dec["sysid"], 42);
    EXPECT_EQ(dec["compid"], 191);
    expect_fields(c.fields, dec["fields"], c.name);
    // 2. Encoded by node-mavlink, decoded here: the same bytes, the same message.
    json enc = peer.ask({{"cmd", "encode"},
                         {"name", c.name},
                         {"fields", c.fields},
                         {"seq", seq},
                         {"sysid", 42},
                         {"compid", 191},
                         {"port", my_port}},
                        "encoded");
    EXPECT_EQ(enc["hex"].get<std::string>(), hex(buf, n)) << "node-mavlink framed it otherwise";
    std::uint8_t in[2048];
    ssize_t k = -1;
    ASSERT_TRUE(wait_until([&] { return (k = ::recv(fd, in, sizeof in, 0)) > 0; }, 5.0));
    mav::Parser p;
    int frames = 0;
    p.parse(in, static_cast<std::size_t>(k), [&](const mav::Frame& f) {
      ++frames;
      EXPECT_TRUE(f.known);
      EXPECT_EQ(f.header.seq, seq);
      EXPECT_EQ(f.header.sysid, 42);
      EXPECT_TRUE(c.decodes_equal(f)) << "decoded to another message";
    });
    EXPECT_EQ(frames, 1);
    EXPECT_EQ(p.counters().bad_crc + p.counters().truncated, 0u);
    ++seq;
  }
  json s = peer.ask({{"cmd", "stats"}, {"name", "HEARTBEAT"}}, "stats");
  EXPECT_EQ(s["crc_errors"], 0);
  EXPECT_EQ(s["valid"], 13);
  ::close(fd);
}

// --- the link and the stages against the peer --------------------------------------------

using PeerCamera = mav::testing::EngineClockCamera<false>;
using PeerSink = mav::testing::PoseSink;

// A site from frame 5 on, held.
class PeerMission final : public engine::Stage {
 public:
  struct Config {
    std::int64_t count = 40;
  };
  static void declare(ParamTable<Config>& t) { t.add("count", &Config::count, "", "frames"); }
  Status configure(const Config& c) {
    config_ = c;
    return Status::ok();
  }
  Status process(engine::Context& ctx) override {
    if (next_ >= config_.count) return Status(StatusCode::kEndOfStream, "");
    auto m = command.acquire();
    if (!m) return Status(StatusCode::kResourceExhausted, "pool");
    m->mode = VehicleCommand::Mode::kHold;
    m->hold_W = Eigen::Vector3d(3, -1, 2.2);
    m->t0_ns = ctx.now_ns();
    m->has_site = next_ >= 5;
    m->site_W = Eigen::Vector3d(3, -1, 0.2);
    ++next_;
    command.publish(std::move(m));
    return Status::ok();
  }
  engine::Output<VehicleCommand> command{this, "command"};

 private:
  Config config_;
  std::int64_t next_ = 0;
};

std::unique_ptr<engine::Graph> build(const std::string& yaml) {
  static engine::StageRegistry r = [] {
    engine::StageRegistry reg;
    stages::register_builtin_stages(reg);
    register_driver_stages(reg);
    reg.add<PeerCamera>("peer_camera", "");
    reg.add<PeerSink>("peer_sink", "");
    reg.add<PeerMission>("peer_mission", "");
    return reg;
  }();
  engine::GraphSpec spec;
  Status s = engine::parse_graph(yaml, "peer.yaml", &spec);
  EXPECT_TRUE(s.is_ok()) << s.message();
  std::unique_ptr<engine::Graph> g;
  s = engine::Graph::build(std::move(spec), r, &g);
  EXPECT_TRUE(s.is_ok()) << s.message();
  return g;
}

Status run(engine::Graph& g) {
  engine::Runtime rt(g);
  engine::RunOptions o;
  o.quiet = true;
  return rt.run(o);
}

TEST(MavlinkPeer, HeartbeatsTimesyncAndTheAutopilotsOdometryOnFrames) {
  const int port = free_udp_port();
  NodePeer peer;
  START_PEER(peer, port);
  const double r = 2.0, w = 0.8, down = -3.0;
  peer.ask({{"cmd", "config"},
            {"heartbeat_hz", 4},
            {"odometry_hz", 50},
            {"radius", r},
            {"omega", w},
            {"down", down}},
           "configured");
  const std::string url = "udpin://127.0.0.1:" + std::to_string(port);
  auto g = build(
      "name: peer\nnodes:\n"
      "  - {name: cam, stage: peer_camera, rate_hz: 20, params: {count: 80}}\n"
      "  - {name: odo, stage: mavlink_odometry, params: {url: '" +
      url +
      "', request_hz: 50}}\n"
      "  - {name: sink, stage: peer_sink}\n"
      "edges:\n"
      "  - {from: cam.frame, to: odo.frame}\n"
      "  - {from: odo.frame, to: sink.frame}\n"
      "  - {from: odo.status, to: sink.status}\n");
  ASSERT_TRUE(g);
  ASSERT_TRUE(run(*g).is_ok());
  auto* odo = static_cast<MavlinkOdometryStage*>(g->find("odo")->stage.get());
  const auto& seen = static_cast<PeerSink*>(g->find("sink")->stage.get())->seen;
  ASSERT_EQ(seen.size(), 80u);

  // TIMESYNC found the peer's clock: remote - local = -boot.
  TimeNs offset = 0, rtt = 0;
  ASSERT_TRUE(odo->timesync(&offset, &rtt));
  const double offset_err_ms = (offset + peer.boot_mono_ns()) / 1e6;
  std::printf("TIMESYNC: offset %.3f ms from the truth, RTT %.3f ms\n", offset_err_ms, rtt / 1e6);
  EXPECT_LT(std::abs(offset_err_ms), 1.0) << "TIMESYNC offset off by " << offset_err_ms << " ms";

  // The autopilot's circle on every frame after the first second, at the frame's stamp.
  // (A frame whose newest pose is more than max_extrapolation_s old is stale: link_lost. On a
  // loaded machine node's timers can stall that long; such frames are counted, not checked.)
  int checked = 0, stale = 0;
  for (const auto& s : seen) {
    const double t = (s.stamp_ns - peer.boot_mono_ns()) / 1e9;  // on the autopilot's clock
    if (s.stamp_ns - seen.front().stamp_ns < kNsPerSec) continue;
    SCOPED_TRACE(t);
    if (s.status.link_lost) {
      ++stale;
      continue;
    }
    const Eigen::Vector3d want =
        mav::ned_to_w(Eigen::Vector3d(r * std::cos(w * t), r * std::sin(w * t), down));
    EXPECT_LT((s.T_W_B.translation() - want).norm(), 0.01);
    const double yaw = std::atan2(s.T_W_B.linear()(1, 0), s.T_W_B.linear()(0, 0));
    EXPECT_NEAR(std::remainder(yaw - mav::yaw_ned_to_w(w * t + M_PI / 2), 2 * M_PI), 0, 0.01);
    EXPECT_NEAR(s.status.velocity_W.norm(), r * w, 0.01);
    EXPECT_FALSE(s.status.on_ground);
    ++checked;
  }
  EXPECT_GT(checked, 50);
  EXPECT_LE(stale, 6);

  // What the peer saw of us: good CRCs, heartbeats of a companion at 1 Hz, our TIMESYNC
  // requests, and the stream requests (MAV_CMD_SET_MESSAGE_INTERVAL), each acknowledged.
  json s = peer.ask({{"cmd", "stats"}, {"name", "HEARTBEAT"}, {"window_s", 3}}, "stats");
  EXPECT_EQ(s["crc_errors"], 0);
  EXPECT_EQ(s["unknown"], 0);
  EXPECT_EQ(s["last"]["type"], 18);      // MAV_TYPE_ONBOARD_CONTROLLER
  EXPECT_EQ(s["last"]["autopilot"], 8);  // MAV_AUTOPILOT_INVALID
  EXPECT_GE(s["in_window"].get<int>(), 2);
  EXPECT_LE(s["in_window"].get<int>(), 4);
  EXPECT_GT(s["answered_timesync"].get<int>(), 3);
  std::vector<int> asked;
  for (const auto& c : s["commands"])
    if (c["command"] == 511) asked.push_back(static_cast<int>(c["params"][0].get<double>()));
  EXPECT_EQ(asked, (std::vector<int>{331, 32, 31, 245}));
}

TEST(MavlinkPeer, LandingTargetReachesThePeerAtItsRateOverTenSeconds) {
  const int port = free_udp_port();
  NodePeer peer;
  START_PEER(peer, port);
  peer.ask({{"cmd", "config"}, {"heartbeat_hz", 2}, {"odometry_hz", 0}}, "configured");
  const std::string url = "udpin://127.0.0.1:" + std::to_string(port);
  const double rate = 20.0;
  // 11.5 s of a named site (from frame 5 of 120 at 10 Hz): a whole 10 s window after 0.5 s.
  auto g = build(
      "name: peer\nnodes:\n"
      "  - {name: mission, stage: peer_mission, rate_hz: 10, params: {count: 120}}\n"
      "  - {name: land, stage: mavlink_landing, params: {url: '" +
      url + "', rate_hz: " + std::to_string(rate) +
      "}}\n"
      "edges:\n"
      "  - {from: mission.command, to: land.command}\n");
  ASSERT_TRUE(g);
  ASSERT_TRUE(run(*g).is_ok());
  json s = peer.ask(
      {{"cmd", "stats"}, {"name", "LANDING_TARGET"}, {"from_s", 0.5}, {"window_s", 10.0}}, "stats");
  ASSERT_TRUE(s["window_complete"].get<bool>()) << s.dump();
  const int n = s["in_window"];
  std::printf("LANDING_TARGET: %d in 10 s (set rate %.0f Hz), longest gap %.1f ms\n", n, rate,
              std::stoll(s["max_gap_ns"].get<std::string>()) / 1e6);
  EXPECT_GE(n, static_cast<int>(std::floor(rate * 10 * 0.9)));
  EXPECT_LE(n, static_cast<int>(std::ceil(rate * 10 * 1.1)));
  EXPECT_EQ(s["crc_errors"], 0);
  const json& t = s["last"];
  const Eigen::Vector3d want = mav::w_to_ned(Eigen::Vector3d(3, -1, 0.2));
  EXPECT_EQ(t["frame"], 1);  // MAV_FRAME_LOCAL_NED
  EXPECT_EQ(t["position_valid"], 1);
  EXPECT_FLOAT_EQ(t["x"].get<float>(), static_cast<float>(want.x()));
  EXPECT_FLOAT_EQ(t["y"].get<float>(), static_cast<float>(want.y()));
  EXPECT_FLOAT_EQ(t["z"].get<float>(), static_cast<float>(want.z()));
  // And the mode switch to precision land, acknowledged by the peer.
  ASSERT_GE(s["commands"].size(), 1u);
  EXPECT_EQ(s["commands"][0]["command"], 176);
  auto* land = static_cast<MavlinkLandingStage*>(g->find("land")->stage.get());
  EXPECT_EQ(land->counts().accepted, 1u);
}

TEST(MavlinkPeer, ALostLinkIsDetectedWithinItsTimeout) {
  const int port = free_udp_port();
  NodePeer peer;
  START_PEER(peer, port);
  peer.ask({{"cmd", "config"}, {"heartbeat_hz", 5}, {"odometry_hz", 50}}, "configured");
  const double timeout_s = 1.0;
  const std::string url = "udpin://127.0.0.1:" + std::to_string(port);
  auto g = build(
      "name: peer\nnodes:\n"
      "  - {name: cam, stage: peer_camera, rate_hz: 20, params: {count: 80}}\n"
      "  - {name: odo, stage: mavlink_odometry, params: {url: '" +
      url + "', link_timeout_s: " + std::to_string(timeout_s) +
      "}}\n"
      "  - {name: sink, stage: peer_sink}\n"
      "edges:\n"
      "  - {from: cam.frame, to: odo.frame}\n"
      "  - {from: odo.frame, to: sink.frame}\n"
      "  - {from: odo.status, to: sink.status}\n");
  ASSERT_TRUE(g);
  auto* odo = static_cast<MavlinkOdometryStage*>(g->find("odo")->stage.get());
  Status result;
  std::thread runner([&] { result = run(*g); });
  ASSERT_TRUE(wait_until([&] { return odo->link() && odo->link()->up(); }, 5.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  json j = peer.ask({{"cmd", "silence"}}, "silenced");
  const TimeNs last_hb = std::stoll(j["last_heartbeat_mono_ns"].get<std::string>());
  ASSERT_TRUE(wait_until([&] { return odo->link()->lost(); }, 5.0));
  const TimeNs detected = engine::monotonic_now_ns();
  runner.join();
  ASSERT_TRUE(result.is_ok());
  const double after_s = (detected - last_hb) / 1e9;
  std::printf("link loss seen %.3f s after the peer's last HEARTBEAT (timeout %.1f s)\n", after_s,
              timeout_s);
  EXPECT_GE(after_s, timeout_s - 0.01);  // the last heartbeat's arrival, a little after its send
  EXPECT_LE(after_s, timeout_s + 0.1);   // the link thread wakes at the deadline
  // The frames after it carry link_lost (the mission holds on it).
  const auto& seen = static_cast<PeerSink*>(g->find("sink")->stage.get())->seen;
  ASSERT_FALSE(seen.empty());
  EXPECT_TRUE(seen.back().status.link_lost);
  EXPECT_NE(odo->report_json().find("\"losses\": 1"), std::string::npos) << odo->report_json();
}

}  // namespace
}  // namespace alight::drivers

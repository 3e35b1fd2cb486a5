// MAVLink v2 codec: CRC_EXTRA from the field lists, reference frames, round trips, truncation
// and the parser's resynchronisation and accounting.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "alight/drivers/mavlink.hpp"
#include "alight/engine/alloc_counter.hpp"

namespace mav = alight::drivers::mavlink;

namespace {

using Bytes = std::vector<std::uint8_t>;

// Written apart from the codec's (bitwise, reflected polynomial 0x8408) so that the two check
// each other.
std::uint16_t ref_crc(const std::uint8_t* p, std::size_t n, std::uint16_t crc = 0xFFFF) {
  for (std::size_t i = 0; i < n; ++i) {
    crc ^= p[i];
    for (int b = 0; b < 8; ++b)
      crc = (crc & 1) ? static_cast<std::uint16_t>((crc >> 1) ^ 0x8408)
                      : static_cast<std::uint16_t>(crc >> 1);
  }
  return crc;
}
std::uint16_t ref_crc(std::string_view s, std::uint16_t crc) {
  return ref_crc(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), crc);
}

Bytes from_hex(std::string_view h) {
  Bytes b;
  for (std::size_t i = 0; i + 1 < h.size(); i += 2) {
    b.push_back(static_cast<std::uint8_t>(std::stoi(std::string(h.substr(i, 2)), nullptr, 16)));
  }
  return b;
}

template <class M>
Bytes enc(const M& m, mav::Header h = {}) {
  Bytes b(mav::kMaxFrame);
  const std::size_t n = mav::encode(m, h, b.data(), b.size());
  b.resize(n);
  return b;
}

// Every frame the parser yields, copied out (the payload view dies with the next call).
struct Got {
  mav::Header header;
  std::uint32_t msgid;
  Bytes payload;
  bool known;
  bool is_signed;
};
std::vector<Got> parse_all(mav::Parser& p, const Bytes& in, std::size_t chunk = 0) {
  std::vector<Got> got;
  auto on = [&](const mav::Frame& f) {
    got.push_back({f.header, f.msgid, Bytes(f.payload.begin(), f.payload.end()), f.known,
                   !f.signature.empty()});
  };
  if (chunk == 0) {
    p.parse(in.data(), in.size(), on);
  } else {
    for (std::size_t i = 0; i < in.size(); i += chunk) {
      p.parse(in.data() + i, std::min(chunk, in.size() - i), on);
    }
  }
  return got;
}

template <class M>
M decode_got(const Got& g) {
  mav::Frame f;
  f.header = g.header;
  f.msgid = g.msgid;
  f.payload = g.payload;
  M m;
  EXPECT_TRUE(mav::decode(f, &m));
  return m;
}

void expect_accounted(const mav::Parser& p) {
  const auto& c = p.counters();
  EXPECT_EQ(c.bytes_in,
            c.garbage_bytes + c.bytes_framed + c.bytes_v1 + c.bytes_rejected + p.buffered());
}

// One of each message, every field non-zero, so that a swapped or dropped field shows.
struct Sample {
  mav::Heartbeat hb{0xDEADBEEF, 2, 12, 0x51, 4, 3};
  mav::SystemTime st{1'700'000'000'123'456ULL, 0x12345678};
  mav::AttitudeQuaternion aq{1111, 0.9f, 0.1f, -0.2f, 0.3f, 0.01f, -0.02f, 0.03f, {1, 2, 3, 4}};
  mav::MissionCurrent mc{17, 23, 5, 1, 0xA1B2C3D4, 0x07060504, 0x0D0C0B0A};
  mav::LocalPositionNed lp{2222, 1.5f, -2.5f, -10.f, 0.1f, 0.2f, -0.3f};
  mav::CommandLong cl{{1, 2, 3, 4, 5, 6, 7}, 400, 1, 1, 2};
  mav::CommandAck ca{400, 4, 50, -123456, 255, 190};
  mav::SetPositionTargetLocalNed sp{3333, 1,    2,     -3,   0.1f,   0.2f, 0.3f, 0.4f,
                                    0.5f, 0.6f, 1.57f, 0.2f, 0x0DF8, 1,    1,    1};
  mav::Timesync ts{-1234567890123LL, 9876543210LL, 7, 8};
  mav::LandingTarget lt{4444, 0.1f, -0.2f, 5.f, 0.3f,         0.4f, 2,
                        12,   1.f,  -2.f,  3.f, {1, 0, 0, 0}, 3,    1};
  mav::ExtendedSysState es{3, 2};
  mav::StatusText tx{6, {}, 77, 2};
  mav::Odometry od;
  Sample() {
    std::memcpy(tx.text.data(), "alight: landing site found", 26);
    od.time_usec = 5555;
    od.x = 1;
    od.y = 2;
    od.z = -3;
    od.q = {0.7f, 0.1f, 0.1f, 0.7f};
    od.vx = 0.4f;
    od.vy = -0.5f;
    od.vz = 0.6f;
    od.rollspeed = 0.01f;
    od.pitchspeed = 0.02f;
    od.yawspeed = 0.03f;
    for (int i = 0; i < 21; ++i) {
      od.pose_covariance[i] = 0.5f + i;
      od.velocity_covariance[i] = -0.25f - i;
    }
    od.frame_id = 20;
    od.child_frame_id = 12;
    od.reset_counter = 3;
    od.estimator_type = 5;
    od.quality = -1;
  }
  Bytes all(std::uint8_t seq0 = 0) const {
    Bytes out;
    mav::Header h;
    auto add = [&](const auto& m) {
      h.seq = seq0++;
      const Bytes b = enc(m, h);
      out.insert(out.end(), b.begin(), b.end());
    };
    add(hb), add(st), add(aq), add(mc), add(lp), add(cl), add(ca), add(sp), add(ts), add(lt);
    add(es), add(tx), add(od);
    return out;
  }
};

constexpr std::size_t kSampleFrames = 13;

void expect_sample(const std::vector<Got>& got, const Sample& s) {
  ASSERT_EQ(got.size(), kSampleFrames);
  EXPECT_EQ(decode_got<mav::Heartbeat>(got[0]), s.hb);
  EXPECT_EQ(decode_got<mav::SystemTime>(got[1]), s.st);
  EXPECT_EQ(decode_got<mav::AttitudeQuaternion>(got[2]), s.aq);
  EXPECT_EQ(decode_got<mav::MissionCurrent>(got[3]), s.mc);
  EXPECT_EQ(decode_got<mav::LocalPositionNed>(got[4]), s.lp);
  EXPECT_EQ(decode_got<mav::CommandLong>(got[5]), s.cl);
  EXPECT_EQ(decode_got<mav::CommandAck>(got[6]), s.ca);
  EXPECT_EQ(decode_got<mav::SetPositionTargetLocalNed>(got[7]), s.sp);
  EXPECT_EQ(decode_got<mav::Timesync>(got[8]), s.ts);
  EXPECT_EQ(decode_got<mav::LandingTarget>(got[9]), s.lt);
  EXPECT_EQ(decode_got<mav::ExtendedSysState>(got[10]), s.es);
  EXPECT_EQ(decode_got<mav::StatusText>(got[11]), s.tx);
  EXPECT_EQ(decode_got<mav::Odometry>(got[12]), s.od);
}

// Reference frames made once with node-mavlink 2.3.0 (npm; mavlink-mappings' common.xml),
// MavLinkProtocolV2(sysid, compid).serialize(msg, seq); the script is in the test below's
// comments. They are the only bytes here not produced by our own encoder.
constexpr std::string_view kHeartbeatHex = "fd09000007010100000078563412020c5104032144";
constexpr std::string_view kLandingTargetHex =
    "fd3c0000c82abf950000cb04fb711f0100000000803e000000bf000060400000003e0000803d01010000c03f"
    "000010c0000060400000803f00000000000000000000000003010bc2";
constexpr std::string_view kCommandAckHex = "fd0200000301014d00009001a78e";
constexpr std::string_view kStatusTextHex = "fd0a00000901bffd000006616c69676874206f6b330c";

mav::Heartbeat ref_heartbeat() {
  return {0x12345678, 2, 12, 81, 4, 3};
}
mav::LandingTarget ref_landing_target() {
  mav::LandingTarget m;
  m.time_usec = 1234567890123ULL;
  m.target_num = 1;
  m.frame = 1;
  m.angle_x = 0.25f;
  m.angle_y = -0.5f;
  m.distance = 3.5f;
  m.size_x = 0.125f;
  m.size_y = 0.0625f;
  m.x = 1.5f;
  m.y = -2.25f;
  m.z = 3.5f;
  m.q = {1, 0, 0, 0};
  m.type = 3;
  m.position_valid = 1;
  return m;
}

}  // namespace

TEST(MavlinkCrc, CheckValueOfCrc16Mcrf4xx) {
  // The catalogue check value of CRC-16/MCRF4XX: CRC of "123456789" is 0x6F91.
  const std::string_view s = "123456789";
  EXPECT_EQ(mav::crc_x25(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()), 0x6F91);
  EXPECT_EQ(ref_crc(s, 0xFFFF), 0x6F91);
}

// mavgen's rule: X.25 over "NAME ", then for each non-extension field in wire order its
// "type ", "name " and, for arrays, one byte of the length; CRC_EXTRA = low ^ high. Field
// lists as in common.xml (declaration order; the sort below is the wire order).
TEST(MavlinkCrcExtra, MatchesCommonXmlFieldLists) {
  struct F {
    const char* type;
    const char* name;
    int array;
  };
  struct M {
    std::uint32_t id;
    const char* name;
    std::vector<F> base;
    int ext_bytes;
  };
  auto size_of = [](std::string_view t) {
    if (t == "uint64_t" || t == "int64_t" || t == "double") return 8;
    if (t == "uint32_t" || t == "int32_t" || t == "float") return 4;
    if (t == "uint16_t" || t == "int16_t") return 2;
    return 1;
  };
  const std::vector<M> msgs = {
      {0,
       "HEARTBEAT",
       {{"uint8_t", "type", 0},
        {"uint8_t", "autopilot", 0},
        {"uint8_t", "base_mode", 0},
        {"uint32_t", "custom_mode", 0},
        {"uint8_t", "system_status", 0},
        {"uint8_t", "mavlink_version", 0}},
       0},
      {2, "SYSTEM_TIME", {{"uint64_t", "time_unix_usec", 0}, {"uint32_t", "time_boot_ms", 0}}, 0},
      {31,
       "ATTITUDE_QUATERNION",
       {{"uint32_t", "time_boot_ms", 0},
        {"float", "q1", 0},
        {"float", "q2", 0},
        {"float", "q3", 0},
        {"float", "q4", 0},
        {"float", "rollspeed", 0},
        {"float", "pitchspeed", 0},
        {"float", "yawspeed", 0}},
       16},
      {42, "MISSION_CURRENT", {{"uint16_t", "seq", 0}}, 16},
      {32,
       "LOCAL_POSITION_NED",
       {{"uint32_t", "time_boot_ms", 0},
        {"float", "x", 0},
        {"float", "y", 0},
        {"float", "z", 0},
        {"float", "vx", 0},
        {"float", "vy", 0},
        {"float", "vz", 0}},
       0},
      {76,
       "COMMAND_LONG",
       {{"uint8_t", "target_system", 0},
        {"uint8_t", "target_component", 0},
        {"uint16_t", "command", 0},
        {"uint8_t", "confirmation", 0},
        {"float", "param1", 0},
        {"float", "param2", 0},
        {"float", "param3", 0},
        {"float", "param4", 0},
        {"float", "param5", 0},
        {"float", "param6", 0},
        {"float", "param7", 0}},
       0},
      {77, "COMMAND_ACK", {{"uint16_t", "command", 0}, {"uint8_t", "result", 0}}, 7},
      {84,
       "SET_POSITION_TARGET_LOCAL_NED",
       {{"uint32_t", "time_boot_ms", 0},
        {"uint8_t", "target_system", 0},
        {"uint8_t", "target_component", 0},
        {"uint8_t", "coordinate_frame", 0},
        {"uint16_t", "type_mask", 0},
        {"float", "x", 0},
        {"float", "y", 0},
        {"float", "z", 0},
        {"float", "vx", 0},
        {"float", "vy", 0},
        {"float", "vz", 0},
        {"float", "afx", 0},
        {"float", "afy", 0},
        {"float", "afz", 0},
        {"float", "yaw", 0},
        {"float", "yaw_rate", 0}},
       0},
      {111, "TIMESYNC", {{"int64_t", "tc1", 0}, {"int64_t", "ts1", 0}}, 2},
      {149,
       "LANDING_TARGET",
       {{"uint64_t", "time_usec", 0},
        {"uint8_t", "target_num", 0},
        {"uint8_t", "frame", 0},
        {"float", "angle_x", 0},
        {"float", "angle_y", 0},
        {"float", "distance", 0},
        {"float", "size_x", 0},
        {"float", "size_y", 0}},
       30},
      {245,
       "EXTENDED_SYS_STATE",
       {{"uint8_t", "vtol_state", 0}, {"uint8_t", "landed_state", 0}},
       0},
      {253, "STATUSTEXT", {{"uint8_t", "severity", 0}, {"char", "text", 50}}, 3},
      {331,
       "ODOMETRY",
       {{"uint64_t", "time_usec", 0},
        {"uint8_t", "frame_id", 0},
        {"uint8_t", "child_frame_id", 0},
        {"float", "x", 0},
        {"float", "y", 0},
        {"float", "z", 0},
        {"float", "q", 4},
        {"float", "vx", 0},
        {"float", "vy", 0},
        {"float", "vz", 0},
        {"float", "rollspeed", 0},
        {"float", "pitchspeed", 0},
        {"float", "yawspeed", 0},
        {"float", "pose_covariance", 21},
        {"float", "velocity_covariance", 21}},
       3},
  };
  ASSERT_EQ(mav::messages().size(), msgs.size());
  for (const M& m : msgs) {
    SCOPED_TRACE(m.name);
    std::vector<F> wire = m.base;
    std::stable_sort(wire.begin(), wire.end(),
                     [&](const F& a, const F& b) { return size_of(a.type) > size_of(b.type); });
    std::uint16_t crc = ref_crc(std::string(m.name) + " ", 0xFFFF);
    int base_len = 0;
    for (const F& f : wire) {
      crc = ref_crc(std::string(f.type) + " ", crc);
      crc = ref_crc(std::string(f.name) + " ", crc);
      if (f.array > 0) {
        const auto n = static_cast<std::uint8_t>(f.array);
        crc = ref_crc(&n, 1, crc);
      }
      base_len += size_of(f.type) * (f.array > 0 ? f.array : 1);
    }
    const auto extra = static_cast<std::uint8_t>((crc & 0xFF) ^ (crc >> 8));
    const mav::MessageInfo* info = mav::find_message(m.id);
    ASSERT_NE(info, nullptr);
    EXPECT_EQ(info->crc_extra, extra);
    EXPECT_EQ(info->base_len, base_len);
    EXPECT_EQ(info->len, base_len + m.ext_bytes);
    EXPECT_EQ(std::string_view(info->name), m.name);
  }
  EXPECT_EQ(mav::find_message(1), nullptr);
}

// node-mavlink script (run once, node 20):
//   const p = new MavLinkProtocolV2(1, 1); const hb = new minimal.Heartbeat();
//   hb.type = 2; hb.autopilot = 12; hb.baseMode = 81; hb.customMode = 0x12345678;
//   hb.systemStatus = 4; hb.mavlinkVersion = 3; p.serialize(hb, 7).toString('hex')
//   LANDING_TARGET: MavLinkProtocolV2(42, 191), seq 200, fields as ref_landing_target()
//   COMMAND_ACK: (1, 1), seq 3, command 400, result 0 (truncated to 2 bytes)
//   STATUSTEXT: (1, 191), seq 9, severity 6, text "alight ok" (truncated to 10 bytes)
TEST(MavlinkEncode, MatchesNodeMavlinkReferenceFrames) {
  EXPECT_EQ(enc(ref_heartbeat(), {7, 1, 1}), from_hex(kHeartbeatHex));
  EXPECT_EQ(enc(ref_landing_target(), {200, 42, 191}), from_hex(kLandingTargetHex));
  mav::CommandAck ack;
  ack.command = 400;
  EXPECT_EQ(enc(ack, {3, 1, 1}), from_hex(kCommandAckHex));
  mav::StatusText st;
  st.severity = 6;
  std::memcpy(st.text.data(), "alight ok", 9);
  EXPECT_EQ(enc(st, {9, 1, 191}), from_hex(kStatusTextHex));
}

TEST(MavlinkDecode, ParsesNodeMavlinkReferenceFrames) {
  Bytes in = from_hex(kHeartbeatHex);
  for (std::string_view h : {kLandingTargetHex, kCommandAckHex, kStatusTextHex}) {
    const Bytes b = from_hex(h);
    in.insert(in.end(), b.begin(), b.end());
  }
  mav::Parser p;
  const auto got = parse_all(p, in);
  ASSERT_EQ(got.size(), 4u);
  EXPECT_EQ(p.counters().frames_ok, 4u);
  EXPECT_EQ(got[0].header.seq, 7);
  EXPECT_EQ(decode_got<mav::Heartbeat>(got[0]), ref_heartbeat());
  EXPECT_EQ(got[1].header.sysid, 42);
  EXPECT_EQ(got[1].header.compid, 191);
  EXPECT_EQ(decode_got<mav::LandingTarget>(got[1]), ref_landing_target());
  const auto ack = decode_got<mav::CommandAck>(got[2]);
  EXPECT_EQ(ack.command, 400);
  EXPECT_EQ(ack.progress, 0);
  const auto st = decode_got<mav::StatusText>(got[3]);
  EXPECT_STREQ(st.text.data(), "alight ok");
  // A frame of another message is refused by a typed decode.
  mav::Frame f;
  f.msgid = got[0].msgid;
  f.payload = got[0].payload;
  mav::Odometry od;
  EXPECT_FALSE(mav::decode(f, &od));
}

TEST(MavlinkRoundTrip, EveryMessage) {
  const Sample s;
  mav::Parser p;
  const auto got = parse_all(p, s.all(40));
  expect_sample(got, s);
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].header.seq, 40 + i);
    EXPECT_TRUE(got[i].known);
    EXPECT_EQ(mav::find_message(got[i].msgid)->len, got[i].payload.size())
        << "no trailing zeros in the sample, so nothing is cut";
  }
  EXPECT_EQ(p.counters().frames_ok, kSampleFrames);
  EXPECT_EQ(p.buffered(), 0u);
  expect_accounted(p);
}

TEST(MavlinkTruncation, TrailingZerosDroppedAndRestored) {
  mav::CommandAck ack;  // extensions all zero: only command and result are sent
  ack.command = 22;
  ack.result = 1;
  Bytes b = enc(ack);
  EXPECT_EQ(b[1], 3);
  EXPECT_EQ(b.size(), mav::kHeaderLenV2 + 3 + mav::kCrcLen);

  mav::Heartbeat hb{};  // custom_mode's low byte only
  hb.custom_mode = 5;
  hb.mavlink_version = 0;
  EXPECT_EQ(enc(hb)[1], 1);
  hb.custom_mode = 0;  // all zero: the first byte is still sent
  EXPECT_EQ(enc(hb)[1], 1);

  mav::LandingTarget lt = ref_landing_target();  // cut inside the extensions, at q[0]
  lt.q = {1, 0, 0, 0};
  lt.type = 0;
  lt.position_valid = 0;
  const Bytes l = enc(lt);
  EXPECT_EQ(l[1], 46);  // 42 + the 4 bytes of q[0] = 1.0f (00 00 80 3f)

  mav::Parser p;
  Bytes in = b;
  in.insert(in.end(), l.begin(), l.end());
  const Bytes h = enc(hb);
  in.insert(in.end(), h.begin(), h.end());
  const auto got = parse_all(p, in);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(decode_got<mav::CommandAck>(got[0]), ack);
  EXPECT_EQ(decode_got<mav::LandingTarget>(got[1]), lt);
  EXPECT_EQ(decode_got<mav::Heartbeat>(got[2]), hb);

  // A payload longer than ours (a newer dialect's extensions) decodes; the extra is ignored.
  Bytes longer(mav::CommandAck::kLen + 4, 0xAA);
  mav::Frame f;
  f.msgid = mav::CommandAck::kId;
  f.payload = longer;
  mav::CommandAck a2;
  ASSERT_TRUE(mav::decode(f, &a2));
  EXPECT_EQ(a2.command, 0xAAAA);
  EXPECT_EQ(a2.target_component, 0xAA);
}

TEST(MavlinkParser, ByteAtATimeAndOddChunks) {
  const Sample s;
  const Bytes in = s.all();
  for (std::size_t chunk : {1u, 2u, 3u, 7u, 64u, 279u, 280u, 281u}) {
    SCOPED_TRACE(chunk);
    mav::Parser p;
    expect_sample(parse_all(p, in, chunk), s);
    expect_accounted(p);
    EXPECT_EQ(p.counters().garbage_bytes, 0u);
  }
}

TEST(MavlinkParser, FaultsInterleavedWithGoodFramesAreCountedAndSkipped) {
  const Sample s;
  const Bytes good = s.all();
  Bytes in;
  auto add = [&](const Bytes& b) { in.insert(in.end(), b.begin(), b.end()); };

  // 1. garbage with no start byte in it
  const Bytes garbage = {0x00, 0x55, 0xAA, 0x12, 0x34, 0xFF, 0x01};
  add(garbage);
  add(good);
  // 2. a bad CRC: the sample HEARTBEAT (no FD/FE inside) with one payload bit flipped
  Bytes bad = enc(s.hb);
  bad[12] ^= 0x01;
  ASSERT_EQ(std::count(bad.begin() + 1, bad.end(), 0xFD), 0);
  ASSERT_EQ(std::count(bad.begin() + 1, bad.end(), 0xFE), 0);
  add(bad);
  add(good);
  // 3. a v1 HEARTBEAT with a correct CRC, and a v1 frame of an id we do not know
  Bytes v1 = {0xFE, 9, 5, 1, 1, 0, 1, 0, 0, 0, 2, 3, 81, 4, 3};
  std::uint16_t c = ref_crc(v1.data() + 1, v1.size() - 1);
  const std::uint8_t extra = 50;
  c = ref_crc(&extra, 1, c);
  v1.push_back(static_cast<std::uint8_t>(c));
  v1.push_back(static_cast<std::uint8_t>(c >> 8));
  add(v1);
  add({0xFE, 2, 0, 1, 1, 200, 7, 7, 0x11, 0x22});
  add(good);
  // 4. a truncated frame: the ODOMETRY cut after 100 bytes, then the good frames
  const Bytes od = enc(s.od);
  add(Bytes(od.begin(), od.begin() + 100));
  add(good);
  // 5. a frame of an id not ours, and a signed one of ours
  const std::uint8_t raw[] = {1, 2, 3};
  Bytes unk(64);
  unk.resize(mav::encode_raw(12345, 0x42, raw, 3, {}, unk.data(), unk.size()));
  add(unk);
  Bytes sig = enc(s.lp);
  sig[2] = mav::kIncompatSigned;  // the flag is under the CRC: recompute it
  std::uint16_t cs = ref_crc(sig.data() + 1, sig.size() - 3);
  const std::uint8_t lp_extra = mav::LocalPositionNed::kCrcExtra;
  cs = ref_crc(&lp_extra, 1, cs);
  sig[sig.size() - 2] = static_cast<std::uint8_t>(cs);
  sig[sig.size() - 1] = static_cast<std::uint8_t>(cs >> 8);
  for (int i = 0; i < 13; ++i) sig.push_back(static_cast<std::uint8_t>(0x10 + i));
  add(sig);
  // 6. a stray FD with an unknown incompat flag, then good frames
  add({0xFD, 0x10, 0x80});
  add(good);

  for (std::size_t chunk : {0u, 1u, 5u}) {
    SCOPED_TRACE(chunk);
    mav::Parser p;
    const auto got = parse_all(p, in, chunk);
    constexpr std::size_t n = kSampleFrames;
    ASSERT_EQ(got.size(), 5 * n + 2u);
    for (std::size_t k = 0; k < 5; ++k) {
      const std::size_t at = k * n + (k == 4 ? 2 : 0);
      std::vector<Got> run(got.begin() + static_cast<long>(at),
                           got.begin() + static_cast<long>(at + n));
      expect_sample(run, s);
    }
    EXPECT_EQ(got[4 * n].msgid, 12345u);
    EXPECT_FALSE(got[4 * n].known);
    EXPECT_EQ(got[4 * n].payload, Bytes({1, 2, 3}));
    EXPECT_TRUE(got[4 * n + 1].is_signed);
    EXPECT_EQ(decode_got<mav::LocalPositionNed>(got[4 * n + 1]), s.lp);

    const auto& c = p.counters();
    EXPECT_EQ(c.frames_ok, 5 * n + 1u);
    EXPECT_EQ(c.unknown_msgid, 1u);
    EXPECT_EQ(c.unknown_resync, 0u);
    EXPECT_EQ(c.bad_crc, 1u);
    EXPECT_EQ(c.v1_frames, 2u);
    EXPECT_EQ(c.truncated, 1u);
    EXPECT_EQ(c.garbage_bytes, garbage.size() + 3u);
    EXPECT_EQ(c.bytes_rejected, bad.size() + 100u);
    EXPECT_EQ(p.buffered(), 0u);
    expect_accounted(p);
  }
}

TEST(MavlinkParser, RandomSoakNeverStallsAndAccountsForEveryByte) {
  std::mt19937 rng(20261218);
  Bytes noise(1 << 20);
  for (auto& b : noise) b = static_cast<std::uint8_t>(rng());
  // Start bytes are rare in uniform noise; make every 64th byte one so the framing paths
  // (header, length, CRC, resync) are the ones exercised.
  for (std::size_t i = 0; i < noise.size(); i += 64) noise[i] = (i & 64) ? 0xFD : 0xFE;

  mav::Parser p;
  const std::uint64_t allocs = alight::engine::alloc_total();
  std::size_t frames = 0;
  std::size_t i = 0;
  while (i < noise.size()) {
    const std::size_t n = std::min<std::size_t>(1 + rng() % 300, noise.size() - i);
    p.parse(noise.data() + i, n, [&](const mav::Frame& f) {
      ++frames;
      EXPECT_LE(f.payload.size(), mav::kMaxPayload);
    });
    i += n;
    ASSERT_LT(p.buffered(), mav::kMaxFrame);
  }
  EXPECT_EQ(alight::engine::alloc_total(), allocs) << "the parser allocated";
  const auto& c = p.counters();
  EXPECT_EQ(c.bytes_in, noise.size());
  EXPECT_EQ(frames, c.frames_ok + c.unknown_msgid);
  EXPECT_GT(c.garbage_bytes, 0u);
  EXPECT_GT(c.bad_crc + c.truncated, 0u);
  expect_accounted(p);

  // After the noise (and a reset of whatever half-frame it left) the link works again.
  p.reset();
  expect_accounted(p);
  const Sample s;
  expect_sample(parse_all(p, s.all()), s);
  expect_accounted(p);
}

// A stray start byte whose id is not ours cannot be CRC-checked; taken on its length it would
// swallow the good frames behind it. It is believed only when another frame starts right
// after it.
TEST(MavlinkParser, StrayStartByteOfAnUnknownIdDoesNotSwallowGoodFrames) {
  const Sample s;
  const Bytes good = s.all();
  // FD, len 200, flags 0/0, seq, sys, comp, msgid 0x00BEEF (not ours): a 212-byte "frame"
  // over the good ones.
  Bytes in = {0xFD, 200, 0, 0, 9, 9, 9, 0xEF, 0xBE, 0x00};
  in.insert(in.end(), good.begin(), good.end());
  // A real frame of an id not ours, then good frames: passed up, not resynced.
  const std::uint8_t raw[] = {5, 6, 7, 8};
  Bytes unk(64);
  unk.resize(mav::encode_raw(54321, 0x11, raw, 4, {}, unk.data(), unk.size()));
  in.insert(in.end(), unk.begin(), unk.end());
  in.insert(in.end(), good.begin(), good.end());
  // Last, an unknown frame at the very end: it waits for the byte after it.
  in.insert(in.end(), unk.begin(), unk.end());
  for (std::size_t chunk : {0u, 1u, 13u}) {
    SCOPED_TRACE(chunk);
    mav::Parser p;
    const auto got = parse_all(p, in, chunk);
    ASSERT_EQ(got.size(), 2 * kSampleFrames + 1);
    expect_sample(std::vector<Got>(got.begin(), got.begin() + kSampleFrames), s);
    EXPECT_EQ(got[kSampleFrames].msgid, 54321u);
    expect_sample(std::vector<Got>(got.begin() + kSampleFrames + 1, got.end()), s);
    const auto& c = p.counters();
    EXPECT_EQ(c.unknown_resync, 1u);
    EXPECT_EQ(c.unknown_msgid, 1u);
    EXPECT_EQ(c.garbage_bytes, 10u);  // the stray header, byte by byte
    EXPECT_EQ(p.buffered(), unk.size());
    expect_accounted(p);
    // The next byte, a start byte, lets it through.
    const Bytes next = {0xFD};
    const auto more = parse_all(p, next);
    ASSERT_EQ(more.size(), 1u);
    EXPECT_EQ(more[0].msgid, 54321u);
    expect_accounted(p);
  }
}

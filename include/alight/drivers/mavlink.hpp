// MAVLink v2 codec: our own, for the dozen common.xml messages alight talks to an autopilot
// with (Debian ships no generated headers, and we want a parser we can reason about).
//
// ==Wire== (MAVLink 2; all multi-byte values little-endian)
//   FD len incompat compat seq sysid compid msgid[3] payload[len] crc[2] (signature[13])
//   crc: CRC-16/MCRF4XX (X.25) over every byte after FD, then over the message's CRC_EXTRA.
//   signature: present when incompat & 0x01; passed up, not verified (no keys on board yet).
//   Payload fields sorted by element size, largest first (stable), extension fields after
//   them in declaration order. On send trailing zero bytes are cut (the first byte stays);
//   on receive a short payload is zero-extended, a longer one (a newer dialect) cut.
// ==Parser== any chunking; it resynchronises on every fault and never stalls:
//   garbage   bytes before a start byte (FD/FE), and a start byte whose incompat flags hold a
//             bit we do not know (the spec says drop such frames; a random FD is rejected so)
//   v1        FE frames, skipped whole and counted (CRC checked when the id is one of ours;
//             one of another id is believed as an unknown v2 frame is, below)
//   unknown   a v2 frame whose id is not ours: its CRC cannot be checked without its
//             CRC_EXTRA, so it is passed up raw (and counted) only when the byte after it is
//             a start byte, or the frame fills the buffer. Otherwise its start byte was noise
//             (a stray FD's random length would swallow up to 280 bytes of good frames):
//             that byte is garbage, counted in unknown_resync, and parsing goes on at the
//             next one. An unknown frame at the very end of the input waits for one more byte.
//   bad_crc   a frame of ours whose CRC fails and that holds no later start byte: dropped
//   truncated a failing frame that holds a later start byte: the frame was cut off (or
//             corrupted; the bytes cannot tell), so parsing restarts at that start byte and a
//             frame hidden inside is not lost
//   Accounting: bytes_in == garbage_bytes + bytes_framed + bytes_v1 + bytes_rejected
//   + buffered(), at every moment.
// ==Memory== the parser holds one 280-byte frame buffer: no allocation after construction,
//   no exceptions, no reads outside the caller's bytes or its buffer. A Frame's payload view
//   points into that buffer and is valid until the next feed() or poll().
// ==Thread safety== one parser per thread (per link); encode/decode are pure.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

namespace alight::drivers::mavlink {

inline constexpr std::uint8_t kStxV2 = 0xFD;
inline constexpr std::uint8_t kStxV1 = 0xFE;
inline constexpr std::uint8_t kIncompatSigned = 0x01;
inline constexpr std::size_t kHeaderLenV2 = 10;  // STX included
inline constexpr std::size_t kHeaderLenV1 = 6;
inline constexpr std::size_t kCrcLen = 2;
inline constexpr std::size_t kSignatureLen = 13;
inline constexpr std::size_t kMaxPayload = 255;
inline constexpr std::size_t kMaxFrame = kHeaderLenV2 + kMaxPayload + kCrcLen + kSignatureLen;

// CRC-16/MCRF4XX as MAVLink uses it (poly 0x1021 reflected, init 0xFFFF, no final xor).
std::uint16_t crc_x25(const std::uint8_t* data, std::size_t n, std::uint16_t crc = 0xFFFF);

struct Header {
  std::uint8_t seq = 0;
  std::uint8_t sysid = 1;
  std::uint8_t compid = 1;
  std::uint8_t compat_flags = 0;
  std::uint8_t incompat_flags = 0;  // encode() never signs: it always clears kIncompatSigned
};

// The messages (13, in id order). kLen counts every field, extensions included; kBaseLen the fields
// before <extensions/> (the MAVLink 1 length). CRC_EXTRA: see the table in
// drivers/mavlink/codec.cpp for where each was taken from and how it was checked.
struct Heartbeat {
  static constexpr std::uint32_t kId = 0;
  static constexpr std::uint8_t kCrcExtra = 50;
  static constexpr std::size_t kLen = 9, kBaseLen = 9;
  std::uint32_t custom_mode = 0;
  std::uint8_t type = 0, autopilot = 0, base_mode = 0, system_status = 0;
  std::uint8_t mavlink_version = 3;
  bool operator==(const Heartbeat&) const = default;
};

struct SystemTime {
  static constexpr std::uint32_t kId = 2;
  static constexpr std::uint8_t kCrcExtra = 137;
  static constexpr std::size_t kLen = 12, kBaseLen = 12;
  std::uint64_t time_unix_usec = 0;
  std::uint32_t time_boot_ms = 0;
  bool operator==(const SystemTime&) const = default;
};

struct AttitudeQuaternion {
  static constexpr std::uint32_t kId = 31;
  static constexpr std::uint8_t kCrcExtra = 246;
  static constexpr std::size_t kLen = 48, kBaseLen = 32;
  std::uint32_t time_boot_ms = 0;
  float q1 = 1, q2 = 0, q3 = 0, q4 = 0;  // w, x, y, z
  float rollspeed = 0, pitchspeed = 0, yawspeed = 0;
  std::array<float, 4> repr_offset_q{};  // extension
  bool operator==(const AttitudeQuaternion&) const = default;
};

struct MissionCurrent {
  static constexpr std::uint32_t kId = 42;
  static constexpr std::uint8_t kCrcExtra = 28;
  static constexpr std::size_t kLen = 18, kBaseLen = 2;
  std::uint16_t seq = 0;
  std::uint16_t total = 0;                           // extensions from here
  std::uint8_t mission_state = 0, mission_mode = 0;  // MISSION_STATE (5 = complete)
  std::uint32_t mission_id = 0, fence_id = 0, rally_points_id = 0;
  bool operator==(const MissionCurrent&) const = default;
};

struct LocalPositionNed {
  static constexpr std::uint32_t kId = 32;
  static constexpr std::uint8_t kCrcExtra = 185;
  static constexpr std::size_t kLen = 28, kBaseLen = 28;
  std::uint32_t time_boot_ms = 0;
  float x = 0, y = 0, z = 0, vx = 0, vy = 0, vz = 0;
  bool operator==(const LocalPositionNed&) const = default;
};

struct CommandLong {
  static constexpr std::uint32_t kId = 76;
  static constexpr std::uint8_t kCrcExtra = 152;
  static constexpr std::size_t kLen = 33, kBaseLen = 33;
  std::array<float, 7> param{};  // param1..param7
  std::uint16_t command = 0;
  std::uint8_t target_system = 0, target_component = 0, confirmation = 0;
  bool operator==(const CommandLong&) const = default;
};

struct CommandAck {
  static constexpr std::uint32_t kId = 77;
  static constexpr std::uint8_t kCrcExtra = 143;
  static constexpr std::size_t kLen = 10, kBaseLen = 3;
  std::uint16_t command = 0;
  std::uint8_t result = 0;
  std::uint8_t progress = 0;  // extensions from here
  std::int32_t result_param2 = 0;
  std::uint8_t target_system = 0, target_component = 0;
  bool operator==(const CommandAck&) const = default;
};

struct SetPositionTargetLocalNed {
  static constexpr std::uint32_t kId = 84;
  static constexpr std::uint8_t kCrcExtra = 143;
  static constexpr std::size_t kLen = 53, kBaseLen = 53;
  std::uint32_t time_boot_ms = 0;
  float x = 0, y = 0, z = 0, vx = 0, vy = 0, vz = 0, afx = 0, afy = 0, afz = 0;
  float yaw = 0, yaw_rate = 0;
  std::uint16_t type_mask = 0;
  std::uint8_t target_system = 0, target_component = 0, coordinate_frame = 0;
  bool operator==(const SetPositionTargetLocalNed&) const = default;
};

struct Timesync {
  static constexpr std::uint32_t kId = 111;
  static constexpr std::uint8_t kCrcExtra = 34;
  static constexpr std::size_t kLen = 18, kBaseLen = 16;
  std::int64_t tc1 = 0, ts1 = 0;
  std::uint8_t target_system = 0, target_component = 0;  // extensions
  bool operator==(const Timesync&) const = default;
};

struct LandingTarget {
  static constexpr std::uint32_t kId = 149;
  static constexpr std::uint8_t kCrcExtra = 200;
  static constexpr std::size_t kLen = 60, kBaseLen = 30;
  std::uint64_t time_usec = 0;
  float angle_x = 0, angle_y = 0, distance = 0, size_x = 0, size_y = 0;
  std::uint8_t target_num = 0, frame = 0;
  float x = 0, y = 0, z = 0;  // extensions from here
  std::array<float, 4> q{};
  std::uint8_t type = 0, position_valid = 0;
  bool operator==(const LandingTarget&) const = default;
};

struct ExtendedSysState {
  static constexpr std::uint32_t kId = 245;
  static constexpr std::uint8_t kCrcExtra = 130;
  static constexpr std::size_t kLen = 2, kBaseLen = 2;
  std::uint8_t vtol_state = 0, landed_state = 0;  // MAV_LANDED_STATE (1 = on the ground)
  bool operator==(const ExtendedSysState&) const = default;
};

struct StatusText {
  static constexpr std::uint32_t kId = 253;
  static constexpr std::uint8_t kCrcExtra = 83;
  static constexpr std::size_t kLen = 54, kBaseLen = 51;
  std::uint8_t severity = 0;
  std::array<char, 50> text{};  // NUL-terminated only when shorter than 50
  std::uint16_t id = 0;         // extensions
  std::uint8_t chunk_seq = 0;
  bool operator==(const StatusText&) const = default;
};

struct Odometry {
  static constexpr std::uint32_t kId = 331;
  static constexpr std::uint8_t kCrcExtra = 91;
  static constexpr std::size_t kLen = 233, kBaseLen = 230;
  std::uint64_t time_usec = 0;
  float x = 0, y = 0, z = 0;
  std::array<float, 4> q{1, 0, 0, 0};
  float vx = 0, vy = 0, vz = 0, rollspeed = 0, pitchspeed = 0, yawspeed = 0;
  std::array<float, 21> pose_covariance{};
  std::array<float, 21> velocity_covariance{};
  std::uint8_t frame_id = 0, child_frame_id = 0;
  std::uint8_t reset_counter = 0, estimator_type = 0;  // extensions
  std::int8_t quality = 0;
  bool operator==(const Odometry&) const = default;
};

// id -> CRC_EXTRA and lengths for the messages above; nullptr for any other id.
struct MessageInfo {
  std::uint32_t id;
  std::uint8_t crc_extra;
  std::uint8_t len;
  std::uint8_t base_len;
  const char* name;
};
const MessageInfo* find_message(std::uint32_t msgid);
std::span<const MessageInfo> messages();

// Writes one v2 frame (payload truncated) into out; returns its size, or 0 when cap is short.
std::size_t encode(const Heartbeat& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const SystemTime& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const AttitudeQuaternion& m, const Header& h, std::uint8_t* out,
                   std::size_t cap);
std::size_t encode(const MissionCurrent& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const LocalPositionNed& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const CommandLong& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const CommandAck& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const SetPositionTargetLocalNed& m, const Header& h, std::uint8_t* out,
                   std::size_t cap);
std::size_t encode(const Timesync& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const LandingTarget& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const ExtendedSysState& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const StatusText& m, const Header& h, std::uint8_t* out, std::size_t cap);
std::size_t encode(const Odometry& m, const Header& h, std::uint8_t* out, std::size_t cap);

// Frames any serialised payload (at most 255 bytes; trailing zeros cut) with the given id and
// CRC_EXTRA: for ids we do not model, and for tests.
std::size_t encode_raw(std::uint32_t msgid, std::uint8_t crc_extra, const std::uint8_t* payload,
                       std::size_t len, const Header& h, std::uint8_t* out, std::size_t cap);

// One complete v2 frame, as the parser yields it.
struct Frame {
  Header header;
  std::uint32_t msgid = 0;
  std::span<const std::uint8_t> payload;    // as on the wire (possibly truncated)
  std::span<const std::uint8_t> signature;  // empty unless incompat & kIncompatSigned
  bool known = false;                       // one of ours, CRC checked
};

// Typed decode: false (and *out untouched) when the frame holds another message.
bool decode(const Frame& f, Heartbeat* out);
bool decode(const Frame& f, SystemTime* out);
bool decode(const Frame& f, AttitudeQuaternion* out);
bool decode(const Frame& f, MissionCurrent* out);
bool decode(const Frame& f, LocalPositionNed* out);
bool decode(const Frame& f, CommandLong* out);
bool decode(const Frame& f, CommandAck* out);
bool decode(const Frame& f, SetPositionTargetLocalNed* out);
bool decode(const Frame& f, Timesync* out);
bool decode(const Frame& f, LandingTarget* out);
bool decode(const Frame& f, ExtendedSysState* out);
bool decode(const Frame& f, StatusText* out);
bool decode(const Frame& f, Odometry* out);

class Parser {
 public:
  struct Counters {
    std::uint64_t frames_ok = 0;       // ours, CRC good
    std::uint64_t unknown_msgid = 0;   // v2, not ours, passed up raw
    std::uint64_t unknown_resync = 0;  // v2, not ours, not followed by a start byte: noise
    std::uint64_t bad_crc = 0;
    std::uint64_t truncated = 0;
    std::uint64_t v1_frames = 0;
    std::uint64_t garbage_bytes = 0;
    std::uint64_t bytes_in = 0;
    std::uint64_t bytes_framed = 0;    // in frames passed up (ok + unknown)
    std::uint64_t bytes_v1 = 0;        // in skipped v1 frames
    std::uint64_t bytes_rejected = 0;  // in bad-CRC frames and truncated prefixes
  };

  // Takes as many bytes as the buffer has room for and returns that count (0 only when n is 0
  // or frames are waiting: poll() them first). Then call poll() until it returns false.
  std::size_t feed(const std::uint8_t* data, std::size_t n);
  // Yields the next complete frame in the buffered bytes, if there is one.
  bool poll(Frame* out);

  // feed() + poll() over all n bytes, calling on_frame(const Frame&) for each frame.
  template <class F>
  void parse(const std::uint8_t* data, std::size_t n, F&& on_frame) {
    Frame f;
    while (poll(&f)) on_frame(f);
    while (n > 0) {
      const std::size_t k = feed(data, n);
      data += k;
      n -= k;
      while (poll(&f)) on_frame(f);
    }
  }

  const Counters& counters() const { return c_; }
  // Bytes held and not yet accounted for (a frame just yielded is already counted).
  std::size_t buffered() const { return n_ - pending_; }
  // Forgets buffered bytes (counted as garbage) and keeps the counters.
  void reset();

 private:
  void consume(std::size_t k);

  std::array<std::uint8_t, kMaxFrame> buf_{};
  std::size_t n_ = 0;        // bytes in buf_
  std::size_t pending_ = 0;  // bytes of the frame last yielded, dropped on the next call
  Counters c_;
};

}  // namespace alight::drivers::mavlink

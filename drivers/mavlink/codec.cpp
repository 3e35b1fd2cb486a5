// MAVLink v2 encode, decode and the incremental parser (include/alight/drivers/mavlink.hpp).
#include <algorithm>
#include <bit>
#include <cstring>
#include <type_traits>

#include "alight/drivers/mavlink.hpp"

namespace alight::drivers::mavlink {

namespace {

// CRC_EXTRA and lengths. Sources, checked against each other:
//  (a) the MAVLINK_MESSAGE_CRCS table of a generated common.h (the pymavlink C generator's
//      output), as quoted in a public repository found with the code search ("{0, 50, 9, 9,
//      ...}, {31, 246, 32, 48, ...}, {331, 91, 230, 233, ...}": id, CRC_EXTRA, min len, len);
//  (b) npm mavlink-mappings (node-mavlink 2.3.0), common.js / minimal.js MAGIC_NUMBER;
//  (c) recomputed from common.xml's field lists with mavgen's rule (X.25 over "NAME ", then
//      per base field in wire order "type " "name " and the array length byte; extra =
//      low ^ high): test/drivers/test_mavlink.cpp, MavlinkCrcExtra, does this for every entry.
// All three agree for all of them. Lengths match (a) and (b)'s field offsets. (MISSION_CURRENT
// and EXTENDED_SYS_STATE, added with the autopilot link, were checked against (b) and (c).)
constexpr std::array<MessageInfo, 13> kMessages{{
    {Heartbeat::kId, Heartbeat::kCrcExtra, 9, 9, "HEARTBEAT"},
    {SystemTime::kId, SystemTime::kCrcExtra, 12, 12, "SYSTEM_TIME"},
    {AttitudeQuaternion::kId, AttitudeQuaternion::kCrcExtra, 48, 32, "ATTITUDE_QUATERNION"},
    {MissionCurrent::kId, MissionCurrent::kCrcExtra, 18, 2, "MISSION_CURRENT"},
    {LocalPositionNed::kId, LocalPositionNed::kCrcExtra, 28, 28, "LOCAL_POSITION_NED"},
    {CommandLong::kId, CommandLong::kCrcExtra, 33, 33, "COMMAND_LONG"},
    {CommandAck::kId, CommandAck::kCrcExtra, 10, 3, "COMMAND_ACK"},
    {SetPositionTargetLocalNed::kId, SetPositionTargetLocalNed::kCrcExtra, 53, 53,
     "SET_POSITION_TARGET_LOCAL_NED"},
    {Timesync::kId, Timesync::kCrcExtra, 18, 16, "TIMESYNC"},
    {LandingTarget::kId, LandingTarget::kCrcExtra, 60, 30, "LANDING_TARGET"},
    {ExtendedSysState::kId, ExtendedSysState::kCrcExtra, 2, 2, "EXTENDED_SYS_STATE"},
    {StatusText::kId, StatusText::kCrcExtra, 54, 51, "STATUSTEXT"},
    {Odometry::kId, Odometry::kCrcExtra, 233, 230, "ODOMETRY"},
}};

// Little-endian field writer / reader over a full-length payload; the byte shifts keep the
// wire order independent of the host's.
class Writer {
 public:
  explicit Writer(std::uint8_t* p) : p_(p) {}
  template <class T>
  void put(T v) {
    using U = std::make_unsigned_t<
        std::conditional_t<std::is_floating_point_v<T>,
                           std::conditional_t<sizeof(T) == 4, std::int32_t, std::int64_t>, T>>;
    U u;
    if constexpr (std::is_floating_point_v<T>) {
      u = std::bit_cast<U>(v);
    } else {
      u = static_cast<U>(v);
    }
    for (std::size_t i = 0; i < sizeof(T); ++i)
      p_[off_++] = static_cast<std::uint8_t>(u >> (8 * i));
  }
  template <class T, std::size_t N>
  void put(const std::array<T, N>& a) {
    for (const T& v : a) put(v);
  }
  std::size_t size() const { return off_; }

 private:
  std::uint8_t* p_;
  std::size_t off_ = 0;
};

class Reader {
 public:
  explicit Reader(const std::uint8_t* p) : p_(p) {}
  template <class T>
  void get(T* v) {
    using U = std::make_unsigned_t<
        std::conditional_t<std::is_floating_point_v<T>,
                           std::conditional_t<sizeof(T) == 4, std::int32_t, std::int64_t>, T>>;
    U u = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) u |= static_cast<U>(U{p_[off_++]} << (8 * i));
    if constexpr (std::is_floating_point_v<T>) {
      *v = std::bit_cast<T>(u);
    } else {
      *v = static_cast<T>(u);
    }
  }
  template <class T, std::size_t N>
  void get(std::array<T, N>* a) {
    for (T& v : *a) get(&v);
  }
  std::size_t size() const { return off_; }

 private:
  const std::uint8_t* p_;
  std::size_t off_ = 0;
};

// One field list per message, in wire order, shared by encode and decode so that the two
// cannot disagree. `io` is a Writer (m const) or a Reader (m mutable).
#define ALIGHT_MAV_IO(x)  \
  if constexpr (kWrite) { \
    io.put(m.x);          \
  } else {                \
    io.get(&m.x);         \
  }

template <bool kWrite, class IO, class M>
void heartbeat_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(custom_mode)
  ALIGHT_MAV_IO(type)
  ALIGHT_MAV_IO(autopilot)
  ALIGHT_MAV_IO(base_mode)
  ALIGHT_MAV_IO(system_status)
  ALIGHT_MAV_IO(mavlink_version)
}

template <bool kWrite, class IO, class M>
void system_time_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(time_unix_usec)
  ALIGHT_MAV_IO(time_boot_ms)
}

template <bool kWrite, class IO, class M>
void attitude_quaternion_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(time_boot_ms)
  ALIGHT_MAV_IO(q1)
  ALIGHT_MAV_IO(q2)
  ALIGHT_MAV_IO(q3)
  ALIGHT_MAV_IO(q4)
  ALIGHT_MAV_IO(rollspeed)
  ALIGHT_MAV_IO(pitchspeed)
  ALIGHT_MAV_IO(yawspeed)
  ALIGHT_MAV_IO(repr_offset_q)
}

template <bool kWrite, class IO, class M>
void mission_current_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(seq)
  ALIGHT_MAV_IO(total)
  ALIGHT_MAV_IO(mission_state)
  ALIGHT_MAV_IO(mission_mode)
  ALIGHT_MAV_IO(mission_id)
  ALIGHT_MAV_IO(fence_id)
  ALIGHT_MAV_IO(rally_points_id)
}

template <bool kWrite, class IO, class M>
void extended_sys_state_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(vtol_state)
  ALIGHT_MAV_IO(landed_state)
}

template <bool kWrite, class IO, class M>
void local_position_ned_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(time_boot_ms)
  ALIGHT_MAV_IO(x)
  ALIGHT_MAV_IO(y)
  ALIGHT_MAV_IO(z)
  ALIGHT_MAV_IO(vx)
  ALIGHT_MAV_IO(vy)
  ALIGHT_MAV_IO(vz)
}

template <bool kWrite, class IO, class M>
void command_long_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(param)
  ALIGHT_MAV_IO(command)
  ALIGHT_MAV_IO(target_system)
  ALIGHT_MAV_IO(target_component)
  ALIGHT_MAV_IO(confirmation)
}

template <bool kWrite, class IO, class M>
void command_ack_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(command)
  ALIGHT_MAV_IO(result)
  ALIGHT_MAV_IO(progress)
  ALIGHT_MAV_IO(result_param2)
  ALIGHT_MAV_IO(target_system)
  ALIGHT_MAV_IO(target_component)
}

template <bool kWrite, class IO, class M>
void set_position_target_local_ned_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(time_boot_ms)
  ALIGHT_MAV_IO(x)
  ALIGHT_MAV_IO(y)
  ALIGHT_MAV_IO(z)
  ALIGHT_MAV_IO(vx)
  ALIGHT_MAV_IO(vy)
  ALIGHT_MAV_IO(vz)
  ALIGHT_MAV_IO(afx)
  ALIGHT_MAV_IO(afy)
  ALIGHT_MAV_IO(afz)
  ALIGHT_MAV_IO(yaw)
  ALIGHT_MAV_IO(yaw_rate)
  ALIGHT_MAV_IO(type_mask)
  ALIGHT_MAV_IO(target_system)
  ALIGHT_MAV_IO(target_component)
  ALIGHT_MAV_IO(coordinate_frame)
}

template <bool kWrite, class IO, class M>
void timesync_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(tc1)
  ALIGHT_MAV_IO(ts1)
  ALIGHT_MAV_IO(target_system)
  ALIGHT_MAV_IO(target_component)
}

template <bool kWrite, class IO, class M>
void landing_target_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(time_usec)
  ALIGHT_MAV_IO(angle_x)
  ALIGHT_MAV_IO(angle_y)
  ALIGHT_MAV_IO(distance)
  ALIGHT_MAV_IO(size_x)
  ALIGHT_MAV_IO(size_y)
  ALIGHT_MAV_IO(target_num)
  ALIGHT_MAV_IO(frame)
  ALIGHT_MAV_IO(x)
  ALIGHT_MAV_IO(y)
  ALIGHT_MAV_IO(z)
  ALIGHT_MAV_IO(q)
  ALIGHT_MAV_IO(type)
  ALIGHT_MAV_IO(position_valid)
}

template <bool kWrite, class IO, class M>
void status_text_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(severity)
  ALIGHT_MAV_IO(text)
  ALIGHT_MAV_IO(id)
  ALIGHT_MAV_IO(chunk_seq)
}

template <bool kWrite, class IO, class M>
void odometry_fields(IO& io, M& m) {
  ALIGHT_MAV_IO(time_usec)
  ALIGHT_MAV_IO(x)
  ALIGHT_MAV_IO(y)
  ALIGHT_MAV_IO(z)
  ALIGHT_MAV_IO(q)
  ALIGHT_MAV_IO(vx)
  ALIGHT_MAV_IO(vy)
  ALIGHT_MAV_IO(vz)
  ALIGHT_MAV_IO(rollspeed)
  ALIGHT_MAV_IO(pitchspeed)
  ALIGHT_MAV_IO(yawspeed)
  ALIGHT_MAV_IO(pose_covariance)
  ALIGHT_MAV_IO(velocity_covariance)
  ALIGHT_MAV_IO(frame_id)
  ALIGHT_MAV_IO(child_frame_id)
  ALIGHT_MAV_IO(reset_counter)
  ALIGHT_MAV_IO(estimator_type)
  ALIGHT_MAV_IO(quality)
}

#undef ALIGHT_MAV_IO

template <class M, class Fields>
std::size_t encode_msg(const M& m, const Header& h, std::uint8_t* out, std::size_t cap,
                       Fields fields) {
  std::array<std::uint8_t, M::kLen> payload{};
  Writer w(payload.data());
  fields(w, m);
  if (w.size() != M::kLen) return 0;  // a field list out of step with kLen: caught by tests
  return encode_raw(M::kId, M::kCrcExtra, payload.data(), payload.size(), h, out, cap);
}

template <class M, class Fields>
bool decode_msg(const Frame& f, M* out, Fields fields) {
  if (f.msgid != M::kId || out == nullptr) return false;
  // Zero-extend a truncated payload; ignore bytes of extensions newer than ours.
  std::array<std::uint8_t, M::kLen> payload{};
  const std::size_t n = std::min(f.payload.size(), payload.size());
  if (n > 0) std::memcpy(payload.data(), f.payload.data(), n);
  Reader r(payload.data());
  M m;
  fields(r, m);
  *out = m;
  return true;
}

}  // namespace

std::uint16_t crc_x25(const std::uint8_t* data, std::size_t n, std::uint16_t crc) {
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t t = static_cast<std::uint8_t>(data[i] ^ (crc & 0xFF));
    t = static_cast<std::uint8_t>(t ^ (t << 4));
    crc = static_cast<std::uint16_t>((crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4));
  }
  return crc;
}

const MessageInfo* find_message(std::uint32_t msgid) {
  for (const MessageInfo& m : kMessages) {
    if (m.id == msgid) return &m;
  }
  return nullptr;
}

std::span<const MessageInfo> messages() {
  return kMessages;
}

std::size_t encode_raw(std::uint32_t msgid, std::uint8_t crc_extra, const std::uint8_t* payload,
                       std::size_t len, const Header& h, std::uint8_t* out, std::size_t cap) {
  if (len > kMaxPayload || msgid > 0xFFFFFF || out == nullptr) return 0;
  // MAVLink 2 truncation: trailing zeros are not sent, but the first byte always is.
  while (len > 1 && payload[len - 1] == 0) --len;
  const std::size_t total = kHeaderLenV2 + len + kCrcLen;
  if (cap < total) return 0;
  out[0] = kStxV2;
  out[1] = static_cast<std::uint8_t>(len);
  out[2] = static_cast<std::uint8_t>(h.incompat_flags & ~kIncompatSigned);
  out[3] = h.compat_flags;
  out[4] = h.seq;
  out[5] = h.sysid;
  out[6] = h.compid;
  out[7] = static_cast<std::uint8_t>(msgid);
  out[8] = static_cast<std::uint8_t>(msgid >> 8);
  out[9] = static_cast<std::uint8_t>(msgid >> 16);
  if (len > 0) std::memcpy(out + kHeaderLenV2, payload, len);
  std::uint16_t crc = crc_x25(out + 1, kHeaderLenV2 - 1 + len);
  crc = crc_x25(&crc_extra, 1, crc);
  out[kHeaderLenV2 + len] = static_cast<std::uint8_t>(crc);
  out[kHeaderLenV2 + len + 1] = static_cast<std::uint8_t>(crc >> 8);
  return total;
}

#define ALIGHT_MAV_CODEC(Msg, list)                                                       \
  std::size_t encode(const Msg& m, const Header& h, std::uint8_t* out, std::size_t cap) { \
    return encode_msg(m, h, out, cap, [](Writer& w, const Msg& x) { list<true>(w, x); }); \
  }                                                                                       \
  bool decode(const Frame& f, Msg* out) {                                                 \
    return decode_msg(f, out, [](Reader& r, Msg& x) { list<false>(r, x); });              \
  }

ALIGHT_MAV_CODEC(Heartbeat, heartbeat_fields)
ALIGHT_MAV_CODEC(SystemTime, system_time_fields)
ALIGHT_MAV_CODEC(AttitudeQuaternion, attitude_quaternion_fields)
ALIGHT_MAV_CODEC(MissionCurrent, mission_current_fields)
ALIGHT_MAV_CODEC(LocalPositionNed, local_position_ned_fields)
ALIGHT_MAV_CODEC(CommandLong, command_long_fields)
ALIGHT_MAV_CODEC(CommandAck, command_ack_fields)
ALIGHT_MAV_CODEC(SetPositionTargetLocalNed, set_position_target_local_ned_fields)
ALIGHT_MAV_CODEC(Timesync, timesync_fields)
ALIGHT_MAV_CODEC(LandingTarget, landing_target_fields)
ALIGHT_MAV_CODEC(ExtendedSysState, extended_sys_state_fields)
ALIGHT_MAV_CODEC(StatusText, status_text_fields)
ALIGHT_MAV_CODEC(Odometry, odometry_fields)

#undef ALIGHT_MAV_CODEC

// ---- Parser ----

void Parser::consume(std::size_t k) {
  k = std::min(k, n_);
  if (k == 0) return;
  std::memmove(buf_.data(), buf_.data() + k, n_ - k);
  n_ -= k;
}

std::size_t Parser::feed(const std::uint8_t* data, std::size_t n) {
  if (data == nullptr || n == 0) return 0;
  consume(pending_);
  pending_ = 0;
  const std::size_t k = std::min(n, buf_.size() - n_);
  std::memcpy(buf_.data() + n_, data, k);
  n_ += k;
  c_.bytes_in += k;
  return k;
}

void Parser::reset() {
  consume(pending_);
  pending_ = 0;
  c_.garbage_bytes += n_;
  n_ = 0;
}

bool Parser::poll(Frame* out) {
  consume(pending_);
  pending_ = 0;
  // Each pass either yields a frame, drops at least one byte, or returns for more input; so
  // a full buffer (which always holds a complete frame's worth) can never stall.
  while (n_ > 0) {
    const std::uint8_t stx = buf_[0];
    if (stx != kStxV2 && stx != kStxV1) {
      std::size_t k = 1;
      while (k < n_ && buf_[k] != kStxV2 && buf_[k] != kStxV1) ++k;
      c_.garbage_bytes += k;
      consume(k);
      continue;
    }
    const bool v2 = stx == kStxV2;
    const std::size_t hdr = v2 ? kHeaderLenV2 : kHeaderLenV1;
    if (n_ < hdr) return false;
    if (v2 && (buf_[2] & ~kIncompatSigned) != 0) {
      // A flag we do not understand: the spec says drop; here it is almost always a stray FD.
      c_.garbage_bytes += 1;
      consume(1);
      continue;
    }
    const std::size_t len = buf_[1];
    const bool is_signed = v2 && (buf_[2] & kIncompatSigned) != 0;
    const std::size_t total = hdr + len + kCrcLen + (is_signed ? kSignatureLen : 0);
    if (n_ < total) return false;

    const std::uint32_t msgid = v2 ? (std::uint32_t{buf_[7]} | (std::uint32_t{buf_[8]} << 8) |
                                      (std::uint32_t{buf_[9]} << 16))
                                   : std::uint32_t{buf_[5]};
    const MessageInfo* info = find_message(msgid);
    bool crc_ok = true;  // unknown ids cannot be checked: accepted on the length alone
    if (info != nullptr) {
      std::uint16_t crc = crc_x25(buf_.data() + 1, hdr - 1 + len);
      crc = crc_x25(&info->crc_extra, 1, crc);
      const std::uint16_t got =
          static_cast<std::uint16_t>(buf_[hdr + len] | (buf_[hdr + len + 1] << 8));
      crc_ok = crc == got;
    }
    if (!crc_ok) {
      // Cut off by a later frame, or corrupted: restart at the next start byte inside it, so
      // a good frame that begins there is still found.
      std::size_t k = 1;
      while (k < total && buf_[k] != kStxV2 && buf_[k] != kStxV1) ++k;
      if (k < total) {
        ++c_.truncated;
      } else {
        ++c_.bad_crc;
      }
      c_.bytes_rejected += k;
      consume(k);
      continue;
    }
    if (info == nullptr && total < buf_.size()) {
      // Unchecked: believe the length only if another frame starts right after it.
      if (n_ == total) return false;  // one more byte decides
      if (buf_[total] != kStxV2 && buf_[total] != kStxV1) {
        ++c_.unknown_resync;
        c_.garbage_bytes += 1;
        consume(1);
        continue;
      }
    }
    if (!v2) {
      ++c_.v1_frames;
      c_.bytes_v1 += total;
      consume(total);
      continue;
    }
    if (info != nullptr) {
      ++c_.frames_ok;
    } else {
      ++c_.unknown_msgid;
    }
    c_.bytes_framed += total;
    pending_ = total;
    if (out != nullptr) {
      out->header.incompat_flags = buf_[2];
      out->header.compat_flags = buf_[3];
      out->header.seq = buf_[4];
      out->header.sysid = buf_[5];
      out->header.compid = buf_[6];
      out->msgid = msgid;
      out->payload = std::span<const std::uint8_t>(buf_.data() + hdr, len);
      out->signature = is_signed ? std::span<const std::uint8_t>(buf_.data() + hdr + len + kCrcLen,
                                                                 kSignatureLen)
                                 : std::span<const std::uint8_t>();
      out->known = info != nullptr;
    }
    return true;
  }
  return false;
}

}  // namespace alight::drivers::mavlink

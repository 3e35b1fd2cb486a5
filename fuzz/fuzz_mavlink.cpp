// libFuzzer target for the MAVLink parser: any byte string, cut into any chunks, must give
// frames that decode, counters that account for every byte, and never a crash, a sanitizer
// report or a stall. Built and run by tools/fuzz.sh.
#include <cstddef>
#include <cstdint>

#include "alight/drivers/mavlink.hpp"

namespace mav = alight::drivers::mavlink;

namespace {

template <class M>
void try_decode(const mav::Frame& f) {
  M m;
  const bool ok = mav::decode(f, &m);
  if (ok != (f.msgid == M::kId)) __builtin_trap();
  if (ok) {
    // Re-encoding what was decoded must give a frame that decodes to the same message.
    std::uint8_t out[mav::kMaxFrame];
    const std::size_t n = mav::encode(m, f.header, out, sizeof out);
    if (n == 0) __builtin_trap();
    mav::Parser p;
    bool seen = false;
    p.parse(out, n, [&](const mav::Frame& g) {
      M back;
      if (!mav::decode(g, &back)) __builtin_trap();
      // Bitwise, not ==: a NaN decoded from the fuzz input must survive the trip too.
      std::uint8_t again[mav::kMaxFrame];
      const std::size_t n2 = mav::encode(back, g.header, again, sizeof again);
      if (n2 != n) __builtin_trap();
      for (std::size_t i = 0; i < n; ++i) {
        if (again[i] != out[i]) __builtin_trap();
      }
      seen = true;
    });
    if (!seen) __builtin_trap();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  // The first byte picks the chunk size, so chunk boundaries land everywhere.
  const std::size_t chunk = 1 + data[0] % 64;
  ++data;
  --size;
  mav::Parser p;
  std::uint64_t frames = 0;
  for (std::size_t i = 0; i < size; i += chunk) {
    const std::size_t n = size - i < chunk ? size - i : chunk;
    p.parse(data + i, n, [&](const mav::Frame& f) {
      ++frames;
      if (f.payload.size() > mav::kMaxPayload) __builtin_trap();
      try_decode<mav::Heartbeat>(f);
      try_decode<mav::SystemTime>(f);
      try_decode<mav::AttitudeQuaternion>(f);
      try_decode<mav::MissionCurrent>(f);
      try_decode<mav::LocalPositionNed>(f);
      try_decode<mav::CommandLong>(f);
      try_decode<mav::CommandAck>(f);
      try_decode<mav::SetPositionTargetLocalNed>(f);
      try_decode<mav::Timesync>(f);
      try_decode<mav::LandingTarget>(f);
      try_decode<mav::ExtendedSysState>(f);
      try_decode<mav::StatusText>(f);
      try_decode<mav::Odometry>(f);
    });
    if (p.buffered() >= mav::kMaxFrame) __builtin_trap();
  }
  const auto& c = p.counters();
  if (frames != c.frames_ok + c.unknown_msgid) __builtin_trap();
  if (c.bytes_in != size) __builtin_trap();
  if (c.bytes_in != c.garbage_bytes + c.bytes_framed + c.bytes_v1 + c.bytes_rejected + p.buffered())
    __builtin_trap();
  return 0;
}

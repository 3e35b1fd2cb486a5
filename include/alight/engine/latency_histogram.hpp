// LatencyHistogram: a fixed-memory log-linear histogram of nanosecond durations.
//
// Datasheet
//   Input       record(duration_ns): one duration in integer nanoseconds. Negative durations
//               (a clock that stepped back) count as 0; durations above kMaxTrackableNs
//               (~2.4 h) land in the last bucket, while min/max stay exact.
//   Output      count(), min_ns(), max_ns(), mean_ns(), percentile(q) with q in [0, 1],
//               p50_ns()/p90_ns()/p99_ns().
//   Accuracy    values 0..63 ns are exact. Above that every power of two is split into
//               kSubBuckets = 64 equal buckets, so a bucket's width is at most 1/64 of its lower
//               edge. percentile() returns the bucket midpoint clamped to [min, max], within
//               kMaxRelativeError = 1/128 (0.8%) of the exact nearest-rank percentile.
//   Memory      kBucketCount (2432) 64-bit counters = 19 KiB inline, no heap at all.
//   Cost        record() is O(1): a count-leading-zeros, a shift and a few plain stores.
//   Threads     one writer thread calls record(), merge() (into this) and reset(). Any thread
//               may read concurrently; counters are relaxed atomics, so a reader sees a
//               tear-free but possibly slightly stale and mutually inconsistent snapshot (e.g.
//               count() one ahead of the buckets). On x86 and ARM relaxed loads and stores are
//               plain moves, so the writer pays nothing for this.
//
// The bucket scheme is the one popularised by HdrHistogram: the top 7 significant bits of a
// value pick its bucket, so the relative error is the same at 100 ns and at 100 ms.
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace alight::engine {

class LatencyHistogram {
 public:
  static constexpr int kSubBucketBits = 6;
  static constexpr std::uint64_t kSubBuckets = std::uint64_t{1} << kSubBucketBits;  // 64
  // Highest power of two tracked with full precision: 2^43 ns ~ 2.44 h.
  static constexpr int kMaxExponent = 42;
  static constexpr std::uint64_t kMaxTrackableNs = (std::uint64_t{1} << (kMaxExponent + 1)) - 1;
  // Buckets 0..63 hold the exact values 0..63; then 64 buckets per power of two from 2^6.
  static constexpr std::size_t kBucketCount =
      kSubBuckets + (kMaxExponent + 1 - kSubBucketBits) * kSubBuckets;
  static constexpr double kMaxRelativeError = 1.0 / (2.0 * kSubBuckets);

  LatencyHistogram() { reset(); }

  // Counters are atomics shared with readers; copying would hide which copy the writer owns.
  // Use merge() to combine histograms.
  LatencyHistogram(const LatencyHistogram&) = delete;
  LatencyHistogram& operator=(const LatencyHistogram&) = delete;

  // Writer only. O(1), never allocates, never blocks.
  void record(std::int64_t duration_ns) noexcept {
    const std::uint64_t value = duration_ns < 0 ? 0 : static_cast<std::uint64_t>(duration_ns);
    bump(buckets_[bucket_index(value)], 1);
    bump(count_, 1);
    bump(sum_ns_, value);
    if (value < min_ns_.load(std::memory_order_relaxed)) {
      min_ns_.store(value, std::memory_order_relaxed);
    }
    if (value > max_ns_.load(std::memory_order_relaxed)) {
      max_ns_.store(value, std::memory_order_relaxed);
    }
  }

  // Writer of *this only; `other` may be written concurrently (its snapshot is taken).
  void merge(const LatencyHistogram& other) noexcept {
    for (std::size_t i = 0; i < kBucketCount; ++i) {
      bump(buckets_[i], other.buckets_[i].load(std::memory_order_relaxed));
    }
    bump(count_, other.count_.load(std::memory_order_relaxed));
    bump(sum_ns_, other.sum_ns_.load(std::memory_order_relaxed));
    const std::uint64_t other_min = other.min_ns_.load(std::memory_order_relaxed);
    const std::uint64_t other_max = other.max_ns_.load(std::memory_order_relaxed);
    if (other_min < min_ns_.load(std::memory_order_relaxed)) {
      min_ns_.store(other_min, std::memory_order_relaxed);
    }
    if (other_max > max_ns_.load(std::memory_order_relaxed)) {
      max_ns_.store(other_max, std::memory_order_relaxed);
    }
  }

  // Writer only (or while no one records).
  void reset() noexcept {
    for (auto& bucket : buckets_) bucket.store(0, std::memory_order_relaxed);
    count_.store(0, std::memory_order_relaxed);
    sum_ns_.store(0, std::memory_order_relaxed);
    min_ns_.store(std::numeric_limits<std::uint64_t>::max(), std::memory_order_relaxed);
    max_ns_.store(0, std::memory_order_relaxed);
  }

  [[nodiscard]] std::uint64_t count() const noexcept {
    return count_.load(std::memory_order_relaxed);
  }
  // 0 when empty, like the other statistics.
  [[nodiscard]] std::uint64_t min_ns() const noexcept {
    return count() == 0 ? 0 : min_ns_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t max_ns() const noexcept {
    return max_ns_.load(std::memory_order_relaxed);
  }
  // Exact (from the running sum), not from the buckets.
  [[nodiscard]] double mean_ns() const noexcept {
    const std::uint64_t n = count();
    return n == 0 ? 0.0
                  : static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) /
                        static_cast<double>(n);
  }

  // Nearest-rank percentile for q in [0, 1] (clamped): the value of the ceil(q * n)-th smallest
  // sample, to within kMaxRelativeError. q = 0 gives min_ns(), q = 1 gives max_ns(). 0 when
  // empty. O(kBucketCount); meant for reports, not the hot path.
  [[nodiscard]] std::uint64_t percentile(double q) const noexcept {
    std::uint64_t total = 0;
    for (const auto& bucket : buckets_) total += bucket.load(std::memory_order_relaxed);
    if (total == 0) return 0;
    const std::uint64_t lo_clamp = min_ns();
    const std::uint64_t hi_clamp = max_ns();
    if (!(q > 0.0)) return lo_clamp;  // also catches NaN
    if (q >= 1.0) return hi_clamp;
    const auto rank = std::max<std::uint64_t>(
        1, static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(total))));
    std::uint64_t cumulative = 0;
    for (std::size_t i = 0; i < kBucketCount; ++i) {
      cumulative += buckets_[i].load(std::memory_order_relaxed);
      if (cumulative >= rank) return std::clamp(bucket_midpoint(i), lo_clamp, hi_clamp);
    }
    return hi_clamp;  // buckets grew under a concurrent writer; the max is a safe answer
  }
  [[nodiscard]] std::uint64_t p50_ns() const noexcept { return percentile(0.50); }
  [[nodiscard]] std::uint64_t p90_ns() const noexcept { return percentile(0.90); }
  [[nodiscard]] std::uint64_t p99_ns() const noexcept { return percentile(0.99); }

  // The bucket that holds `value_ns`, and that bucket's value range [lower, lower + width).
  // Public so tests and exporters can reason about the resolution.
  static constexpr std::size_t bucket_index(std::uint64_t value_ns) noexcept {
    if (value_ns > kMaxTrackableNs) value_ns = kMaxTrackableNs;
    if (value_ns < kSubBuckets) return static_cast<std::size_t>(value_ns);
    const int exponent = std::bit_width(value_ns) - 1;  // >= kSubBucketBits
    const int shift = exponent - kSubBucketBits;
    // (value >> shift) is in [64, 128): its low 6 bits are the sub-bucket.
    const std::uint64_t sub_bucket = (value_ns >> shift) - kSubBuckets;
    return static_cast<std::size_t>(kSubBuckets + static_cast<std::uint64_t>(shift) * kSubBuckets +
                                    sub_bucket);
  }
  static constexpr std::uint64_t bucket_lower_ns(std::size_t index) noexcept {
    if (index < kSubBuckets) return index;
    const std::uint64_t shift = (index - kSubBuckets) / kSubBuckets;
    const std::uint64_t sub_bucket = (index - kSubBuckets) % kSubBuckets;
    return (kSubBuckets + sub_bucket) << shift;
  }
  static constexpr std::uint64_t bucket_width_ns(std::size_t index) noexcept {
    if (index < kSubBuckets) return 1;
    return std::uint64_t{1} << ((index - kSubBuckets) / kSubBuckets);
  }

 private:
  // Midpoint of the integer range [lower, lower + width - 1].
  static constexpr std::uint64_t bucket_midpoint(std::size_t index) noexcept {
    return bucket_lower_ns(index) + (bucket_width_ns(index) - 1) / 2;
  }

  // Single writer: a relaxed load + store is enough and avoids a locked read-modify-write.
  static void bump(std::atomic<std::uint64_t>& counter, std::uint64_t amount) noexcept {
    counter.store(counter.load(std::memory_order_relaxed) + amount, std::memory_order_relaxed);
  }

  std::array<std::atomic<std::uint64_t>, kBucketCount> buckets_;
  std::atomic<std::uint64_t> count_;
  std::atomic<std::uint64_t> sum_ns_;
  std::atomic<std::uint64_t> min_ns_;
  std::atomic<std::uint64_t> max_ns_;
};

static_assert(LatencyHistogram::kBucketCount == 2432);
static_assert(LatencyHistogram::bucket_index(LatencyHistogram::kMaxTrackableNs) ==
              LatencyHistogram::kBucketCount - 1);
static_assert(LatencyHistogram::bucket_lower_ns(LatencyHistogram::bucket_index(1000)) <= 1000);

}  // namespace alight::engine

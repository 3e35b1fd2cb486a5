// Tests for alight::engine::LatencyHistogram: bucket geometry, exact statistics, and
// percentiles against exact nearest-rank percentiles of random samples.
#include "alight/engine/latency_histogram.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

namespace alight::engine {
namespace {

using H = LatencyHistogram;

// The histogram is 19 KiB; keep it off the test's stack.
std::unique_ptr<H> make_histogram() {
  return std::make_unique<H>();
}

// Nearest-rank percentile: the ceil(q * n)-th smallest sample (1-based), q in (0, 1].
std::uint64_t exact_percentile(const std::vector<std::uint64_t>& sorted, double q) {
  const auto rank = std::max<std::size_t>(
      1, static_cast<std::size_t>(std::ceil(q * static_cast<double>(sorted.size()))));
  return sorted[rank - 1];
}

void expect_within_relative_error(std::uint64_t estimate, std::uint64_t exact, double q) {
  const double error = std::abs(static_cast<double>(estimate) - static_cast<double>(exact));
  // Exact values below kSubBuckets must come back exactly; above, the documented bound.
  EXPECT_LE(error, H::kMaxRelativeError * static_cast<double>(exact))
      << "q=" << q << " estimate=" << estimate << " exact=" << exact;
}

TEST(LatencyHistogram, EmptyHistogramReportsZeros) {
  auto h = make_histogram();
  EXPECT_EQ(h->count(), 0u);
  EXPECT_EQ(h->min_ns(), 0u);
  EXPECT_EQ(h->max_ns(), 0u);
  EXPECT_EQ(h->mean_ns(), 0.0);
  EXPECT_EQ(h->p50_ns(), 0u);
  EXPECT_EQ(h->percentile(1.0), 0u);
}

TEST(LatencyHistogram, BucketsTileTheRangeWithoutGapsOrOverlap) {
  std::uint64_t expected_lower = 0;
  for (std::size_t i = 0; i < H::kBucketCount; ++i) {
    ASSERT_EQ(H::bucket_lower_ns(i), expected_lower) << "bucket " << i;
    const std::uint64_t width = H::bucket_width_ns(i);
    // Each bucket is at most 1/64 of its lower edge wide (2 x the midpoint error bound).
    if (i >= H::kSubBuckets) {
      ASSERT_LE(static_cast<double>(width),
                2.0 * H::kMaxRelativeError * static_cast<double>(H::bucket_lower_ns(i)));
    }
    ASSERT_EQ(H::bucket_index(expected_lower), i);
    ASSERT_EQ(H::bucket_index(expected_lower + width - 1), i);
    expected_lower += width;
  }
  EXPECT_EQ(expected_lower - 1, H::kMaxTrackableNs);
  // Out-of-range values saturate into the last bucket.
  EXPECT_EQ(H::bucket_index(H::kMaxTrackableNs + 12345), H::kBucketCount - 1);
  // One hour must be trackable at full precision.
  EXPECT_GT(H::kMaxTrackableNs, std::uint64_t{3600} * 1'000'000'000u);
}

TEST(LatencyHistogram, SmallValuesAreExact) {
  auto h = make_histogram();
  for (std::int64_t v = 1; v <= 50; ++v) h->record(v);
  EXPECT_EQ(h->count(), 50u);
  EXPECT_EQ(h->min_ns(), 1u);
  EXPECT_EQ(h->max_ns(), 50u);
  EXPECT_DOUBLE_EQ(h->mean_ns(), 25.5);
  EXPECT_EQ(h->p50_ns(), 25u);
  EXPECT_EQ(h->p90_ns(), 45u);
  EXPECT_EQ(h->p99_ns(), 50u);
  EXPECT_EQ(h->percentile(0.0), 1u);
  EXPECT_EQ(h->percentile(1.0), 50u);
}

TEST(LatencyHistogram, NegativeDurationsCountAsZeroAndHugeOnesKeepExactMax) {
  auto h = make_histogram();
  h->record(-5);
  const auto huge = static_cast<std::int64_t>(H::kMaxTrackableNs) * 4;
  h->record(huge);
  EXPECT_EQ(h->count(), 2u);
  EXPECT_EQ(h->min_ns(), 0u);
  EXPECT_EQ(h->max_ns(), static_cast<std::uint64_t>(huge));
  EXPECT_EQ(h->percentile(1.0), static_cast<std::uint64_t>(huge));
}

struct Distribution {
  const char* name;
  std::vector<std::uint64_t> (*draw)(std::mt19937_64&, std::size_t);
};

std::vector<std::uint64_t> draw_lognormal(std::mt19937_64& rng, std::size_t n) {
  // Median ~1 ms, heavy right tail: what stage latencies look like.
  std::lognormal_distribution<double> dist(std::log(1e6), 1.0);
  std::vector<std::uint64_t> out(n);
  for (auto& v : out) v = static_cast<std::uint64_t>(dist(rng));
  return out;
}

std::vector<std::uint64_t> draw_log_uniform(std::mt19937_64& rng, std::size_t n) {
  // 1 ns .. 1 h, uniform in log: every octave of the range gets samples.
  std::uniform_real_distribution<double> dist(0.0, std::log(3.6e12));
  std::vector<std::uint64_t> out(n);
  for (auto& v : out) v = static_cast<std::uint64_t>(std::exp(dist(rng)));
  return out;
}

std::vector<std::uint64_t> draw_narrow(std::mt19937_64& rng, std::size_t n) {
  // A tight cluster around 33.3 ms (a 30 Hz frame period) with jitter.
  std::normal_distribution<double> dist(33.3e6, 0.2e6);
  std::vector<std::uint64_t> out(n);
  for (auto& v : out) v = static_cast<std::uint64_t>(std::max(0.0, dist(rng)));
  return out;
}

class LatencyHistogramPercentiles : public ::testing::TestWithParam<Distribution> {};

TEST_P(LatencyHistogramPercentiles, MatchExactPercentilesWithinRelativeError) {
  std::mt19937_64 rng(20240611);
  for (const std::size_t n : {1u, 7u, 100u, 10'000u, 200'000u}) {
    const std::vector<std::uint64_t> samples = GetParam().draw(rng, n);
    std::vector<std::uint64_t> sorted = samples;
    std::sort(sorted.begin(), sorted.end());
    auto h = make_histogram();
    std::uint64_t sum = 0;
    for (const std::uint64_t s : samples) {
      h->record(static_cast<std::int64_t>(s));
      sum += s;
    }
    ASSERT_EQ(h->count(), n);
    EXPECT_EQ(h->min_ns(), *std::min_element(samples.begin(), samples.end()));
    EXPECT_EQ(h->max_ns(), *std::max_element(samples.begin(), samples.end()));
    EXPECT_DOUBLE_EQ(h->mean_ns(), static_cast<double>(sum) / static_cast<double>(n));
    for (const double q : {0.001, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 0.999, 1.0}) {
      SCOPED_TRACE(testing::Message() << GetParam().name << " n=" << n);
      expect_within_relative_error(h->percentile(q), exact_percentile(sorted, q), q);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Distributions, LatencyHistogramPercentiles,
                         ::testing::Values(Distribution{"lognormal", draw_lognormal},
                                           Distribution{"log_uniform", draw_log_uniform},
                                           Distribution{"narrow", draw_narrow}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(LatencyHistogram, MergeEqualsRecordingEverythingInOne) {
  std::mt19937_64 rng(7);
  const auto a_samples = draw_lognormal(rng, 5000);
  const auto b_samples = draw_log_uniform(rng, 3000);
  auto a = make_histogram();
  auto b = make_histogram();
  auto both = make_histogram();
  for (const auto s : a_samples) {
    a->record(static_cast<std::int64_t>(s));
    both->record(static_cast<std::int64_t>(s));
  }
  for (const auto s : b_samples) {
    b->record(static_cast<std::int64_t>(s));
    both->record(static_cast<std::int64_t>(s));
  }
  a->merge(*b);
  EXPECT_EQ(a->count(), both->count());
  EXPECT_EQ(a->min_ns(), both->min_ns());
  EXPECT_EQ(a->max_ns(), both->max_ns());
  EXPECT_DOUBLE_EQ(a->mean_ns(), both->mean_ns());
  for (const double q : {0.01, 0.5, 0.9, 0.99}) EXPECT_EQ(a->percentile(q), both->percentile(q));
  EXPECT_EQ(b->count(), b_samples.size());  // merge leaves the source alone
}

TEST(LatencyHistogram, MergeOfEmptyChangesNothing) {
  auto a = make_histogram();
  auto empty = make_histogram();
  a->record(1000);
  a->merge(*empty);
  EXPECT_EQ(a->count(), 1u);
  EXPECT_EQ(a->min_ns(), 1000u);
  EXPECT_EQ(a->max_ns(), 1000u);
}

TEST(LatencyHistogram, ResetForgetsEverything) {
  auto h = make_histogram();
  for (int i = 0; i < 100; ++i) h->record(1'000'000 + i);
  h->reset();
  EXPECT_EQ(h->count(), 0u);
  EXPECT_EQ(h->max_ns(), 0u);
  EXPECT_EQ(h->p99_ns(), 0u);
  h->record(70);
  EXPECT_EQ(h->min_ns(), 70u);
  EXPECT_EQ(h->max_ns(), 70u);
  EXPECT_EQ(h->p50_ns(), 70u);
}

}  // namespace
}  // namespace alight::engine

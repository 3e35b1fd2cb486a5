// libcamera: a real CameraManager starts and stops (with the cameras this machine has, none
// on CI), libcamera_source fails clearly without a camera, and completed requests cross from
// a camera thread to the engine's through CompletionQueue and are recycled, none lost or
// doubled, in order.
#if ALIGHT_WITH_LIBCAMERA
#include <gtest/gtest.h>

#include <libcamera/camera_manager.h>
#include <atomic>
#include <thread>

#include "alight/drivers/dataset.hpp"
#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/libcamera_source.hpp"
#include "alight/engine/graph.hpp"
#include "alight/engine/runtime.hpp"
#include "sim_test_util.hpp"

namespace alight::drivers {
namespace {

TEST(Libcamera, CameraManagerStartsAndStops) {
  for (int round = 0; round < 2; ++round) {  // one manager at a time, and again after it
    std::size_t n = 0;
    {
      // libcamera allows one CameraManager per process at a time.
      libcamera::CameraManager cm;
      ASSERT_EQ(cm.start(), 0);
      n = cm.cameras().size();
      cm.stop();
    }
    std::string error;
    const std::vector<LibcameraCameraInfo> listed = list_libcamera_cameras(&error);
    EXPECT_TRUE(error.empty()) << error;
    EXPECT_EQ(listed.size(), n);
  }
  EXPECT_EQ(libcamera_version().rfind("0.", 0), 0u) << libcamera_version();
}

TEST(Libcamera, SourceWithoutACameraIsAClearError) {
  std::string error;
  if (!list_libcamera_cameras(&error).empty()) GTEST_SKIP() << "this machine has a camera";
  testing::TempDir tmp("libcamera_none");
  RigCalibration rig;
  const std::string calib = tmp.str() + "/calib.yaml";
  ASSERT_TRUE(write_calibration(calib, rig).is_ok());
  const std::string yaml =
      "name: lc\nclock: realtime\nnodes:\n"
      "  - {name: driver, stage: libcamera_source, rate_hz: 0, params: {calibration: '" +
      calib +
      "'}}\n"
      "  - {name: rec, stage: recorder, params: {out_dir: '" +
      tmp.str() + "/rec'}}\nedges:\n  - {from: driver.frame, to: rec.frame}\n";
  engine::GraphSpec spec;
  ASSERT_TRUE(engine::parse_graph(yaml, "lc.yaml", &spec).is_ok());
  engine::StageRegistry registry;
  register_driver_stages(registry);
  std::unique_ptr<engine::Graph> graph;
  Status s = engine::Graph::build(std::move(spec), registry, &graph);
  ASSERT_TRUE(s.is_ok()) << s.message();
  engine::Runtime rt(*graph);
  engine::RunOptions o;
  o.quiet = true;
  s = rt.run(o);
  ASSERT_FALSE(s.is_ok());
  EXPECT_NE(std::string(s.message()).find("no camera"), std::string::npos) << s.message();
}

// A camera thread completes requests in the order they were queued; the engine thread takes
// each completion through the CompletionQueue, checks it, reuses it and queues it again.
TEST(Libcamera, CompletedRequestsAreHandedOverAndRecycled) {
  struct FakeRequest {
    int id = 0;
    std::uint64_t uses = 0;
    std::uint32_t sequence = 0;
    std::atomic<bool> in_camera{false};
  };
  constexpr int kRequests = 4;
  constexpr std::uint32_t kCompletions = 20000;
  FakeRequest requests[kRequests];
  CompletionQueue done(2 * kRequests);
  ASSERT_TRUE(done.valid());
  engine::SpscQueue<FakeRequest*> queued(2 * kRequests);  // engine -> camera (queueRequest)
  std::atomic<bool> doubled{false};
  auto queue_request = [&](FakeRequest* r) {
    if (r->in_camera.exchange(true)) doubled = true;  // queued while the camera has it
    while (!queued.try_push(r)) std::this_thread::yield();
  };
  for (int k = 0; k < kRequests; ++k) {
    requests[k].id = k;
    queue_request(&requests[k]);
  }
  std::thread camera([&] {
    for (std::uint32_t seq = 0; seq < kCompletions;) {
      FakeRequest* r = nullptr;
      if (!queued.try_pop(r)) {
        std::this_thread::yield();
        continue;
      }
      r->sequence = seq++;
      r->in_camera = false;
      ASSERT_TRUE(done.push(r));  // never full: only kRequests are ever in flight
    }
  });
  std::uint32_t expected = 0;
  int order_errors = 0;
  while (expected < kCompletions) {
    auto* r = static_cast<FakeRequest*>(done.pop());
    if (!r) {
      ASSERT_TRUE(done.wait(2000)) << "no completion for 2 s at " << expected;
      continue;
    }
    if (r->sequence != expected || r->id != static_cast<int>(expected % kRequests)) ++order_errors;
    ++expected;
    ++r->uses;
    if (expected + kRequests <= kCompletions) queue_request(r);  // reuse
  }
  camera.join();
  EXPECT_EQ(order_errors, 0);
  EXPECT_FALSE(doubled.load());
  for (const FakeRequest& r : requests) EXPECT_EQ(r.uses, kCompletions / kRequests);
  EXPECT_EQ(done.pop(), nullptr);
}

}  // namespace
}  // namespace alight::drivers
#endif  // ALIGHT_WITH_LIBCAMERA

// Driver stages: sources of Frames (simulator, recorded dataset) and the dataset recorder.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "alight/drivers/dataset.hpp"
#include "alight/drivers/simulator.hpp"
#include "alight/engine/registry.hpp"
#include "alight/engine/reporter.hpp"
#include "alight/engine/spsc_queue.hpp"
#include "alight/engine/stage.hpp"
#include "alight/frame.hpp"

namespace alight::drivers {

// sim_source — renders the scenario's flight, frame by frame, open loop.
//   outputs: frame (Frame: left, right, RGB, depth, labels, noisy odometry pose)
//   params:  scenario (path to a scenario YAML, or a generated world: random:SEED,
//            hazard:SEED), frames (0 = the whole flight),
//            camera_rate_hz (0 = the scenario's; lower = fewer frames along the same flight),
//            hover_start_s, hover_end_s (default 0 s: how long the drone holds the path's
//            first / last pose before / after the flight, as a real one does after take-off
//            and while it runs the final assessment; without them the ground at the path's
//            two ends is seen in only the 2-3 frames before the flight stops),
//            truth_plane_radius_cells (default 1: the ground truth's plane scale, see
//            GroundTruthMap; 0 = one plane per 0.1 m cell, the stricter truth)
//   frames:  hover_start, then the scripted path (its stamps delayed by hover_start), then
//            hover_end; seq counts all of them, hover frames are one camera period apart
//   publishes on the board: "rig" (RigCalibration), "ground_truth" (TruthMap)
//   timestamps: the simulated sensor time of each frame
//   example: {name: driver, stage: sim_source, params: {scenario: graphs/scenarios/x.yaml}}
class SimSourceStage final : public engine::Stage {
 public:
  struct Config {
    std::string scenario = "graphs/scenarios/hall_high_density_low.yaml";
    std::int64_t frames = 0;
    double camera_rate_hz = 0.0;
    double hover_start_s = 0.0;
    double hover_end_s = 0.0;
    std::int64_t truth_plane_radius_cells = 1;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  engine::Output<Frame> frame{this, "frame"};

 private:
  Config config_;
  std::unique_ptr<Simulator> sim_;
  std::size_t next_ = 0, count_ = 0;
  std::size_t hover_start_frames_ = 0, hover_end_frames_ = 0;
  TimeNs period_ns_ = 0;
};

// replay_source — a recorded dataset, at its recorded timestamps: alight's own layout or an
// unmodified EuRoC/ASL mav0 folder (dataset.hpp: layouts and replay rules).
//   outputs: frame (Frame)
//   params:  dataset (directory), prefetch (frames decoded ahead, 1..64, default 4),
//            poses (dataset | none, default dataset: a dataset without poses is an error;
//            none: every frame at T_W_B = identity, for a rig that does not move, and the run's
//            report says so), calibration / calibration_right (default none: the dataset's
//            own; else a Kalibr camchain.yaml, or EuRoC sensor.yaml / ROS camera_info files
//            for the left and right camera; calibration_formats.hpp)
//   rectification: raw images (EuRoC, or any dataset with a calibration file given) are
//   undistorted and rectified by the prefetch thread with maps computed once at configure;
//   the board's "rig" is the rectified rig (its rgb camera the left one when there is no RGB)
//   report: layout, calibration, frames replayed and skipped, whether poses are the dataset's
//   example: {name: driver, stage: replay_source, params: {dataset: /data/MH_01_easy/mav0}}
//   publishes on the board: "rig", and "ground_truth" when the dataset has one
//   threads: a prefetch thread (started in start(), joined in stop()) reads and decodes the
//   frames in order into a fixed pool of `prefetch` preallocated Frames and hands them over
//   through a lock-free SPSC queue; process() only takes the next decoded frame, swaps its
//   buffers into the output message (no copy, no allocation; the message's old buffers go
//   back to the pool) and emits it. When the prefetch thread is behind (slow disk, start-up),
//   process() waits for it (spin, yield, then 50 us naps; no lock): the replay is never
//   reordered, so deterministic runs give the same digests.
//   bad frames: a corrupt or missing image is reported once on stderr (by the prefetch thread),
//   the frame is dropped and counted (bad_frames()), and the replay goes on
class ReplaySourceStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config {
    std::string dataset;
    std::int64_t prefetch = 4;
    std::string poses = "dataset";
    std::string calibration, calibration_right;
  };
  ReplaySourceStage();
  ~ReplaySourceStage() override;
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  void stop() override;
  engine::Output<Frame> frame{this, "frame"};
  std::uint64_t bad_frames() const { return bad_frames_.load(std::memory_order_relaxed); }
  const DatasetReader* reader() const { return reader_.get(); }
  std::string report_text() const override;
  std::string report_json() const override;

 private:
  struct Decoded {
    int slot = -1;  // index into pool_; -1 marks the end of the dataset
  };
  void prefetch_loop();
  void join_prefetch();

  Config config_;
  std::unique_ptr<DatasetReader> reader_;
  std::vector<Frame> pool_;
  std::unique_ptr<engine::SpscQueue<int>> free_;         // process() -> prefetch thread
  std::unique_ptr<engine::SpscQueue<Decoded>> decoded_;  // prefetch thread -> process()
  std::thread prefetch_;
  std::atomic<bool> stopping_{false};
  std::atomic<std::uint64_t> bad_frames_{0};
  bool ended_ = false;
};

// recorder — writes every Frame it receives as a dataset (alight's layout); flushed and closed
// on stop. Any source can feed it: streams a frame lacks (a stereo camera has no depth, labels
// or RGB) are not written, and the calibration is the board's rig as the source published it.
//   inputs: frame (Frame)
//   params: out_dir, ring (frames buffered for the writer, 1..256, default 8),
//           depth_format (png16_mm | tiff_float, default png16_mm; tiff_float replays bit for
//           bit), poses (frame | none, default frame: each frame's pose into pose/data.csv;
//           none for a source without odometry, whose replay then needs poses=none)
//   example: {name: rec, stage: recorder, params: {out_dir: /data/flight1}}
//   threads: process() copies the frame into a preallocated ring slot (no allocation once the
//   slots have the frame's sizes) and hands the slot to a writer thread (started in start(),
//   joined in stop()) through a lock-free SPSC queue; the writer thread encodes the PNGs and
//   writes the files. stop() lets the writer drain every queued frame, then closes the
//   dataset: nothing queued is lost.
//   ring full: in deterministic mode process() waits for a free slot (back-pressure: every
//   frame is recorded); in live mode the frame is dropped and counted (dropped_frames(),
//   reported on stderr at stop) so that a slow disk never stalls the real-time graph.
class RecorderStage final : public engine::Stage {
 public:
  struct Config {
    std::string out_dir = "out/recording";
    std::int64_t ring = 8;
    std::string depth_format = "png16_mm";
    std::string poses = "frame";
  };
  RecorderStage();
  ~RecorderStage() override;
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  void stop() override;
  engine::Input<Frame> frame{this, "frame"};
  std::uint64_t recorded_frames() const { return recorded_.load(std::memory_order_relaxed); }
  std::uint64_t dropped_frames() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  struct RingSlot {
    Frame frame;
    bool has[5] = {};  // left, right, rgb, depth, labels present in the recorded frame
  };
  void writer_loop();
  void join_writer();

  Config config_;
  std::unique_ptr<DatasetWriter> writer_;
  std::vector<RingSlot> ring_;
  std::unique_ptr<engine::SpscQueue<int>> free_;    // writer thread -> process()
  std::unique_ptr<engine::SpscQueue<int>> filled_;  // process() -> writer thread; -1 = end
  std::thread writer_thread_;
  bool block_when_full_ = false;
  std::atomic<std::uint64_t> recorded_{0}, dropped_{0};
  Status write_error_;  // first error of the writer thread; read after the join
};

void register_driver_stages(engine::StageRegistry& registry);

}  // namespace alight::drivers

// Driver stages: sources of Frames (simulator, recorded dataset) and the dataset recorder.
#pragma once

#include <memory>
#include <string>

#include "alight/drivers/dataset.hpp"
#include "alight/drivers/simulator.hpp"
#include "alight/engine/registry.hpp"
#include "alight/engine/stage.hpp"
#include "alight/frame.hpp"

namespace alight::drivers {

// sim_source — renders the scenario's flight, frame by frame, open loop.
//   outputs: frame (Frame: left, right, RGB, depth, labels, noisy odometry pose)
//   params:  scenario (path to a scenario YAML), frames (0 = the whole flight),
//            camera_rate_hz (0 = the scenario's; lower = fewer frames along the same flight)
//   publishes on the board: "rig" (RigCalibration), "ground_truth" (TruthMap)
//   timestamps: the simulated sensor time of each frame
//   example: {name: driver, stage: sim_source, params: {scenario: graphs/scenarios/x.yaml}}
class SimSourceStage final : public engine::Stage {
 public:
  struct Config {
    std::string scenario = "graphs/scenarios/hall_high_density_low.yaml";
    std::int64_t frames = 0;
    double camera_rate_hz = 0.0;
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
};

// replay_source — a recorded dataset (EuRoC/ASL layout), at its recorded timestamps.
//   outputs: frame (Frame)
//   params:  dataset (directory)
//   publishes on the board: "rig", and "ground_truth" when the dataset has one
//   bad frames: a corrupt or missing image is reported once, the frame is dropped and
//   counted, and the replay goes on
class ReplaySourceStage final : public engine::Stage {
 public:
  struct Config {
    std::string dataset;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  engine::Output<Frame> frame{this, "frame"};
  std::uint64_t bad_frames() const { return bad_frames_; }

 private:
  Config config_;
  std::unique_ptr<DatasetReader> reader_;
  std::size_t next_ = 0;
  std::uint64_t bad_frames_ = 0;
};

// recorder — writes every Frame it receives as a dataset; flushed and closed on stop.
//   inputs: frame (Frame)
//   params: out_dir
class RecorderStage final : public engine::Stage {
 public:
  struct Config {
    std::string out_dir = "out/recording";
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;
  void stop() override;
  engine::Input<Frame> frame{this, "frame"};

 private:
  Config config_;
  std::unique_ptr<DatasetWriter> writer_;
};

void register_driver_stages(engine::StageRegistry& registry);

}  // namespace alight::drivers

#include "alight/drivers/driver_stages.hpp"

#include <cstdio>
#include <filesystem>

#include "alight/stages/messages.hpp"

namespace alight::drivers {

using engine::ParamTable;

namespace {
std::shared_ptr<const TruthMap> to_truth(const GroundTruthMap& g) {
  auto t = std::make_shared<TruthMap>();
  t->cell_m = g.cell_m;
  t->ix0 = g.ix0;
  t->iy0 = g.iy0;
  t->cols = g.cols;
  t->rows = g.rows;
  t->safe = g.safe;
  return t;
}

// Every pooled Frame gets buffers of the rig's sizes, so rendering or reading into it does
// not allocate.
void init_frame(Frame& f, const RigCalibration& rig) {
  f.left.create(rig.left.height, rig.left.width, CV_8UC1);
  f.right.create(rig.right.height, rig.right.width, CV_8UC1);
  f.rgb.create(rig.rgb.height, rig.rgb.width, CV_8UC3);
  f.depth.create(rig.left.height, rig.left.width, CV_32FC1);
  f.labels.create(rig.rgb.height, rig.rgb.width, CV_8UC1);
}
}  // namespace

// --- sim_source ------------------------------------------------------------------------

void SimSourceStage::declare(ParamTable<Config>& t) {
  t.add("scenario", &Config::scenario, "scenario YAML (graphs/scenarios/)");
  t.add("frames", &Config::frames, "frames", "frames to render; 0 = the whole flight", 0, 1e9);
  t.add("camera_rate_hz", &Config::camera_rate_hz, "Hz", "camera rate; 0 = the scenario's", 0,
        1000);
}
Status SimSourceStage::configure(const Config& c) {
  config_ = c;
  Scenario scenario;
  ALIGHT_RETURN_IF_ERROR(load_scenario(c.scenario, &scenario));
  if (c.camera_rate_hz > 0) scenario.path.camera_rate_hz = c.camera_rate_hz;
  return Simulator::create(scenario, &sim_);
}
Status SimSourceStage::start(engine::StartContext& sc) {
  const RigCalibration rig = sim_->calibration();
  sc.board().put<RigCalibration>(kBoardRig, std::make_shared<const RigCalibration>(rig));
  sc.board().put<TruthMap>(kBoardGroundTruth, to_truth(sim_->ground_truth()));
  frame.set_slot_init([rig](Frame& f) { init_frame(f, rig); });
  count_ = sim_->num_frames();
  if (config_.frames > 0 && static_cast<std::size_t>(config_.frames) < count_)
    count_ = static_cast<std::size_t>(config_.frames);
  return Status::ok();
}
Status SimSourceStage::process(engine::Context& ctx) {
  if (next_ >= count_) return Status(StatusCode::kEndOfStream, "");
  auto f = frame.acquire();
  if (!f) return Status(StatusCode::kResourceExhausted, "sim_source: pool exhausted");
  ALIGHT_RETURN_IF_ERROR(sim_->render(next_, *f));
  ctx.set_stamp_ns(sim_->frame_stamp_ns(next_));
  ++next_;
  frame.publish(std::move(f));
  return Status::ok();
}

// --- replay_source ---------------------------------------------------------------------

void ReplaySourceStage::declare(ParamTable<Config>& t) {
  t.add("dataset", &Config::dataset, "dataset directory (EuRoC/ASL layout, see dataset.hpp)");
}
Status ReplaySourceStage::configure(const Config& c) {
  config_ = c;
  if (c.dataset.empty())
    return Status(StatusCode::kInvalidArgument, "dataset: a directory is needed");
  return DatasetReader::open(c.dataset, &reader_);
}
Status ReplaySourceStage::start(engine::StartContext& sc) {
  const RigCalibration rig = reader_->calibration();
  sc.board().put<RigCalibration>(kBoardRig, std::make_shared<const RigCalibration>(rig));
  const std::string gt = config_.dataset + "/ground_truth";
  if (std::filesystem::exists(gt + "/map.yaml")) {
    GroundTruthMap g;
    ALIGHT_RETURN_IF_ERROR(read_ground_truth(gt, &g));
    sc.board().put<TruthMap>(kBoardGroundTruth, to_truth(g));
  }
  frame.set_slot_init([rig](Frame& f) { init_frame(f, rig); });
  return Status::ok();
}
Status ReplaySourceStage::process(engine::Context& ctx) {
  // Decoding PNGs allocates inside OpenCV: this driver is for offline replay and tests, and
  // its allocations show in the run summary. A bad frame is dropped and counted.
  while (next_ < reader_->num_frames()) {
    auto f = frame.acquire();
    if (!f) return Status(StatusCode::kResourceExhausted, "replay_source: pool exhausted");
    const std::size_t i = next_++;
    Status s = reader_->read(i, *f);
    if (!s.is_ok()) {
      if (bad_frames_++ == 0)
        std::fprintf(stderr, "alight: replay: %s (frame skipped)\n", s.message());
      continue;
    }
    ctx.set_stamp_ns(f->stamp_ns);
    frame.publish(std::move(f));
    return Status::ok();
  }
  return Status(StatusCode::kEndOfStream, "");
}

// --- recorder --------------------------------------------------------------------------

void RecorderStage::declare(ParamTable<Config>& t) {
  t.add("out_dir", &Config::out_dir, "dataset directory to create");
}
Status RecorderStage::configure(const Config& c) {
  config_ = c;
  return Status::ok();
}
Status RecorderStage::start(engine::StartContext& sc) {
  std::shared_ptr<const RigCalibration> rig;
  ALIGHT_RETURN_IF_ERROR(sc.board().require(kBoardRig, "a driver stage", &rig));
  return DatasetWriter::open(config_.out_dir, *rig, DatasetWriter::Config{}, &writer_);
}
Status RecorderStage::process(engine::Context&) {
  // PNG encoding and file writes: a recorder is an I/O sink, not real-time code.
  const Frame& f = frame.get();
  ALIGHT_RETURN_IF_ERROR(writer_->write_frame(f));
  return writer_->write_pose(f.pose);
}
void RecorderStage::stop() {
  if (writer_) {
    Status s = writer_->close();
    if (!s.is_ok()) std::fprintf(stderr, "alight: recorder: %s\n", s.message());
  }
}

void register_driver_stages(engine::StageRegistry& r) {
  r.add<SimSourceStage>("sim_source", "renders a simulated scenario's flight (Frames)");
  r.add<ReplaySourceStage>("replay_source", "replays a recorded dataset (Frames)");
  r.add<RecorderStage>("recorder", "writes Frames as a dataset");
}

}  // namespace alight::drivers

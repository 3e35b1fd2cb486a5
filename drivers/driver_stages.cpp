#include "alight/drivers/driver_stages.hpp"
#include "alight/drivers/mavlink_stages.hpp"
#include "alight/drivers/sim_flight.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>

#include "alight/engine/spin_pause.hpp"
#include "alight/messages.hpp"
#include "driver_internal.hpp"
#if ALIGHT_WITH_V4L2
#include "alight/drivers/v4l2_source.hpp"
#endif
#if ALIGHT_WITH_LIBCAMERA
#include "alight/drivers/libcamera_source.hpp"
#endif

namespace alight::drivers {

using engine::ParamTable;

namespace {
// Waits without locking or allocating: spins a little, then yields, then naps, the naps
// doubling from 50 us up to max_nap (short on the graph's thread, longer on an idle helper).
class Backoff {
 public:
  explicit Backoff(std::chrono::microseconds max_nap = std::chrono::microseconds(50))
      : max_nap_(max_nap) {}
  void pause() {
    if (round_ < 64) {
      engine::spin_pause();
      ++round_;
    } else if (round_ < 128) {
      std::this_thread::yield();
      ++round_;
    } else {
      std::this_thread::sleep_for(nap_);
      nap_ = std::min(max_nap_, 2 * nap_);
    }
  }

 private:
  std::chrono::microseconds max_nap_, nap_{50};
  int round_ = 0;
};
constexpr std::chrono::microseconds kHelperMaxNap{1000};

// The slot queues below hold a fixed set of slot indices and their pushes must never fail (the
// "never full" pushes drop their result): they are sized with capacity_for_in_flight().
template <typename T>
std::unique_ptr<engine::SpscQueue<T>> slot_queue(int in_flight) {
  return std::make_unique<engine::SpscQueue<T>>(
      engine::SpscQueue<T>::capacity_for_in_flight(static_cast<std::size_t>(in_flight)));
}

}  // namespace

std::shared_ptr<TruthMap> to_truth(const GroundTruthMap& g) {
  auto t = std::make_shared<TruthMap>();
  t->cell_m = g.cell_m;
  t->ix0 = g.ix0;
  t->iy0 = g.iy0;
  t->cols = g.cols;
  t->rows = g.rows;
  t->safe = g.safe;
  return t;
}

namespace {
std::shared_ptr<TruthMap> simulator_truth_at(const Simulator* sim, int plane_radius_cells,
                                             double cell_m, double max_slope_deg,
                                             double max_roughness_m) {
  std::shared_ptr<TruthMap> truth =
      to_truth(sim->ground_truth(cell_m, max_slope_deg, max_roughness_m, plane_radius_cells));
  truth->max_slope_deg = max_slope_deg;
  truth->max_roughness_m = max_roughness_m;
  truth->patch_safe = [sim, max_slope_deg, max_roughness_m](double x0, double y0, double x1,
                                                            double y1) {
    return sim->judge_patch(x0, y0, x1, y1, max_slope_deg, max_roughness_m).safe;
  };
  truth->remake = [sim, plane_radius_cells](double cell, double slope, double roughness) {
    return std::shared_ptr<const TruthMap>(
        simulator_truth_at(sim, plane_radius_cells, cell, slope, roughness));
  };
  return truth;
}
}  // namespace

// The paper's limits in 0.1 m cells; map_report remakes it when the grid is configured
// otherwise.
std::shared_ptr<TruthMap> simulator_truth(const Simulator& sim, int plane_radius_cells) {
  return simulator_truth_at(&sim, plane_radius_cells, 0.1, 15.0, 0.05);
}

void start_simulator_source(engine::StartContext& sc, const Simulator& sim, int plane_radius_cells,
                            engine::Output<Frame>& frame) {
  const RigCalibration rig = sim.calibration();
  sc.board().put<RigCalibration>(kBoardRig, std::make_shared<const RigCalibration>(rig));
  // The simulator outlives every stop(), where map_report asks the truth's patch judge.
  sc.board().put<TruthMap>(kBoardGroundTruth, simulator_truth(sim, plane_radius_cells));
  frame.set_slot_init([rig](Frame& f) { init_frame(f, rig); });
}

void start_camera_source(engine::StartContext& sc, const RigCalibration& rig, bool rgb_from_left,
                         engine::Output<Frame>& frame) {
  sc.board().put<RigCalibration>(kBoardRig, std::make_shared<const RigCalibration>(rig));
  frame.set_slot_init([rig, rgb_from_left](Frame& f) {
    f.left.create(rig.left.height, rig.left.width, CV_8UC1);
    f.right.create(rig.right.height, rig.right.width, CV_8UC1);
    if (rgb_from_left) f.rgb.create(rig.rgb.height, rig.rgb.width, CV_8UC3);
  });
}

void init_frame(Frame& f, const RigCalibration& rig) {
  f.left.create(rig.left.height, rig.left.width, CV_8UC1);
  f.right.create(rig.right.height, rig.right.width, CV_8UC1);
  f.rgb.create(rig.rgb.height, rig.rgb.width, CV_8UC3);
  f.depth.create(rig.left.height, rig.left.width, CV_32FC1);
  f.labels.create(rig.rgb.height, rig.rgb.width, CV_8UC1);
}

// --- sim_source ------------------------------------------------------------------------

void SimSourceStage::declare(ParamTable<Config>& t) {
  t.add("scenario", &Config::scenario,
        "scenario YAML (graphs/scenarios/), or random:SEED or hazard:SEED");
  t.add("frames", &Config::frames, "frames", "frames to render; 0 = the whole flight", 0, 1e9);
  t.add("camera_rate_hz", &Config::camera_rate_hz, "Hz", "camera rate; 0 = the scenario's", 0,
        1000);
  t.add("hover_start_s", &Config::hover_start_s, "s", "hold the first pose this long first", 0,
        600);
  t.add("hover_end_s", &Config::hover_end_s, "s", "hold the last pose this long at the end", 0,
        600);
  t.add("truth_plane_radius_cells", &Config::truth_plane_radius_cells, "cells",
        "the ground truth fits each cell's plane over this many cells around it", 0, 10);
}
Status SimSourceStage::configure(const Config& c) {
  config_ = c;
  Scenario scenario;
  ALIGHT_RETURN_IF_ERROR(scenario_from_argument(c.scenario, &scenario));
  if (c.camera_rate_hz > 0) scenario.path.camera_rate_hz = c.camera_rate_hz;
  const double rate_hz = scenario.path.camera_rate_hz;
  period_ns_ = static_cast<TimeNs>(std::llround(1e9 / rate_hz));
  hover_start_frames_ = static_cast<std::size_t>(std::llround(c.hover_start_s * rate_hz));
  hover_end_frames_ = static_cast<std::size_t>(std::llround(c.hover_end_s * rate_hz));
  ALIGHT_RETURN_IF_ERROR(Simulator::create(scenario, &sim_));
  if (sim_->num_frames() == 0) return Status(StatusCode::kInvalidArgument, "scenario: no frames");
  return Status::ok();
}
Status SimSourceStage::start(engine::StartContext& sc) {
  start_simulator_source(sc, *sim_, static_cast<int>(config_.truth_plane_radius_cells), frame);
  count_ = hover_start_frames_ + sim_->num_frames() + hover_end_frames_;
  if (config_.frames > 0 && static_cast<std::size_t>(config_.frames) < count_)
    count_ = static_cast<std::size_t>(config_.frames);
  return Status::ok();
}
Status SimSourceStage::process(engine::Context& ctx) {
  if (next_ >= count_) return Status(StatusCode::kEndOfStream, "");
  auto f = frame.acquire();
  if (!f) return Status(StatusCode::kResourceExhausted, "sim_source: pool exhausted");
  // Frame next_ of hover_start + path + hover_end: a hover frame repeats the path's first or
  // last pose (with its own sensor noise, from seq) one camera period after the previous
  // frame; the start hover delays the whole path by its length. Without a start hover this is
  // exactly Simulator::render(next_) for the path's frames.
  const std::size_t path_frames = sim_->num_frames();
  const TimeNs delay = static_cast<TimeNs>(hover_start_frames_) * period_ns_;
  std::size_t i = 0;  // the path frame whose pose this frame has
  TimeNs stamp = 0;
  if (next_ < hover_start_frames_) {
    stamp = sim_->frame_stamp_ns(0) + static_cast<TimeNs>(next_) * period_ns_;
  } else if (next_ - hover_start_frames_ < path_frames) {
    i = next_ - hover_start_frames_;
    stamp = sim_->frame_stamp_ns(i) + delay;
  } else {
    i = path_frames - 1;
    stamp = sim_->frame_stamp_ns(i) + delay +
            static_cast<TimeNs>(next_ - hover_start_frames_ - i) * period_ns_;
  }
  sim_->set_time(stamp);  // the people who walk (nothing moves in a world without them)
  sim_->render_at(sim_->true_pose(i).T_W_B, next_, stamp, *f);
  f->pose = sim_->odometry_pose(i);
  f->pose.stamp_ns = stamp;
  ctx.set_stamp_ns(stamp);
  ++next_;
  frame.publish(std::move(f));
  return Status::ok();
}

// --- replay_source ---------------------------------------------------------------------

ReplaySourceStage::ReplaySourceStage() = default;
ReplaySourceStage::~ReplaySourceStage() {
  join_prefetch();
}

void ReplaySourceStage::declare(ParamTable<Config>& t) {
  t.add("dataset", &Config::dataset,
        "dataset directory: alight's layout or an unmodified EuRoC mav0 folder (dataset.hpp)");
  t.add("prefetch", &Config::prefetch, "frames",
        "frames the prefetch thread decodes ahead of the graph", 1, 64);
  t.add("poses", &Config::poses,
        "dataset: the dataset's poses (required); none: every frame at T_W_B = identity, for "
        "a rig that does not move",
        {"dataset", "none"});
  t.add("calibration", &Config::calibration,
        "a calibration instead of the dataset's: Kalibr camchain.yaml, or the left camera's "
        "EuRoC sensor.yaml / ROS camera_info (with calibration_right)");
  t.add("calibration_right", &Config::calibration_right,
        "the right camera's EuRoC sensor.yaml / ROS camera_info");
}
Status ReplaySourceStage::configure(const Config& c) {
  config_ = c;
  if (c.dataset.empty())
    return Status(StatusCode::kInvalidArgument, "dataset: a directory is needed");
  if (c.prefetch < 1 || c.prefetch > 64)
    return Status(StatusCode::kOutOfRange, "prefetch: must be in [1, 64]");
  DatasetReadOptions o;
  o.poses_none = c.poses == "none";
  o.calibration = c.calibration;
  o.calibration_right = c.calibration_right;
  ALIGHT_RETURN_IF_ERROR(DatasetReader::open(c.dataset, o, &reader_));
  if (reader_->num_frames() == 0)
    return Status::make(StatusCode::kInvalidArgument,
                        "%s: no frame to replay (%zu without cam1, %zu outside the poses' time "
                        "range)",
                        reader_->dir().c_str(), reader_->skipped_without_right(),
                        reader_->skipped_outside_poses());
  return Status::ok();
}

std::string ReplaySourceStage::report_text() const {
  if (!reader_) return {};
  std::string s = "replay: " + reader_->dir() + " (" +
                  (reader_->layout() == DatasetLayout::kEuroc ? "EuRoC" : "alight") +
                  " layout), calibration " + reader_->calibration_source() +
                  (reader_->rectifies() ? ", rectified at start" : "") + "\n";
  s += "  frames: " + std::to_string(reader_->num_frames()) + " replayed, " +
       std::to_string(bad_frames()) + " unreadable, " +
       std::to_string(reader_->skipped_without_right()) + " without a cam1 image, " +
       std::to_string(reader_->skipped_outside_poses()) +
       " outside the poses' time range (skipped)\n";
  s += reader_->poses_none()
           ? "  poses: NONE (poses=none): every frame at T_W_B = identity, a rig that does not "
             "move\n"
           : "  poses: " + std::to_string(reader_->poses().size()) + " from the dataset\n";
  return s;
}

std::string ReplaySourceStage::report_json() const {
  if (!reader_) return "null";
  std::string dir;
  for (char ch : reader_->dir()) {
    if (ch == '"' || ch == '\\') dir += '\\';
    if (static_cast<unsigned char>(ch) >= 0x20) dir += ch;
  }
  return std::string("{\"dataset\": \"") + dir + "\", \"layout\": \"" +
         (reader_->layout() == DatasetLayout::kEuroc ? "euroc" : "alight") +
         "\", \"rectified_at_start\": " + (reader_->rectifies() ? "true" : "false") +
         ", \"frames\": " + std::to_string(reader_->num_frames()) +
         ", \"bad_frames\": " + std::to_string(bad_frames()) +
         ", \"skipped_without_right\": " + std::to_string(reader_->skipped_without_right()) +
         ", \"skipped_outside_poses\": " + std::to_string(reader_->skipped_outside_poses()) +
         ", \"poses\": \"" + (reader_->poses_none() ? "none" : "dataset") + "\"}";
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
  // The pool and both queues are sized once here; the queues hold slot indices only.
  const int n = static_cast<int>(config_.prefetch);
  pool_.assign(static_cast<std::size_t>(n), Frame{});
  for (Frame& f : pool_) init_frame(f, rig);
  free_ = slot_queue<int>(n);
  decoded_ = slot_queue<Decoded>(n + 1);
  for (int k = 0; k < n; ++k) (void)free_->try_push(k);
  ended_ = false;
  stopping_.store(false, std::memory_order_relaxed);
  prefetch_ = std::thread([this] { prefetch_loop(); });
  return Status::ok();
}

void ReplaySourceStage::prefetch_loop() {
  int held = -1;  // a slot taken from free_ and not yet handed over
  for (std::size_t i = 0; i < reader_->num_frames(); ++i) {
    for (Backoff wait(kHelperMaxNap); held < 0; wait.pause()) {
      if (stopping_.load(std::memory_order_relaxed)) return;
      if (int* slot = free_->front()) {
        held = *slot;
        free_->pop();
      }
    }
    Status s = reader_->read(i, pool_[static_cast<std::size_t>(held)]);
    if (!s.is_ok()) {
      if (bad_frames_.fetch_add(1, std::memory_order_relaxed) == 0)
        std::fprintf(stderr, "alight: replay: %s (frame skipped)\n", s.message());
      continue;  // the slot is reused for the next frame
    }
    (void)decoded_->try_push(Decoded{held});  // never full: it holds every slot and the end
    held = -1;
  }
  (void)decoded_->try_push(Decoded{-1});
}

void ReplaySourceStage::join_prefetch() {
  if (!prefetch_.joinable()) return;
  stopping_.store(true, std::memory_order_relaxed);
  prefetch_.join();
}

Status ReplaySourceStage::process(engine::Context& ctx) {
  if (ended_) return Status(StatusCode::kEndOfStream, "");
  Decoded* d = decoded_->front();
  for (Backoff wait; d == nullptr; d = decoded_->front()) wait.pause();  // I/O is behind
  if (d->slot < 0) {
    decoded_->pop();
    ended_ = true;
    return Status(StatusCode::kEndOfStream, "");
  }
  auto f = frame.acquire();
  if (!f) return Status(StatusCode::kResourceExhausted, "replay_source: pool exhausted");
  // Hand the decoded buffers to the message and the message's old buffers to the pool: a
  // swap of cv::Mat headers, no copy and no allocation.
  const int slot = d->slot;
  Frame& src = pool_[static_cast<std::size_t>(slot)];
  f->seq = src.seq;
  f->stamp_ns = src.stamp_ns;
  f->pose = src.pose;
  std::swap(f->left, src.left);
  std::swap(f->right, src.right);
  std::swap(f->rgb, src.rgb);
  std::swap(f->depth, src.depth);
  std::swap(f->labels, src.labels);
  decoded_->pop();
  (void)free_->try_push(slot);  // never full: it has room for every slot
  ctx.set_stamp_ns(f->stamp_ns);
  frame.publish(std::move(f));
  return Status::ok();
}

void ReplaySourceStage::stop() {
  join_prefetch();
}

// --- recorder --------------------------------------------------------------------------

RecorderStage::RecorderStage() = default;
RecorderStage::~RecorderStage() {
  join_writer();
}

void RecorderStage::declare(ParamTable<Config>& t) {
  t.add("out_dir", &Config::out_dir, "dataset directory to create");
  t.add("ring", &Config::ring, "frames", "frames buffered between process() and the writer thread",
        1, 256);
  t.add("depth_format", &Config::depth_format,
        "png16_mm: 16-bit PNG in millimetres; tiff_float: 32-bit float TIFF in metres (exact)",
        {"png16_mm", "tiff_float"});
  t.add("poses", &Config::poses,
        "frame: write each frame's pose; none: no pose/data.csv (a source without odometry: its "
        "replay then needs poses=none)",
        {"frame", "none"});
}
Status RecorderStage::configure(const Config& c) {
  config_ = c;
  if (c.ring < 1 || c.ring > 256)
    return Status(StatusCode::kOutOfRange, "ring: must be in [1, 256]");
  return Status::ok();
}
Status RecorderStage::start(engine::StartContext& sc) {
  std::shared_ptr<const RigCalibration> rig;
  ALIGHT_RETURN_IF_ERROR(sc.board().require(kBoardRig, "a driver stage", &rig));
  DatasetWriter::Config wc;
  wc.depth_format =
      config_.depth_format == "tiff_float" ? DepthFormat::kTiffFloat : DepthFormat::kPng16Mm;
  wc.write_poses = config_.poses == "frame";
  ALIGHT_RETURN_IF_ERROR(DatasetWriter::open(config_.out_dir, *rig, wc, &writer_));
  block_when_full_ = sc.deterministic();
  const int n = static_cast<int>(config_.ring);
  ring_.assign(static_cast<std::size_t>(n), RingSlot{});
  for (RingSlot& r : ring_) init_frame(r.frame, *rig);
  free_ = slot_queue<int>(n);
  filled_ = slot_queue<int>(n + 1);
  for (int k = 0; k < n; ++k) (void)free_->try_push(k);
  write_error_ = Status::ok();
  writer_thread_ = std::thread([this] { writer_loop(); });
  return Status::ok();
}

Status RecorderStage::process(engine::Context&) {
  const Frame& f = frame.get();
  int* free_slot = free_->front();
  for (Backoff wait; free_slot == nullptr; free_slot = free_->front()) {
    if (!block_when_full_) {  // live: never stall the graph on the disk
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return Status::ok();
    }
    wait.pause();  // deterministic: back-pressure, every frame is recorded
  }
  const int slot = *free_slot;
  free_->pop();
  RingSlot& r = ring_[static_cast<std::size_t>(slot)];
  r.frame.seq = f.seq;
  r.frame.stamp_ns = f.stamp_ns;
  r.frame.pose = f.pose;
  const cv::Mat* src[5] = {&f.left, &f.right, &f.rgb, &f.depth, &f.labels};
  cv::Mat* dst[5] = {&r.frame.left, &r.frame.right, &r.frame.rgb, &r.frame.depth, &r.frame.labels};
  for (int k = 0; k < 5; ++k) {
    // An absent stream keeps the slot's buffer (so a later frame does not allocate).
    r.has[k] = !src[k]->empty();
    if (r.has[k]) src[k]->copyTo(*dst[k]);
  }
  (void)filled_->try_push(slot);  // never full: it has room for every slot and the end
  return Status::ok();
}

void RecorderStage::writer_loop() {
  for (;;) {
    int* p = filled_->front();
    for (Backoff wait(kHelperMaxNap); p == nullptr; p = filled_->front()) wait.pause();
    const int slot = *p;
    filled_->pop();
    if (slot < 0) return;
    const RingSlot& r = ring_[static_cast<std::size_t>(slot)];
    Frame view;  // headers onto the slot's buffers; absent streams stay empty
    view.seq = r.frame.seq;
    view.stamp_ns = r.frame.stamp_ns;
    view.pose = r.frame.pose;
    const cv::Mat* src[5] = {&r.frame.left, &r.frame.right, &r.frame.rgb, &r.frame.depth,
                             &r.frame.labels};
    cv::Mat* dst[5] = {&view.left, &view.right, &view.rgb, &view.depth, &view.labels};
    for (int k = 0; k < 5; ++k)
      if (r.has[k]) *dst[k] = *src[k];
    Status s = writer_->write_frame(view);
    if (s.is_ok() && config_.poses == "frame") s = writer_->write_pose(view.pose);
    if (s.is_ok())
      recorded_.fetch_add(1, std::memory_order_relaxed);
    else if (write_error_.is_ok())
      write_error_ = s;
    view = Frame{};  // drop the headers before the slot goes back
    (void)free_->try_push(slot);
  }
}

void RecorderStage::join_writer() {
  if (!writer_thread_.joinable()) return;
  // process() no longer runs: this thread may produce on filled_. The end marker goes behind
  // every queued frame, so the writer drains them all first.
  (void)filled_->try_push(-1);
  writer_thread_.join();
}

void RecorderStage::stop() {
  join_writer();
  if (writer_) {
    Status s = writer_->close();
    if (!s.is_ok()) std::fprintf(stderr, "alight: recorder: %s\n", s.message());
    if (!write_error_.is_ok())
      std::fprintf(stderr, "alight: recorder: %s\n", write_error_.message());
    const std::uint64_t dropped = dropped_.load(std::memory_order_relaxed);
    if (dropped > 0)
      std::fprintf(stderr, "alight: recorder: %llu frames dropped (writer behind, ring of %lld)\n",
                   static_cast<unsigned long long>(dropped), static_cast<long long>(config_.ring));
    writer_.reset();
  }
}

void register_driver_stages(engine::StageRegistry& r) {
  r.add<SimSourceStage>("sim_source", "renders a simulated scenario's flight (Frames)");
  r.add<SimFlightStage>("sim_flight",
                        "flies a simulated quadrotor on the mission's commands (Frames, status)");
  r.add<ReplaySourceStage>("replay_source", "replays a recorded dataset (Frames)");
  r.add<RecorderStage>("recorder", "writes Frames as a dataset");
  register_mavlink_stages(r);
#if ALIGHT_WITH_V4L2
  register_v4l2_stages(r);
#endif
#if ALIGHT_WITH_LIBCAMERA
  register_libcamera_stages(r);
#endif
}

}  // namespace alight::drivers

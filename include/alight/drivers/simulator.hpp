// Simulator: renders a deterministic stereo + RGB + odometry world from a Scenario.
//
// ==Outputs per frame== (render(i, frame))
//   left, right  CV_8UC1  rig.left / rig.right size; ideal rectified pair, right camera at
//                         +baseline_m along S.x, no distortion
//   rgb          CV_8UC3  BGR, rig.rgb size, seen through T_RGB_S (not aligned with S)
//   depth        CV_32FC1 metres along S.z of the left camera; 0 where no surface (sky)
//   labels       CV_8UC1  SemanticClass per RGB pixel (ground truth)
//   pose         the *odometry* T_W_B (with the scenario's noise and drift); the images are
//                rendered from the true pose (true_pose(i))
// ==World== a 2.5D height map (cell_m, default 2 cm) over the scenario's extent, with a
//   class and a colour per vertex; rays march through it with a coarse max-height grid
//   (16x16 cells) to skip empty space, starting below an exact per-8x8-pixel-tile bound on
//   the heights the tile's rays can meet (set_reference_caster(true): without the bounds).
//   Overhangs do not exist. Outside the map: a ceiling (indoor) or sky and a far ground plane
//   (outdoor, class background).
// ==Determinism== integer hashing for all noise, own PRNG, no libm in the per-pixel path,
//   built with -ffp-contract=off: identical bytes on any x86-64 machine.
// ==Memory== ~10 bytes per height-map vertex (26 x 10 m at 2 cm: 6.5 MB) plus ray tables;
//   render() allocates nothing once the Frame's buffers have the right size.
// ==Walkers== the scenario's walkers (and its intruder) are cylinders that set_time moves:
//   render(), render_at(), the truth (ground_truth, judge_patch, judge_cell, height_at,
//   class_at, path_clearance) all read the world where set_time last put them (at create:
//   the first frame's time). render(i) does not move them: call set_time(frame_stamp_ns(i))
//   first. Moving a walker updates its region of the world only (tens of microseconds) and
//   gives the bytes of the world built with a static person where it stands; it keeps a
//   copy of the static world under the 32 x 32-vertex tiles walkers reach (~12 bytes per
//   vertex of those tiles).
// ==Thread safety== render() is const on the world and may run concurrently on different
//   Frames; set_time and send_walker change the world and must not overlap a render.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "alight/drivers/scenario.hpp"
#include "alight/frame.hpp"
#include "alight/status.hpp"
#include "alight/types.hpp"

namespace alight::drivers {

// The ground-truth landing map, on the landing map's grid.
//
// ==Format== cell (ix, iy) covers world x in [ix * cell_m, (ix + 1) * cell_m) and y likewise
// (the grid is anchored at the world origin 0,0, so cells line up with the engine's map).
// The image covers ix in [ix0, ix0 + cols) and iy in [iy0, iy0 + rows); image row r holds
// iy = iy0 + rows - 1 - r (north up: +y is image up), column c holds ix = ix0 + c.
// PNG value 255 = safe, 0 = unsafe. A cell is safe iff every height-map sample in it (samples
// at x in [ix * cell_m, (ix + 1) * cell_m), same in y) is of a safe class (is_safe_class) and
// belongs to the terrain (no obstacle), and all of them lie within max_roughness_m of the
// ground plane under the drone, which must tilt by at most max_slope_deg. That plane is the
// least-squares plane through the terrain samples (obstacles left out) of the
// (2·plane_radius_cells + 1)² cells centred on the cell: with the default radius 1, a 0.3 m
// square, the 0.27 m drone's footprint. This is the paper's rule (a point is safe if it lies
// within 0.05 m of a plane tilted at most 15°) with the plane taken at the scale a drone
// rests on. Radius 0 fits one plane per 0.1 m cell, as maps written before the key existed
// did: that also rejects 10 cm facets tilted over 15° that stay within 2 cm of level
// ground, which no landing gear feels (docs/benchmarks.md, "The truth's plane scale").
// The YAML beside the PNG (write_ground_truth) holds cell_m, ix0, iy0, cols, rows, origin_m
// (world x, y of the lower-left corner of the grid), the thresholds, plane_radius_cells, the
// encoding and safe/unsafe counts.
struct GroundTruthMap {
  double cell_m = 0.1;
  int ix0 = 0, iy0 = 0, cols = 0, rows = 0;
  double max_slope_deg = 15.0;
  double max_roughness_m = 0.05;
  int plane_radius_cells = 1;
  std::vector<std::uint8_t> safe;  // row-major as in the image: 1 safe, 0 unsafe
  std::vector<std::uint8_t> cls;   // dominant class of each cell, same layout

  bool is_safe_at(double x_m, double y_m) const;
  // By global cell index (the landing map's GridMap::cell_of); false outside the map.
  bool is_safe_cell(int ix, int iy) const;
  std::size_t count_safe() const;
};

// Writes DIR/map.png (safe mask), DIR/classes.png (dominant class) and DIR/map.yaml.
Status write_ground_truth(const GroundTruthMap& map, const std::string& dir);
Status read_ground_truth(const std::string& dir, GroundTruthMap* out);

namespace sim {
class World;
}

class Simulator {
 public:
  static Status create(const Scenario& scenario, std::unique_ptr<Simulator>* out);
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  const RigCalibration& calibration() const { return calib_; }
  const Scenario& scenario() const { return scenario_; }
  std::size_t num_frames() const { return frame_stamps_ns_.size(); }
  TimeNs frame_stamp_ns(std::size_t index) const { return frame_stamps_ns_[index]; }

  // Every pose of the flight at pose_rate_hz (odometry: with noise and drift) and the truth.
  const std::vector<Pose>& odometry() const { return odometry_; }
  const std::vector<Pose>& true_poses() const { return truth_; }
  Pose true_pose(std::size_t frame_index) const;
  Pose odometry_pose(std::size_t frame_index) const;

  // Renders frame `index` into `out`, reusing its buffers when they have the right size.
  // kOutOfRange past the end.
  Status render(std::size_t index, Frame& out) const;
  // Renders from any true body pose (tests, tools); seq and stamp are copied to out.
  void render_at(const Transform& T_W_B_true, std::uint64_t seq, TimeNs stamp_ns, Frame& out) const;

  GroundTruthMap ground_truth(double cell_m = 0.1, double max_slope_deg = 15.0,
                              double max_roughness_m = 0.05, int plane_radius_cells = 1) const;

  // Tests: render with the slow reference ray caster (a full hierarchical march from the top of
  // the map for every pixel, no tile bounds, no short march); the images must agree.
  void set_reference_caster(bool on) { reference_caster_ = on; }

  // The truth's test applied to a whole landing patch [x0, x1) × [y0, y1) in W: every
  // height-map sample of a safe class and no obstacle, and one least-squares plane through all
  // of them within max_slope_deg and max_roughness_m (the paper's limits for the plane the
  // drone lands on). The per-cell truth (ground_truth()) fits its plane over each cell's
  // 0.3 m neighbourhood instead, so on bumpy ground it can call cells unsafe inside a patch
  // that passes this test, and the other way round.
  struct PatchVerdict {
    bool safe = false;
    bool classes_ok = false;  // every sample of a safe class, no obstacle
    double slope_deg = 0.0;
    double roughness_m = 0.0;  // largest residual from the plane
  };
  PatchVerdict judge_patch(double x0_m, double y0_m, double x1_m, double y1_m,
                           double max_slope_deg = 15.0, double max_roughness_m = 0.05) const;
  // The per-cell truth's verdict on cell (ix, iy) of a cell_m grid, with the slope of its
  // plane and the largest residual of its own samples: ground_truth() is this for every cell.
  // `alight eval sites --cells` uses it to say which test a cell fails.
  PatchVerdict judge_cell(int ix, int iy, double cell_m = 0.1, double max_slope_deg = 15.0,
                          double max_roughness_m = 0.05, int plane_radius_cells = 1) const;

  // The flight's closest approach to the world below it: over every true pose, the pose's
  // height minus the highest terrain or obstacle point within radius_m (horizontally) of it,
  // sampled on the world's height-map cells. A survey that passes under 1 m over a tree top
  // is not a flight a pilot would plan (and its camera then sees the crown nearer than the
  // stereo search range allows), so tools report it and the shipped scenarios are tested.
  // The clearance a shipped flight must keep, within kClearanceRadiusM of the drone (its
  // half-width plus a margin): the paper's hall flights pass 0.5 m over their tallest boxes.
  // `alight sim` warns below it and the shipped-scenario test requires it.
  static constexpr double kClearanceRadiusM = 0.5;
  static constexpr double kMinClearanceM = 0.5;
  struct Clearance {
    double min_m = 0.0;
    Eigen::Vector3d at_W = Eigen::Vector3d::Zero();  // the pose where it occurs
  };
  Clearance path_clearance(double radius_m) const;

  // Height (m) and class of the world at (x, y); for tests and tools.
  double height_at(double x_m, double y_m) const;
  SemanticClass class_at(double x_m, double y_m) const;

  // Walkers: the scenario's walkers in order, then its intruder (if any).
  std::size_t num_walkers() const { return walkers_.size(); }
  // Moves every walker to where its script puts it at stamp t (its time: t - frame_stamp_ns(0),
  // before which nobody walks): the walkers' positions are a pure function of t, the scenario
  // and the send_walker calls, whatever the order or spacing of the set_time calls.
  void set_time(TimeNs t);
  // From stamp t_start on, walker k leaves its script: from where the script puts it at
  // t_start it walks straight to (x, y) at its speed_mps and stays there (an intruder still
  // parked appears Intruder::start_offset_m from (x, y) instead, on the side of the world's
  // centre where its way onto (x, y) is clear of obstacles if one is). Before t_start its
  // script is unchanged; a later send_walker overrides an earlier one from its own t_start.
  // Takes effect at the next set_time.
  void send_walker(std::size_t k, double x_m, double y_m, TimeNs t_start);
  // Where walker k stands (as of the last set_time); an intruder still parked is off the map.
  Eigen::Vector2d walker_position(std::size_t k) const { return walkers_[k].at; }
  // The intruder's walker index, if the scenario has one (its spec: scenario().intruder).
  std::optional<std::size_t> intruder_walker() const { return intruder_; }
  // Horizontal distance (m) from (x, y) to the nearest person: the edge of a walker (as of
  // the last set_time; a parked intruder is nowhere) or of a static obstacle of class
  // people_animals; 0 inside one, +infinity when there is none. A touchdown with a person
  // within kPersonClearanceM is unsafe, whatever the ground under it.
  static constexpr double kPersonClearanceM = 0.5;
  double nearest_person_m(double x_m, double y_m) const;

 private:
  Simulator();
  // A walker's script: its spec, then the legs send_walker added (in call order).
  struct WalkerLeg {
    TimeNs t_start = 0;
    Eigen::Vector2d from = Eigen::Vector2d::Zero(), to = Eigen::Vector2d::Zero();
  };
  struct WalkerScript {
    Walker spec;
    bool parked = false;  // the intruder before it is sent: off the map
    std::vector<WalkerLeg> legs;
    Eigen::Vector2d at = Eigen::Vector2d::Zero();  // where it stands now
    bool visible = false;                          // at is on the map's side (not parked)
    bool placed = false;                           // the world holds it at `at`
  };
  // Where walker k's script puts it at stamp t; *visible = false while parked.
  Eigen::Vector2d script_position(const WalkerScript& w, TimeNs t, bool* visible) const;
  Status add_walkers();  // create(): the scenario's walkers and intruder, at the first frame
  Eigen::Vector2d intruder_entry(const Walker& spec, double offset_m, double x, double y) const;
  std::vector<WalkerScript> walkers_;
  std::optional<std::size_t> intruder_;
  Eigen::Vector2d park_ = Eigen::Vector2d::Zero();  // off the map
  Scenario scenario_;
  RigCalibration calib_;
  std::unique_ptr<sim::World> world_;
  std::vector<Pose> truth_, odometry_;
  std::vector<TimeNs> frame_stamps_ns_;
  std::vector<std::size_t> frame_pose_index_;  // frame -> index into truth_/odometry_
  // Per-pixel ray directions in each camera's frame, z = 1.
  std::vector<float> rays_left_, rays_rgb_;
  bool reference_caster_ = false;
};

// Builds the rig calibration a scenario describes (also used by tools).
RigCalibration make_calibration(const CameraRigSpec& rig);

}  // namespace alight::drivers

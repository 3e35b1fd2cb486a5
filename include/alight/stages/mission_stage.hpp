// mission — the landing mission's state machine: it flies the survey, picks the site, flies
// the min-snap approach, descends while re-assessing, and touches down, or aborts and
// re-plans, or gives up and holds. Every transition carries its reason.
//
// Datasheet
//   inputs   status (VehicleStatus, the vehicle's frame), update (GridUpdate: reads the map in
//            place, so it runs on the grid's thread), site (Site, optional: assess's best)
//   outputs  command (VehicleCommand, one per frame it handles; close the loop with a
//            delayed edge to the vehicle; has_site and site_W name the site it is landing on
//            from the approach to the touchdown)
//   survey   the scenario's path, until it ends, or until survey_max_s, or from survey_min_s
//            on as soon as assess's best site is safe on the map with site_clearance_m to the
//            nearest unsafe or unknown cell (its J_un): a site good enough to go for
//   states   takeoff → survey → select → approach → descend ⇄ recheck → touchdown → landed;
//            from approach, descend, recheck and touchdown: abort (climb back to the cruise
//            height over the point, then select again); select with no safe site: hold
//            (select_wait_s) then give_up (climb to cruise height and hold: the flight ends);
//            after max_aborts aborts: give_up; a crash reported by the vehicle: crashed;
//            a lost autopilot link (VehicleStatus::link_lost): hold where it is, and plan
//            nothing while it lasts (on the ground before take-off it just waits); when the
//            link is back the hold's rules apply, its select_wait_s counted from then
//   checks   every frame from the approach down to the last checkpoint, each cell of the
//            chosen patch is safe (p ≥ 0.95 and flat), unsafe (terrain hazard, or p < 0.5:
//            evidence of danger, whatever else says) or uncertain (neither). One unsafe cell
//            aborts at once. Uncertain is not unsafe, and not safe either: the descent stops
//            and holds (recheck) until the patch is all safe again, and aborts if it is not
//            within recheck_max_s. At each checkpoint (check_high_m, then the low one) it
//            holds at least recheck_s while the map sharpens; at the first, check_high_m (2 m,
//            the last height out of a standing person's reach), check_high_hold_s (2 s) while
//            the guard watches the ring: someone walking in then is seen, and the drone
//            climbs away, before it comes down within their reach. The low checkpoint is
//            check_low_m, or 1.5 times the stereo's nearest range (f·B / max_disparity_px,
//            from the rig) when that is higher: nearer, the matcher cannot see the ground
//            right. Below it the mission is committed (the site is out of the stereo's range).
//            The ground reported under the vehicle in any airborne state is landed.
//   guard    the hover over the site (cruise_height_m, 3 m) is out of a standing person's
//            reach, and a down-looking 73° view from it covers 2.2 m around the site: whoever
//            walks in during the descent is in view before the drone is within their reach
//            (from 2 m it sees 1.5 m around, and a person walking at 1.2 m/s reaches it first);
//            below guard_below_m above the site (where a standing person reaches the drone)
//            the ring guard_m wide around the patch is watched too: guard_new_cells more
//            unsafe cells there standing guard_tall_m above the site (tall enough to reach
//            the drone; the map sharpening near the ground only adds low ones) than when the
//            drone came below that height (someone walking
//            in, who reaches the patch, and the drone, a second later) abort at once. So do
//            guard_new_cells cells of the ring or the patch that were flat when the drone
//            came below that height and whose fused height has risen guard_rise_m since,
//            whatever their label, verdict or height: a person's legs, seen at the edge of
//            a low view long before the head, raise the ground they step on (the grid
//            replaces a cell's height when a sample leaves its gate), while the map
//            sharpening moves flat ground by centimetres. The flat cells' heights are kept
//            in a window of kGuardWindowSide cells a side around the patch, reserved at start
//   abort    climbs to abort_height_m above the site (above a standing person), then selects
//            again; over the site (under 0.3 m/s sideways) at once from the vehicle's state
//            at max_speed_mps and abort_accel_mps2, with no braking leg first (the climb
//            reverses a slow descent on the spot), elsewhere braking first as any leg does.
//            For taboo_s after it, no site within taboo_m of the aborted one is chosen (what
//            made the abort, a person walking in, may not be on the map yet); the last 8
//            aborted sites are kept
//   plans    one fixed-size min-snap segment per leg (kernels::plan_snap_segment), from the
//            vehicle's estimated state; moving faster than 0.3 m/s, a leg first brakes to rest
//            (a hold where it is, until it moves slower than 0.2 m/s): a single segment from a
//            moving state to a point behind it overshoots by more the longer it takes; the
//            approach flies at max(current height, site + cruise_height_m); the last leg ends
//            touchdown_overshoot_m below the site, still descending at touchdown_speed_mps, so
//            that contact is certain
//   report   outcome, transitions with times and reasons, aborts, the final site; as trace
//            events, one instant per transition named after the new state
//   memory   process() allocates nothing: fixed-size plans, a fixed transition log (64;
//            later ones are counted)
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "alight/engine/registry.hpp"
#include "alight/engine/reporter.hpp"
#include "alight/engine/stage.hpp"
#include "alight/flight.hpp"
#include "alight/messages.hpp"

namespace alight::stages {

enum class MissionState : std::uint8_t {
  kTakeoff,
  kSurvey,
  kSelect,
  kHold,
  kApproach,
  kDescend,
  kRecheck,
  kTouchdown,
  kLanded,
  kAbort,
  kGiveUp,
  kCrashed,
};
const char* to_string(MissionState s);

class MissionStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config {
    double cruise_height_m = 3.0;
    double check_high_m = 2.0;
    double check_high_hold_s = 2.0;
    double check_low_m = 0.7;
    double recheck_s = 0.5;
    double max_speed_mps = 1.5;
    double max_accel_mps2 = 1.0;
    double descent_speed_mps = 0.4;
    double touchdown_speed_mps = 0.25;
    double touchdown_overshoot_m = 0.15;
    double select_wait_s = 5.0;
    double survey_min_s = 15.0;
    double survey_max_s = 120.0;
    double site_clearance_m = 0.4;
    std::int64_t max_aborts = 6;
    double recheck_max_s = 4.0;
    double guard_m = 2.0;
    double guard_below_m = 2.5;
    double guard_tall_m = 0.5;
    std::int64_t guard_new_cells = 5;
    double guard_rise_m = 0.3;
    double abort_height_m = 3.0;
    double abort_accel_mps2 = 3.0;
    double taboo_m = 1.0;
    double taboo_s = 5.0;
    double max_disparity_px = 64.0;  // the disparity stage's search range (num_disparities)
  };
  MissionStage() { update.set_needs_producer_thread(); }
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;

  std::string report_text() const override;
  std::string report_json() const override;

  engine::Input<VehicleStatus> status{this, "status"};
  engine::Input<GridUpdate> update{this, "update"};
  engine::Input<Site> site{this, "site", engine::PortRequirement::kOptional};
  engine::Output<VehicleCommand> command{this, "command"};

  struct Transition {
    double t_s = 0.0;
    MissionState from = MissionState::kTakeoff, to = MissionState::kTakeoff;
    Eigen::Vector3d at_W = Eigen::Vector3d::Zero();    // the vehicle
    Eigen::Vector3d site_W = Eigen::Vector3d::Zero();  // the target site then
    std::array<char, 120> reason{};
  };
  MissionState state() const { return state_; }
  int aborts() const { return aborts_; }
  const kernels::LandingSite& target() const { return target_; }
  int transitions() const { return log_n_; }
  const Transition& transition(int i) const { return log_[i]; }

 private:
  void go(MissionState to, const char* fmt, ...) __attribute__((format(printf, 3, 4)));
  // Plans the leg from the vehicle's state to `end` (end_velocity along z only); false (and
  // a give-up) if the planner refuses.
  bool plan_leg(const Eigen::Vector3d& end, double end_vz, double max_speed);
  // One segment from the vehicle's state to `end` (plan_leg brakes first when moving).
  bool solve_leg(const Eigen::Vector3d& end, double end_vz, double max_speed, double max_accel);
  // A new plan from now: mode, the point it ends (or holds) at, the current yaw.
  void new_command(VehicleCommand::Mode mode, const Eigen::Vector3d& hold_W);
  double height_above_site() const { return position_.z() - target_.position_W.z(); }
  bool leg_done() const;
  // status.link_lost: hold where it is (a transition to hold when flying), plan nothing.
  Status hold_for_link();
  Status publish_command();

  Config config_;
  MissionState state_ = MissionState::kTakeoff;
  bool entered_ = false;  // the current state's entry action ran
  TimeNs now_ns_ = 0, t_start_ns_ = -1, state_since_ns_ = 0;
  Eigen::Vector3d position_ = Eigen::Vector3d::Zero(), velocity_ = Eigen::Vector3d::Zero();
  double yaw_ = 0.0;
  VehicleStatus status_;
  kernels::LandingSite latest_site_, target_;
  VehicleCommand cmd_;
  std::uint32_t plan_id_ = 0;
  // The leg to fly once the braking leg before it is flown.
  struct Leg {
    Eigen::Vector3d end = Eigen::Vector3d::Zero();
    double end_vz = 0.0, max_speed = 0.0;
  };
  Leg pending_;
  bool has_pending_ = false;
  // The patch's cells, by verdict (see "checks").
  struct PatchCheck {
    int safe = 0, unsafe = 0, uncertain = 0, hazard = 0;
  };
  PatchCheck check_patch(const kernels::GridMap* map, const kernels::LandingSite& s) const;
  // Unsafe cells in the ring guard_m wide around the patch: something walking in shows here
  // before it reaches the patch, and under the drone.
  int guard_unsafe(const kernels::GridMap* map, const kernels::LandingSite& s) const;
  int guard_baseline_ = 0;  // guard_unsafe when the drone came below guard_below_m
  bool guard_armed_ = false;
  // The watched window (the patch and its ring, clipped to kGuardWindowSide a side) and the
  // fused height of each of its cells that was flat when the guard armed (NaN otherwise).
  static constexpr int kGuardWindowSide = 256;
  struct GuardWindow {
    std::int32_t min_x = 0, min_y = 0, side_x = 0, side_y = 0;
  };
  GuardWindow guard_window(const kernels::GridMap& map, const kernels::LandingSite& s) const;
  void arm_guard_heights(const kernels::GridMap* map, const kernels::LandingSite& s);
  // Cells of the window, flat at arming, whose fused height has risen guard_rise_m since.
  int guard_risen(const kernels::GridMap* map, const kernels::LandingSite& s) const;
  std::vector<float> guard_ref_m_;  // kGuardWindowSide² heights, reserved at start
  GuardWindow guard_ref_window_;
  // The last aborted sites, and when (t_ns < 0: none).
  struct Taboo {
    Eigen::Vector3d site_W = Eigen::Vector3d::Zero();
    TimeNs t_ns = -1;
  };
  std::array<Taboo, 8> taboo_{};
  std::uint32_t taboo_next_ = 0;
  bool near_taboo(const Eigen::Vector3d& p) const;
  double checkpoint_height(int k) const { return k == 0 ? config_.check_high_m : low_check_m_; }
  // How long the current recheck holds: check_high_hold_s at the first checkpoint.
  double checkpoint_hold_s() const {
    return at_checkpoint_ && checkpoint_ == 0
               ? std::max(config_.recheck_s, config_.check_high_hold_s)
               : config_.recheck_s;
  }

  int checkpoint_ = 0;          // the checkpoint the descent goes to: 0 high, 1 low, 2 ground
  bool at_checkpoint_ = false;  // the current recheck holds at checkpoint_ (not mid-leg)
  double low_check_m_ = 0.7;
  int aborts_ = 0;
  bool finished_ = false;
  bool link_lost_ = false;
  std::array<Transition, 64> log_{};
  int log_n_ = 0, log_dropped_ = 0;
};

}  // namespace alight::stages

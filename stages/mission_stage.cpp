// The landing mission's state machine (see mission_stage.hpp).
#include "alight/stages/mission_stage.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <sstream>

#include "alight/engine/trace.hpp"

namespace alight::stages {

using engine::ParamTable;

const char* to_string(MissionState s) {
  switch (s) {
    case MissionState::kTakeoff:
      return "takeoff";
    case MissionState::kSurvey:
      return "survey";
    case MissionState::kSelect:
      return "select";
    case MissionState::kHold:
      return "hold";
    case MissionState::kApproach:
      return "approach";
    case MissionState::kDescend:
      return "descend";
    case MissionState::kRecheck:
      return "recheck";
    case MissionState::kTouchdown:
      return "touchdown";
    case MissionState::kLanded:
      return "landed";
    case MissionState::kAbort:
      return "abort";
    case MissionState::kGiveUp:
      return "give_up";
    case MissionState::kCrashed:
      return "crashed";
  }
  return "?";
}

namespace {
// The terminal view of the mission, as `alight mission` reports it.
const char* outcome_of(MissionState s) {
  switch (s) {
    case MissionState::kLanded:
      return "landed";
    case MissionState::kGiveUp:
      return "gave_up";
    case MissionState::kCrashed:
      return "crashed";
    default:
      return "failed";
  }
}

void json_string(std::ostringstream& os, const char* s) {
  os << '"';
  for (; *s; ++s) {
    if (*s == '"' || *s == '\\') os << '\\';
    os << *s;
  }
  os << '"';
}
}  // namespace

void MissionStage::declare(ParamTable<Config>& t) {
  t.add("cruise_height_m", &Config::cruise_height_m, "m",
        "hover height above the site before the descent", 0.5, 50);
  t.add("check_high_m", &Config::check_high_m, "m", "first re-assessment height above the site",
        0.2, 50);
  t.add("check_low_m", &Config::check_low_m, "m", "last re-assessment height above the site", 0.2,
        50);
  t.add("check_high_hold_s", &Config::check_high_hold_s, "s",
        "hold at the first checkpoint, the last height out of a person's reach, while the guard "
        "watches the ring",
        0, 60);
  t.add("recheck_s", &Config::recheck_s, "s", "hold at each checkpoint while the map sharpens", 0,
        30);
  t.add("max_speed_mps", &Config::max_speed_mps, "m/s", "approach speed limit", 0.1, 20);
  t.add("max_accel_mps2", &Config::max_accel_mps2, "m/s^2", "acceleration limit of every leg", 0.1,
        20);
  t.add("descent_speed_mps", &Config::descent_speed_mps, "m/s", "descent speed limit", 0.05, 5);
  t.add("touchdown_speed_mps", &Config::touchdown_speed_mps, "m/s",
        "vertical speed the last leg still has at the site's height", 0.02, 2);
  t.add("touchdown_overshoot_m", &Config::touchdown_overshoot_m, "m",
        "the last leg ends this far below the site, so that contact is certain", 0, 1);
  t.add("select_wait_s", &Config::select_wait_s, "s",
        "hold this long for a safe site after the survey before giving up", 0, 600);
  t.add("max_aborts", &Config::max_aborts, "", "aborts before the mission gives up", 0, 100);
  t.add("recheck_max_s", &Config::recheck_max_s, "s",
        "longest hold for an uncertain patch to turn safe before aborting", 0, 600);
  t.add("max_disparity_px", &Config::max_disparity_px, "px",
        "the disparity search range: sets the stereo's nearest range for the low checkpoint", 1,
        1024);
  t.add("guard_m", &Config::guard_m, "m", "width of the watched ring around the patch", 0, 10);
  t.add("guard_below_m", &Config::guard_below_m, "m",
        "the ring is watched below this height above the site", 0, 50);
  t.add("guard_tall_m", &Config::guard_tall_m, "m",
        "the ring counts unsafe cells whose top is this far above the site", 0, 10);
  t.add("guard_new_cells", &Config::guard_new_cells, "cells",
        "new unsafe cells in the ring (since the descent began) that abort it", 1, 10000);
  t.add("guard_rise_m", &Config::guard_rise_m, "m",
        "a watched cell, flat when the guard armed, whose height rose this much counts as new",
        0.05, 10);
  t.add("abort_height_m", &Config::abort_height_m, "m",
        "an abort climbs (at max_speed_mps) to this height above the site", 0.5, 50);
  t.add("taboo_m", &Config::taboo_m, "m",
        "no site is chosen this close to one aborted less than taboo_s ago", 0, 20);
  t.add("taboo_s", &Config::taboo_s, "s", "how long an aborted site keeps others away", 0, 600);
  t.add("abort_accel_mps2", &Config::abort_accel_mps2, "m/s^2",
        "acceleration limit of the abort's climb", 0.1, 20);
  t.add("survey_min_s", &Config::survey_min_s, "s", "the survey flies at least this long", 0, 3600);
  t.add("survey_max_s", &Config::survey_max_s, "s", "the survey flies at most this long", 1, 7200);
  t.add("site_clearance_m", &Config::site_clearance_m, "m",
        "a site this clear of unsafe or unknown cells (J_un) ends the survey early", 0, 10);
}

Status MissionStage::configure(const Config& c) {
  if (!(c.check_low_m < c.check_high_m && c.check_high_m < c.cruise_height_m))
    return Status(StatusCode::kInvalidArgument,
                  "check_low_m < check_high_m < cruise_height_m is needed (the descent's "
                  "checkpoints lie between the hover point and the site)");
  config_ = c;
  return Status::ok();
}

Status MissionStage::start(engine::StartContext& sc) {
  low_check_m_ = config_.check_low_m;
  if (auto rig = sc.board().get<RigCalibration>(kBoardRig)) {
    const double nearest = rig->left.fx * rig->baseline_m / config_.max_disparity_px;
    low_check_m_ = std::max(low_check_m_, 1.5 * nearest);
  }
  if (!(low_check_m_ < config_.check_high_m))
    return Status::make(StatusCode::kInvalidArgument,
                        "the stereo's nearest range puts the low checkpoint at %.2f m, not below "
                        "check_high_m = %.2f m: raise check_high_m",
                        low_check_m_, config_.check_high_m);
  guard_ref_m_.assign(static_cast<std::size_t>(kGuardWindowSide) * kGuardWindowSide, NAN);
  return Status::ok();
}

MissionStage::PatchCheck MissionStage::check_patch(const kernels::GridMap* map,
                                                   const kernels::LandingSite& site) const {
  PatchCheck c;
  if (!map || !site.found || site.patch.empty()) {
    c.uncertain = 1;
    return c;
  }
  for (std::int32_t y = site.patch.min_y; y <= site.patch.max_y; ++y)
    for (std::int32_t x = site.patch.min_x; x <= site.patch.max_x; ++x) {
      const bool hazard = map->terrain(x, y) == kernels::Terrain::kHazard;
      const double p = map->probability_safe(x, y);  // NaN when unknown
      if (map->is_safe(x, y))
        ++c.safe;
      else if (hazard || p < 0.5)
        ++c.unsafe;
      else
        ++c.uncertain;
      c.hazard += hazard;
    }
  return c;
}

int MissionStage::guard_unsafe(const kernels::GridMap* map,
                               const kernels::LandingSite& site) const {
  if (!map || !site.found || site.patch.empty()) return 0;
  const auto r =
      static_cast<std::int32_t>(std::lround(config_.guard_m / map->config().cell_size_m));
  int n = 0;
  for (std::int32_t y = site.patch.min_y - r; y <= site.patch.max_y + r; ++y)
    for (std::int32_t x = site.patch.min_x - r; x <= site.patch.max_x + r; ++x) {
      if (x >= site.patch.min_x && x <= site.patch.max_x && y >= site.patch.min_y &&
          y <= site.patch.max_y)
        continue;
      // Tall (and so a danger to the drone over the site), unsafe cells only: the map
      // sharpening near the ground turns low edges into hazards as the drone comes down.
      kernels::GridMap::Elevation e;
      if (!map->elevation(x, y, &e) ||
          e.mean_m + e.top_above_m < site.position_W.z() + config_.guard_tall_m)
        continue;
      const double p = map->probability_safe(x, y);
      n += map->terrain(x, y) == kernels::Terrain::kHazard || p < 0.5;
    }
  return n;
}

bool MissionStage::near_taboo(const Eigen::Vector3d& p) const {
  for (const Taboo& t : taboo_)
    if (t.t_ns >= 0 && now_ns_ - t.t_ns < static_cast<TimeNs>(config_.taboo_s * 1e9) &&
        (p - t.site_W).head<2>().norm() < config_.taboo_m)
      return true;
  return false;
}

MissionStage::GuardWindow MissionStage::guard_window(const kernels::GridMap& map,
                                                     const kernels::LandingSite& site) const {
  const auto r = static_cast<std::int32_t>(std::lround(config_.guard_m / map.config().cell_size_m));
  GuardWindow w;
  const std::int32_t cx = site.patch.min_x + (site.patch.max_x - site.patch.min_x) / 2;
  const std::int32_t cy = site.patch.min_y + (site.patch.max_y - site.patch.min_y) / 2;
  w.side_x = std::min(site.patch.max_x - site.patch.min_x + 1 + 2 * r, kGuardWindowSide);
  w.side_y = std::min(site.patch.max_y - site.patch.min_y + 1 + 2 * r, kGuardWindowSide);
  // The ring around the patch; a window clipped to kGuardWindowSide stays centred on it.
  w.min_x = w.side_x == kGuardWindowSide ? cx - w.side_x / 2 : site.patch.min_x - r;
  w.min_y = w.side_y == kGuardWindowSide ? cy - w.side_y / 2 : site.patch.min_y - r;
  return w;
}

void MissionStage::arm_guard_heights(const kernels::GridMap* map,
                                     const kernels::LandingSite& site) {
  std::fill(guard_ref_m_.begin(), guard_ref_m_.end(), NAN);
  guard_ref_window_ = {};
  if (!map || !site.found || site.patch.empty()) return;
  guard_ref_window_ = guard_window(*map, site);
  const GuardWindow& w = guard_ref_window_;
  for (std::int32_t j = 0; j < w.side_y; ++j)
    for (std::int32_t i = 0; i < w.side_x; ++i) {
      kernels::GridMap::Elevation e;
      const std::int32_t x = w.min_x + i, y = w.min_y + j;
      if (map->terrain(x, y) == kernels::Terrain::kFlat && map->elevation(x, y, &e))
        guard_ref_m_[static_cast<std::size_t>(j) * kGuardWindowSide + i] = e.mean_m;
    }
}

int MissionStage::guard_risen(const kernels::GridMap* map, const kernels::LandingSite& site) const {
  if (!map || !site.found || site.patch.empty()) return 0;
  const GuardWindow& w = guard_ref_window_;
  int n = 0;
  for (std::int32_t j = 0; j < w.side_y; ++j)
    for (std::int32_t i = 0; i < w.side_x; ++i) {
      const float ref = guard_ref_m_[static_cast<std::size_t>(j) * kGuardWindowSide + i];
      kernels::GridMap::Elevation e;
      if (std::isnan(ref) || !map->elevation(w.min_x + i, w.min_y + j, &e)) continue;
      n += e.mean_m - ref >= config_.guard_rise_m;
    }
  return n;
}

void MissionStage::go(MissionState to, const char* fmt, ...) {
  if (log_n_ < static_cast<int>(log_.size())) {
    Transition& tr = log_[log_n_++];
    tr.t_s = t_start_ns_ >= 0 ? (now_ns_ - t_start_ns_) / 1e9 : 0.0;
    tr.from = state_;
    tr.to = to;
    tr.at_W = position_;
    tr.site_W = target_.position_W;
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(tr.reason.data(), tr.reason.size(), fmt, args);
    va_end(args);
  } else {
    ++log_dropped_;
  }
  engine::trace_emit('i', to_string(to), static_cast<std::int64_t>(plan_id_));
  state_ = to;
  state_since_ns_ = now_ns_;
  entered_ = false;
}

bool MissionStage::plan_leg(const Eigen::Vector3d& end, double end_vz, double max_speed) {
  constexpr double kBrakeAboveMps = 0.3;
  const double v = velocity_.norm();
  if (v <= kBrakeAboveMps) {
    has_pending_ = false;
    return solve_leg(end, end_vz, max_speed, config_.max_accel_mps2);
  }
  pending_ = {end, end_vz, max_speed};
  has_pending_ = true;
  // Brake by holding where it is: the position loop stops the vehicle within its own limits
  // (4 m/s², 30°), sooner than a planned segment at max_accel_mps2 would (a survey at 2 m/s
  // runs 1.5 m from a wall). (A segment whose time the planner stretches instead runs far past
  // its end before it comes back.)
  new_command(VehicleCommand::Mode::kHold, position_);
  return true;
}

void MissionStage::new_command(VehicleCommand::Mode mode, const Eigen::Vector3d& hold_W) {
  cmd_.mode = mode;
  cmd_.hold_W = hold_W;
  cmd_.t0_ns = now_ns_;
  cmd_.yaw_rad = yaw_;
  cmd_.plan_id = ++plan_id_;
}

bool MissionStage::solve_leg(const Eigen::Vector3d& end, double end_vz, double max_speed,
                             double max_accel) {
  kernels::TrajectoryState start, goal;
  start.position = position_;
  start.velocity = velocity_;
  goal.position = end;
  goal.velocity = Eigen::Vector3d(0, 0, end_vz);
  bool met = false;
  const Status s =
      kernels::plan_snap_segment(start, goal, {max_speed, max_accel, 0.5}, &cmd_.segment, &met);
  if (!s.is_ok()) return false;
  new_command(VehicleCommand::Mode::kTrajectory, end);
  return true;
}

bool MissionStage::leg_done() const {
  if (has_pending_) return false;
  return cmd_.mode != VehicleCommand::Mode::kTrajectory ||
         now_ns_ >= cmd_.t0_ns + static_cast<TimeNs>(cmd_.segment.duration_s * 1e9);
}

Status MissionStage::process(engine::Context& ctx) {
  now_ns_ = ctx.header().stamp_ns;
  if (t_start_ns_ < 0) t_start_ns_ = now_ns_;
  status_ = status.get();
  position_ = status_.odometry.T_W_B.translation();
  velocity_ = status_.velocity_W;
  {
    const Eigen::Matrix3d R = status_.odometry.T_W_B.linear();
    yaw_ = std::atan2(R(1, 0), R(0, 0));
  }
  if (site.has()) latest_site_ = site.get().site;
  if (status_.link_lost) return hold_for_link();
  if (link_lost_) {
    link_lost_ = false;
    state_since_ns_ = now_ns_;  // a hold's select_wait_s counts from the link's return
  }
  const kernels::GridMap* map = update.get().map;
  const auto site_safe = [&](const kernels::LandingSite& s) {
    return map && kernels::site_still_safe(*map, s);
  };
  // A site within taboo_m of one aborted less than taboo_s ago is not chosen (whatever made
  // the abort, a person walking in, may not be on the map yet).
  const auto site_usable = [&](const kernels::LandingSite& s) {
    return site_safe(s) && !near_taboo(s.position_W);
  };
  if (status_.crashed && state_ != MissionState::kCrashed) {
    go(MissionState::kCrashed, "the vehicle reports a collision");
    finished_ = true;
  }

  // A state's entry action runs in the frame it is entered; a transition it makes runs the
  // next state's entry at once (bounded: a plan never needs more than a few).
  // A braking leg flown: the leg it prepared starts now, from the vehicle's state at rest.
  if (has_pending_ && (velocity_.norm() < 0.2 || now_ns_ - cmd_.t0_ns > 4 * kNsPerSec)) {
    has_pending_ = false;
    if (!solve_leg(pending_.end, pending_.end_vz, pending_.max_speed, config_.max_accel_mps2))
      go(MissionState::kGiveUp, "no plan after braking");
  }
  for (int hop = 0; hop < 6; ++hop) {
    const MissionState before = state_;
    const bool entering = !entered_;
    entered_ = true;
    // Below the last checkpoint the mission is committed: the stereo's nearest range (its
    // disparity search) leaves the site's cells unseen, so the map no longer speaks of them.
    const bool monitored = state_ == MissionState::kApproach || state_ == MissionState::kDescend ||
                           state_ == MissionState::kRecheck;
    const bool airborne = state_ != MissionState::kTakeoff && state_ != MissionState::kLanded &&
                          state_ != MissionState::kCrashed;
    if (airborne && status_.on_ground) {
      const double err = (position_ - target_.position_W).head<2>().norm();
      go(MissionState::kLanded, "on the ground, %.3f m from the site's centre", err);
      continue;
    }
    const PatchCheck patch = monitored ? check_patch(map, target_) : PatchCheck{};
    if (monitored && patch.unsafe > 0) {
      go(MissionState::kAbort,
         "%d cells of the site (%.2f, %.2f) turned unsafe (%d terrain hazards) during %s, "
         "%.2f m above it",
         patch.unsafe, target_.position_W.x(), target_.position_W.y(), patch.hazard,
         to_string(before), height_above_site());
      continue;
    }
    if (monitored && state_ != MissionState::kApproach &&
        height_above_site() < config_.guard_below_m) {
      const int guard = guard_unsafe(map, target_);
      if (!guard_armed_) {
        guard_armed_ = true;
        guard_baseline_ = guard;
        arm_guard_heights(map, target_);
      } else if (guard >= guard_baseline_ + config_.guard_new_cells) {
        go(MissionState::kAbort,
           "%d new unsafe cells within %.1f m of the site (something coming in) during %s, "
           "%.2f m above it",
           guard - guard_baseline_, config_.guard_m, to_string(before), height_above_site());
        continue;
      } else if (const int risen = guard_risen(map, target_); risen >= config_.guard_new_cells) {
        go(MissionState::kAbort,
           "%d flat cells within %.1f m of the site rose %.2f m or more (something coming in) "
           "during %s, %.2f m above it",
           risen, config_.guard_m, config_.guard_rise_m, to_string(before), height_above_site());
        continue;
      }
    }
    if (state_ == MissionState::kDescend && patch.uncertain > 0) {
      at_checkpoint_ = false;
      go(MissionState::kRecheck, "%d cells of the site uncertain at %.2f m: holding",
         patch.uncertain, height_above_site());
      continue;
    }
    switch (state_) {
      case MissionState::kTakeoff:
        if (entering && !plan_leg(status_.survey_start_W, 0.0, config_.max_speed_mps)) {
          go(MissionState::kGiveUp, "no take-off plan to the survey's start");
          break;
        }
        if (leg_done() && (position_ - status_.survey_start_W).norm() < 0.3)
          go(MissionState::kSurvey, "at the survey's start, %.2f m up", position_.z());
        break;
      case MissionState::kSurvey:
        if (entering) {
          cmd_.mode = VehicleCommand::Mode::kSurvey;
          has_pending_ = false;
          cmd_.survey_t0_ns = now_ns_;
          cmd_.plan_id = ++plan_id_;
        }
        {
          const double t = (now_ns_ - state_since_ns_) / 1e9;
          if (status_.survey_done) {
            go(MissionState::kSelect, "survey flown");
          } else if (t >= config_.survey_max_s) {
            go(MissionState::kSelect, "survey time up (%.0f s)", config_.survey_max_s);
          } else if (t >= config_.survey_min_s && latest_site_.found &&
                     latest_site_.j_un_m >= config_.site_clearance_m && site_usable(latest_site_)) {
            go(MissionState::kSelect, "a good site after %.1f s: %.2f m clear of anything unsafe",
               t, latest_site_.j_un_m);
          }
        }
        break;
      case MissionState::kSelect:
        if (!latest_site_.found || !site_usable(latest_site_)) {
          go(MissionState::kHold, !latest_site_.found ? "no safe patch on the map yet"
                                  : !site_safe(latest_site_)
                                      ? "the best site is not safe on the map now"
                                      : "the best site is within taboo_m of an aborted one");
          break;
        }
        target_ = latest_site_;
        {
          const Eigen::Vector3d hover(
              target_.position_W.x(), target_.position_W.y(),
              std::max(position_.z(), target_.position_W.z() + config_.cruise_height_m));
          if (!plan_leg(hover, 0.0, config_.max_speed_mps)) {
            go(MissionState::kGiveUp, "no approach plan to (%.2f, %.2f)", hover.x(), hover.y());
            break;
          }
          go(MissionState::kApproach, "site (%.2f, %.2f, %.2f), J = %.3f, %.2f m away",
             target_.position_W.x(), target_.position_W.y(), target_.position_W.z(), target_.cost,
             (hover - position_).norm());
          entered_ = true;  // the plan is made
        }
        break;
      case MissionState::kHold:
        if (entering) {
          cmd_.mode = VehicleCommand::Mode::kHold;
          has_pending_ = false;
          cmd_.hold_W = position_;
          cmd_.yaw_rad = yaw_;
          cmd_.plan_id = ++plan_id_;
        }
        if (latest_site_.found && site_usable(latest_site_))
          go(MissionState::kSelect, "a safe site appeared");
        else if (now_ns_ - state_since_ns_ > static_cast<TimeNs>(config_.select_wait_s * 1e9))
          go(MissionState::kGiveUp, "no safe site after %.1f s of holding", config_.select_wait_s);
        break;
      case MissionState::kApproach:
        if (leg_done()) {
          const double h = height_above_site();
          checkpoint_ = 0;
          if (!plan_leg(target_.position_W + Eigen::Vector3d(0, 0, checkpoint_height(0)), 0.0,
                        config_.descent_speed_mps)) {
            go(MissionState::kGiveUp, "no descent plan");
            break;
          }
          guard_armed_ = false;
          go(MissionState::kDescend, "over the site at %.2f m; descending to %.2f m", h,
             checkpoint_height(0));
          entered_ = true;
        }
        break;
      case MissionState::kDescend:
        if (leg_done()) {
          at_checkpoint_ = true;
          go(MissionState::kRecheck, "at %.2f m above the site: re-assessing for %.1f s",
             height_above_site(), checkpoint_hold_s());
        }
        break;
      case MissionState::kRecheck: {
        if (entering) {
          cmd_.mode = VehicleCommand::Mode::kHold;
          has_pending_ = false;
          cmd_.hold_W = position_;
          cmd_.plan_id = ++plan_id_;
        }
        const double held_s = (now_ns_ - state_since_ns_) / 1e9;
        if (held_s < checkpoint_hold_s()) break;
        if (patch.uncertain > 0) {
          if (held_s > config_.recheck_max_s)
            go(MissionState::kAbort, "%d cells of the site still uncertain after %.1f s at %.2f m",
               patch.uncertain, held_s, height_above_site());
          break;
        }
        if (at_checkpoint_) ++checkpoint_;
        if (checkpoint_ < 2) {
          const double h = checkpoint_height(checkpoint_);
          if (!plan_leg(target_.position_W + Eigen::Vector3d(0, 0, h), 0.0,
                        config_.descent_speed_mps)) {
            go(MissionState::kGiveUp, "no descent plan");
            break;
          }
          go(MissionState::kDescend, "site safe at %.2f m; descending to %.2f m",
             height_above_site(), h);
        } else {
          if (!plan_leg(target_.position_W - Eigen::Vector3d(0, 0, config_.touchdown_overshoot_m),
                        -config_.touchdown_speed_mps, config_.descent_speed_mps)) {
            go(MissionState::kGiveUp, "no touchdown plan");
            break;
          }
          go(MissionState::kTouchdown, "site safe at %.2f m; touching down", height_above_site());
        }
        entered_ = true;
        break;
      }
      case MissionState::kTouchdown:
        break;  // until the vehicle reports the ground (above)
      case MissionState::kLanded:
        cmd_.mode = VehicleCommand::Mode::kMotorsOff;
        cmd_.hold_W = position_;
        finished_ = true;
        break;
      case MissionState::kAbort:
        if (entering) {
          ++aborts_;
          taboo_[taboo_next_++ % taboo_.size()] = {target_.position_W, now_ns_};
          const Eigen::Vector3d up(
              position_.x(), position_.y(),
              std::max(position_.z(), target_.position_W.z() + config_.abort_height_m));
          // Over the site (moving slowly sideways) climb at once, no braking leg first;
          // an abort in the approach's cruise brakes as any leg does.
          bool planned;
          if (velocity_.head<2>().norm() <= 0.3) {
            has_pending_ = false;
            planned = solve_leg(up, 0.0, config_.max_speed_mps, config_.abort_accel_mps2);
          } else {
            planned = plan_leg(up, 0.0, config_.max_speed_mps);
          }
          if (!planned) {
            go(MissionState::kGiveUp, "no climb plan after the abort");
            break;
          }
        }
        if (leg_done()) {
          if (aborts_ > config_.max_aborts)
            go(MissionState::kGiveUp, "%d aborts", aborts_);
          else
            go(MissionState::kSelect, "climbed back to %.2f m after abort %d", position_.z(),
               aborts_);
        }
        break;
      case MissionState::kGiveUp:
        if (entering) {
          const double ground = target_.found ? target_.position_W.z() : position_.z() - 2.0;
          const Eigen::Vector3d up(position_.x(), position_.y(),
                                   std::max(position_.z(), ground + config_.cruise_height_m));
          if (!plan_leg(up, 0.0, config_.descent_speed_mps)) {
            cmd_.mode = VehicleCommand::Mode::kHold;
            has_pending_ = false;
            cmd_.hold_W = position_;
          }
        }
        if (leg_done()) finished_ = true;  // holding at a safe height: the flight may end
        break;
      case MissionState::kCrashed:
        finished_ = true;
        break;
    }
    if (state_ == before && entered_) break;
  }

  return publish_command();
}

Status MissionStage::hold_for_link() {
  if (!link_lost_) {
    link_lost_ = true;
    const bool flying = state_ != MissionState::kLanded && state_ != MissionState::kCrashed &&
                        state_ != MissionState::kGiveUp && state_ != MissionState::kHold &&
                        !(state_ == MissionState::kTakeoff && status_.on_ground);
    if (flying) {
      go(MissionState::kHold, "the link to the autopilot is lost during %s: holding",
         to_string(state_));
      // Hold here now; the hold's entry (go() left it pending) runs when the link is back.
      has_pending_ = false;
      new_command(VehicleCommand::Mode::kHold, position_);
    }
  }
  return publish_command();
}

Status MissionStage::publish_command() {
  auto m = command.acquire();
  if (!m) return Status(StatusCode::kResourceExhausted, "mission: pool exhausted");
  *m = cmd_;
  m->finished = finished_;
  m->has_site = state_ == MissionState::kApproach || state_ == MissionState::kDescend ||
                state_ == MissionState::kRecheck || state_ == MissionState::kTouchdown;
  m->site_W = target_.position_W;
  command.publish(std::move(m));
  return Status::ok();
}

std::string MissionStage::report_text() const {
  std::ostringstream os;
  char line[300];
  std::snprintf(line, sizeof(line), "mission: %s after %d transitions, %d aborts\n",
                outcome_of(state_), log_n_ + log_dropped_, aborts_);
  os << line;
  for (int i = 0; i < log_n_; ++i) {
    const Transition& t = log_[i];
    std::snprintf(line, sizeof(line), "  %7.2f s  %-9s -> %-9s  %s\n", t.t_s, to_string(t.from),
                  to_string(t.to), t.reason.data());
    os << line;
  }
  if (log_dropped_) os << "  (" << log_dropped_ << " later transitions not logged)\n";
  return os.str();
}

std::string MissionStage::report_json() const {
  std::ostringstream os;
  os.precision(6);
  os << "{\"outcome\": \"" << outcome_of(state_) << "\", \"state\": \"" << to_string(state_)
     << "\", \"aborts\": [";
  bool first = true;
  for (int i = 0; i < log_n_; ++i) {
    const Transition& t = log_[i];
    if (t.to != MissionState::kAbort) continue;
    os << (first ? "" : ", ") << "{\"t_s\": " << t.t_s << ", \"height_m\": " << t.at_W.z()
       << ", \"above_site_m\": " << t.at_W.z() - t.site_W.z() << ", \"site\": [" << t.site_W.x()
       << ", " << t.site_W.y() << "], \"reason\": ";
    json_string(os, t.reason.data());
    os << "}";
    first = false;
  }
  os << "], \"transitions\": [";
  for (int i = 0; i < log_n_; ++i) {
    const Transition& t = log_[i];
    os << (i ? ", " : "") << "{\"t_s\": " << t.t_s << ", \"from\": \"" << to_string(t.from)
       << "\", \"to\": \"" << to_string(t.to) << "\", \"at\": [" << t.at_W.x() << ", " << t.at_W.y()
       << ", " << t.at_W.z() << "], \"reason\": ";
    json_string(os, t.reason.data());
    os << "}";
  }
  os << "], \"transitions_not_logged\": " << log_dropped_ << ", \"site\": ";
  if (target_.found)
    os << "[" << target_.position_W.x() << ", " << target_.position_W.y() << ", "
       << target_.position_W.z() << "]";
  else
    os << "null";
  os << "}";
  return os.str();
}

}  // namespace alight::stages

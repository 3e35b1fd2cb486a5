// The messages that close the flight loop: what the vehicle reports for a frame and what the
// mission asks of it. Both are of fixed size, so passing them never allocates.
//
//   vehicle (sim_flight, or an autopilot link) ─VehicleStatus─▶ mission
//   mission ─VehicleCommand─▶ vehicle, over a delayed (feedback) edge
//
// Times are on the frames' clock (Frame::stamp_ns): the simulator's, or the engine's for live
// sources.
#pragma once

#include <cstdint>

#include "alight/engine/digest.hpp"
#include "alight/kernels/min_snap.hpp"
#include "alight/types.hpp"

namespace alight {

struct VehicleStatus {
  Pose odometry;                                             // T_W_B as estimated on board
  Eigen::Vector3d velocity_W = Eigen::Vector3d::Zero();      // estimated
  bool survey_done = false;                                  // the scripted survey is flown
  bool on_ground = false;                                    // resting on the ground
  bool crashed = false;                                      // touched something in flight
  Eigen::Vector3d survey_start_W = Eigen::Vector3d::Zero();  // the survey path's first point
  double survey_duration_s = 0.0;
  // An autopilot link: no HEARTBEAT within its timeout, or no fresh odometry. The state above
  // is not to be trusted and nothing commanded reaches the vehicle: the mission holds.
  bool link_lost = false;
};

struct VehicleCommand {
  enum class Mode : std::uint8_t {
    kSurvey,      // fly the survey path (the scenario's), from survey_t0_ns on
    kHold,        // hold hold_W
    kTrajectory,  // fly `segment` from t0_ns, then hold its end
    kMotorsOff,   // on the ground: stop
  };
  Mode mode = Mode::kHold;
  std::uint32_t plan_id = 0;  // changes with every new plan
  Eigen::Vector3d hold_W = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
  TimeNs t0_ns = 0;         // kTrajectory: when the segment starts
  TimeNs survey_t0_ns = 0;  // kSurvey: when the survey path's time 0 is
  kernels::SnapSegment segment;
  bool finished = false;  // the mission is over (landed or gave up): the flight may end
  // The site the mission is landing on (approach, descent, re-checks, touchdown); an
  // autopilot link sends it as LANDING_TARGET. False before a site is chosen and after an
  // abort.
  bool has_site = false;
  Eigen::Vector3d site_W = Eigen::Vector3d::Zero();
};

inline const char* to_string(VehicleCommand::Mode m) {
  switch (m) {
    case VehicleCommand::Mode::kSurvey:
      return "survey";
    case VehicleCommand::Mode::kHold:
      return "hold";
    case VehicleCommand::Mode::kTrajectory:
      return "trajectory";
    case VehicleCommand::Mode::kMotorsOff:
      return "motors_off";
  }
  return "?";
}

inline void hash_value(engine::Hasher& h, const VehicleStatus& s) {
  h.pod(s.odometry.stamp_ns);
  h.bytes(s.odometry.T_W_B.matrix().data(), sizeof(double) * 16);
  h.bytes(s.velocity_W.data(), sizeof(double) * 3);
  h.pod(s.survey_done);
  h.pod(s.on_ground);
  h.pod(s.crashed);
  h.bytes(s.survey_start_W.data(), sizeof(double) * 3);
  h.pod(s.survey_duration_s);
  h.pod(s.link_lost);
}
inline void hash_value(engine::Hasher& h, const VehicleCommand& c) {
  h.pod(c.mode);
  h.pod(c.plan_id);
  h.bytes(c.hold_W.data(), sizeof(double) * 3);
  h.pod(c.yaw_rad);
  h.pod(c.t0_ns);
  h.pod(c.survey_t0_ns);
  h.pod(c.segment.duration_s);
  h.bytes(c.segment.coeffs.data(), sizeof(double) * c.segment.coeffs.size());
  h.pod(c.finished);
  h.pod(c.has_site);
  h.bytes(c.site_W.data(), sizeof(double) * 3);
}

}  // namespace alight

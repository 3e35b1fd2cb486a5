// sim_flight — the simulator with a quadrotor in it: the mission's commands fly the vehicle
// (drivers/sim/vehicle), and every frame is rendered from the pose it actually flies.
//
// Datasheet
//   inputs   command (VehicleCommand, optional): over a delayed edge from the mission; before
//            the first one the vehicle stays where it is (on the ground at the start)
//   outputs  frame (Frame, as sim_source: images from the flown pose, the odometry pose with
//            the vehicle's drift), status (VehicleStatus: odometry, velocity, survey done,
//            on the ground, crashed)
//   start    on the ground under the survey path's first pose; take-off is the mission's
//   survey   VehicleCommand::kSurvey flies the scenario's path, its time 0 at survey_t0_ns
//   contact  every 5 ms sub-step, the world's highest point under the footprint disc
//            (drone_diameter_m, sampled at its centre and 8 rim points) against the vehicle's
//            lowest point. Contact at under touchdown_speed_mps vertical and
//            touchdown_drift_mps horizontal, with the ground under the disc within step_m
//            (10 cm: a 15° slope spreads 7 cm across 0.27 m), is a touchdown; any other
//            contact is a crash (an obstacle, a wall, a step, too fast). Whether the
//            touchdown point was safe is judged separately, on the true surface.
//   walkers  the scenario's people walk (Simulator::set_time at every frame); an intruder
//            (scenario `intruder:`) walks onto the site when the vehicle descends over it
//            below its trigger height: the leg the vehicle flies ends under it
//   ends     the stream: settle_s after a touchdown or after the mission's last command
//            (VehicleCommand::finished), at a crash, or after max_time_s (a timeout)
//   board    "rig", "ground_truth" (as sim_source)
//   reports  the outcome facts: touchdown point, its verdict on the true surface under the
//            footprint (drivers::Simulator::judge_patch, the paper's 15° and 5 cm; unsafe
//            too with a person within 0.5 m), crash
//            point and speed, time to touchdown, distance flown, peak tilt
//   time     frames are one camera period apart on the simulator's clock from its first
//            stamp; deterministic for a seed (vehicle noise, wind and renders)
//   memory   process() allocates nothing: the vehicle and the renderer work in place
#pragma once

#include <memory>
#include <string>

#include "alight/drivers/simulator.hpp"
#include "alight/drivers/vehicle.hpp"
#include "alight/engine/registry.hpp"
#include "alight/engine/reporter.hpp"
#include "alight/engine/stage.hpp"
#include "alight/flight.hpp"
#include "alight/frame.hpp"

namespace alight::drivers {

class SimFlightStage final : public engine::Stage, public engine::Reporter {
 public:
  struct Config {
    std::string scenario = "graphs/scenarios/hall_high_density_low.yaml";
    double camera_rate_hz = 0.0;  // 0 = the scenario's
    double max_time_s = 300.0;
    double settle_s = 1.0;
    double drone_diameter_m = 0.27;
    double touchdown_speed_mps = 1.0;
    double touchdown_drift_mps = 0.5;
    double step_m = 0.10;
    double max_speed_mps = 3.0;
    double max_tilt_deg = 30.0;
    double gust_std_mps = 0.3;
    double wind_mps = 0.0;  // mean wind speed; its direction comes from the seed
    std::int64_t seed = 1;
    std::int64_t truth_plane_radius_cells = 1;
  };
  static void declare(engine::ParamTable<Config>& t);
  Status configure(const Config& c);
  Status start(engine::StartContext& sc) override;
  Status process(engine::Context& ctx) override;

  std::string report_text() const override;
  std::string report_json() const override;

  engine::Input<VehicleCommand> command{this, "command", engine::PortRequirement::kOptional};
  engine::Output<Frame> frame{this, "frame"};
  engine::Output<VehicleStatus> status{this, "status"};

  // The facts a mission is judged on (valid after the run).
  struct Outcome {
    bool touched_down = false, crashed = false, timed_out = false, finished = false;
    Eigen::Vector3d touchdown_W = Eigen::Vector3d::Zero();
    Simulator::PatchVerdict touchdown_verdict;  // the surface under the footprint
    double person_m = 0.0;                      // nearest person at the touchdown (+inf: none)
    bool touchdown_safe = false;                // the surface is safe and no person within 0.5 m
    bool intruder_sent = false;                 // the scenario's intruder walked onto the site
    double intruder_sent_s = 0.0;
    Eigen::Vector3d intruder_site_W = Eigen::Vector3d::Zero();
    double touchdown_speed_mps = 0.0;
    Eigen::Vector3d crash_W = Eigen::Vector3d::Zero();
    double crash_speed_mps = 0.0;
    double time_s = 0.0;  // to the touchdown or crash, or the whole flight
    double distance_m = 0.0;
    double peak_tilt_deg = 0.0;
    std::int64_t frames = 0;
  };
  const Outcome& outcome() const { return outcome_; }
  const Simulator& simulator() const { return *sim_; }

 private:
  VehicleReference reference(TimeNs t) const;
  // Highest and lowest world points under the footprint disc at (x, y).
  void footprint_heights(double x, double y, double* hi, double* lo) const;
  void check_contact(TimeNs t);
  // The scenario's intruder walks onto the site once the vehicle descends over it below the
  // intruder's trigger height.
  void maybe_send_intruder(TimeNs t);

  Config config_;
  std::unique_ptr<Simulator> sim_;
  std::unique_ptr<Vehicle> vehicle_;
  VehicleCommand latest_;
  bool have_command_ = false;
  bool on_ground_ = true;
  bool airborne_ = false;                                     // has climbed clear since the start
  Eigen::Vector3d odometry_error_ = Eigen::Vector3d::Zero();  // true - estimated, this frame
  TimeNs t0_ns_ = 0, period_ns_ = 0, end_at_ns_ = -1;
  std::int64_t next_ = 0;
  Eigen::Vector3d start_W_ = Eigen::Vector3d::Zero();
  double start_yaw_ = 0.0;
  Outcome outcome_;
};

}  // namespace alight::drivers

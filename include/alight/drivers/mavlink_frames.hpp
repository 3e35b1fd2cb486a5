// MAVLink's frames of reference against alight's, in one place.
//
//   MAVLink local   NED: x north, y east, z down (MAV_FRAME_LOCAL_NED; LOCAL_FRD is taken the
//                   same way: a fixed local frame with z down)
//   MAVLink body    FRD: x forward, y right, z down (MAV_FRAME_BODY_FRD); attitude
//                   quaternions (w, x, y, z) rotate body FRD into local NED
//   alight W        x east, y north, z up (the map; docs/simulator.md: north up)
//   alight B        FLU: x forward, y left, z up (drivers/sim/simulator.cpp)
//
//   p_W = R_W_NED p_NED with R_W_NED = [0 1 0; 1 0 0; 0 0 -1] (its own inverse), and
//   R_W_B = R_W_NED R_NED_FRD R_FRD_B with R_FRD_B = diag(1, -1, -1) (its own inverse).
//   Headings: yaw_W (from +x_W = east, counter-clockwise) = pi/2 - yaw_NED (from north,
//   clockwise). The same W is what the map, the mission and the landing site live in.
#pragma once

#include <Eigen/Geometry>

#include "alight/types.hpp"

namespace alight::drivers::mavlink {

// Positions and velocities (any vector): local NED <-> W.
Eigen::Vector3d ned_to_w(const Eigen::Vector3d& v_ned);
Eigen::Vector3d w_to_ned(const Eigen::Vector3d& v_w);
// Body vectors: FRD <-> B (FLU).
Eigen::Vector3d frd_to_b(const Eigen::Vector3d& v_frd);
// Attitudes: q_NED_FRD (MAVLink's) <-> q_W_B (alight's).
Eigen::Quaterniond ned_frd_to_w_b(const Eigen::Quaterniond& q_ned_frd);
Eigen::Quaterniond w_b_to_ned_frd(const Eigen::Quaterniond& q_w_b);
// Headings, wrapped to (-pi, pi].
double yaw_w_to_ned(double yaw_w);
double yaw_ned_to_w(double yaw_ned);
// A whole pose: T_W_B from a local NED position and a q_NED_FRD.
Transform pose_from_ned(const Eigen::Vector3d& p_ned, const Eigen::Quaterniond& q_ned_frd);

}  // namespace alight::drivers::mavlink

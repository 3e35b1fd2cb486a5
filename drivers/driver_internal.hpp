// What the driver stages share: buffers sized for a rig, and the simulator's ground truth in
// the pipeline's form.
#pragma once

#include <memory>

#include "alight/drivers/simulator.hpp"
#include "alight/engine/stage.hpp"
#include "alight/frame.hpp"
#include "alight/messages.hpp"

namespace alight::drivers {

// Every pooled Frame gets buffers of the rig's sizes, so rendering or reading into it does
// not allocate.
void init_frame(Frame& f, const RigCalibration& rig);
std::shared_ptr<TruthMap> to_truth(const GroundTruthMap& g);
// The simulator's truth on the landing grid, with its whole-patch judge (the simulator must
// outlive every user of the map: stages ask it in stop()).
std::shared_ptr<TruthMap> simulator_truth(const Simulator& sim, int plane_radius_cells);
// What a simulator source does at start: the rig and the truth on the board, and the frame
// pool's buffers sized for the rig.
void start_simulator_source(engine::StartContext& sc, const Simulator& sim, int plane_radius_cells,
                            engine::Output<Frame>& frame);
// What a camera source does at start: the rig on the board, and the frame pool's grey
// buffers (and an RGB one when the left image doubles as the RGB view) sized for the rig.
void start_camera_source(engine::StartContext& sc, const RigCalibration& rig, bool rgb_from_left,
                         engine::Output<Frame>& frame);

}  // namespace alight::drivers

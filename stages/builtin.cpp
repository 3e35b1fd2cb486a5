#include "alight/stages/builtin.hpp"

#include "alight/stages/geometry_stages.hpp"
#include "alight/stages/map_stages.hpp"
#include "alight/stages/mission_stage.hpp"
#include "alight/stages/perception_stages.hpp"

namespace alight::stages {

void register_builtin_stages(engine::StageRegistry& r) {
  r.add<SegmentStage>("segment", "BiSeNetV2 semantic labels of the RGB image (or ground truth)");
  r.add<DisparityStage>("disparity", "rectification + StereoSGBM, or disparity from depth");
  r.add<CloudStage>("cloud", "disparity to points in S, labelled through K_rgb * T_RGB_S");
  r.add<VoxelStage>("voxel", "voxel-grid centroid downsampling");
  r.add<OutliersStage>("outliers", "statistical outlier removal");
  r.add<MlsStage>("mls", "moving least squares smoothing");
  r.add<VetoStage>("veto", "raw stereo heights per cell, with their uncertainty (terrain veto)");
  r.add<PlanesStage>("planes", "RANSAC planes in W with slope and roughness limits");
  r.add<GridStage>("grid", "the growing 2D map: semantic log-odds and fused terrain");
  r.add<AssessStage>("assess", "landing-patch search with J = alpha*J_d + beta/J_un");
  r.add<MapReportStage>("map_report", "saves and renders the map, scores it against truth");
  r.add<PlanStage>("plan", "min-snap approach and descent to the final site");
  r.add<MissionStage>("mission", "the landing mission: survey, select, approach, descend, land");
}

}  // namespace alight::stages

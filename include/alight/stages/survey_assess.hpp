// assess_survey: the map half of the landing pipeline (planes → grid) on a point cloud that
// is already in the world frame W, such as a survey tile or a saved scan; `alight assess`
// runs it and then the assessor.
//
// Datasheet
//   Input    a PointCloud in W (origin_m honoured). With a label field (and use_labels), the
//            labels are alight SemanticClass ids: points of a class that is not safe are
//            unsafe evidence without a plane fit, as the cloud stage's unsafe port; the rest,
//            and every point of an unlabelled cloud, go to the plane test.
//   Blocks   the live pipeline fits planes to what one camera frame sees, a few square metres.
//            A survey holds a whole site, and RANSAC over all of it would keep only the site's
//            few dominant surfaces. So the cloud is cut into square blocks of side block_m
//            (default 4 m, about a downward camera's footprint at 3 m) on a lattice anchored
//            at W's origin with stride block_m / 2: every point lies in exactly four blocks.
//            Each block is one frame: PlanesStage::classify (the paper's 15° and 0.05 m, the
//            0.5 m landable extent), then one GridMap::update.
//   Map      with OctoMap's p_hit 0.7, four safe frames take a cell from unknown to p = 0.967
//            (≥ 0.95, safe) and three safe plus one unsafe leave it at 0.895: a cell is safe
//            only if every block that sees it calls it safe. Cells on a block boundary are
//            seen by up to nine blocks; unsafe still wins within each one.
//   Smooth   optional (mls_radius_m > 0): the whole cloud is first projected by the MLS kernel
//            (order 2, the mls stage's method), as the live pipeline smooths stereo points
//            before its plane test. With one block's unsafe points winning over its safe
//            ones in a cell, one noisy sample beyond 0.05 m is enough to keep a cell unsafe:
//            2 cm of height noise costs the halls ~4 points of accuracy without smoothing.
//            Points with fewer than 3 neighbours are dropped (points_unsmoothed).
//   Limits   a block with more than kMaxCloudPoints points keeps every k-th of them (counted
//            in blocks_subsampled). Non-finite points are dropped and counted. The grid
//            refuses points beyond its tile pool (GridMap::points_refused).
//   Memory   allocates (an offline tool): the block index (24 B per point, 16 B per occupied
//            lattice square), one frame's buffers of kMaxCloudPoints points and, when smoothing,
//            the smoothed copy of the cloud.
#pragma once

#include <cstdint>
#include <functional>

#include "alight/kernels/grid_map.hpp"
#include "alight/kernels/point_cloud.hpp"
#include "alight/stages/geometry_stages.hpp"
#include "alight/status.hpp"

namespace alight::stages {

struct SurveyAssessConfig {
  double block_m = 4.0;  // block side; neighbouring blocks overlap by half
  PlanesStage::Config planes;
  bool use_labels = true;     // honour a label field when the cloud has one
  double mls_radius_m = 0.0;  // > 0: smooth with MLS of this radius first
};

struct SurveyAssessStats {
  std::uint64_t points = 0;               // points read
  std::uint64_t points_nonfinite = 0;     // dropped
  std::uint64_t points_unsmoothed = 0;    // dropped by MLS (fewer than 3 neighbours)
  std::uint64_t points_unsafe_class = 0;  // labelled with a class that is not safe
  std::uint64_t blocks = 0;               // blocks holding at least one point
  std::uint64_t blocks_subsampled = 0;    // blocks thinned to kMaxCloudPoints
  std::uint64_t planes_accepted = 0, planes_rejected = 0;
  std::uint64_t safe_evidence = 0, unsafe_evidence = 0;  // point observations, all blocks
};

// Adds the cloud's evidence to `grid` (configured by the caller; existing cells are kept, so
// several tiles can be assessed into one map). `progress`, when set, is called after each
// block with (blocks done, blocks in all).
Status assess_survey(const kernels::PointCloud& cloud_W, const SurveyAssessConfig& config,
                     kernels::GridMap* grid, SurveyAssessStats* stats,
                     const std::function<void(std::uint64_t, std::uint64_t)>& progress = {});

}  // namespace alight::stages

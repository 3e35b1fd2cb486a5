// The alight point-cloud kernels against PCL 1.13 on two real clouds (equivalence, not speed).
#include <gtest/gtest.h>

#include <pcl/ModelCoefficients.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_plane.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/sac_segmentation.h>
#include <pcl/surface/mls.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <string>

#include "alight/kernels/cloud_io.hpp"
#include "alight/kernels/moving_least_squares.hpp"
#include "alight/kernels/ransac_plane.hpp"
#include "alight/kernels/statistical_outlier_removal.hpp"
#include "alight/kernels/voxel_grid.hpp"
#include "pcl_bridge.hpp"

namespace alight::pcl_reference {
namespace {

using kernels::PointCloud;

class PclEquivalence : public ::testing::TestWithParam<const char*> {
 protected:
  void SetUp() override {
    path_ = std::string(ALIGHT_SHARED_DATA_DIR) + "/pcl/" + GetParam();
    if (!std::filesystem::exists(path_)) GTEST_SKIP() << "shared data missing: " << path_;
    const Status s = kernels::read_pcd(path_, raw_);
    ASSERT_TRUE(s.is_ok()) << s.message();
    finite_ = finite_only(raw_);
    // Every chain stage below starts from the same voxel-downsampled cloud (PCL's output).
    pcl::VoxelGrid<pcl::PointXYZ> vg;
    vg.setInputCloud(to_pcl(finite_));
    vg.setLeafSize(0.005f, 0.005f, 0.005f);
    pcl::PointCloud<pcl::PointXYZ> down;
    vg.filter(down);
    voxel_ = from_pcl(down);
  }
  std::string path_;
  PointCloud raw_, finite_, voxel_;
};

TEST_P(PclEquivalence, ReaderMatchesPclIo) {
  pcl::PointCloud<pcl::PointXYZ> ref;
  ASSERT_EQ(pcl::io::loadPCDFile(path_, ref), 0);
  ASSERT_EQ(ref.size(), raw_.size());
  EXPECT_EQ(ref.width, raw_.width);
  EXPECT_EQ(ref.height, raw_.height);
  for (std::size_t i = 0; i < ref.size(); ++i) {
    if (!std::isfinite(ref[i].x)) {
      ASSERT_FALSE(raw_.is_finite(i)) << i;
      continue;
    }
    ASSERT_EQ(ref[i].x, raw_.x[i]) << i;
    ASSERT_EQ(ref[i].y, raw_.y[i]) << i;
    ASSERT_EQ(ref[i].z, raw_.z[i]) << i;
  }
}

TEST_P(PclEquivalence, VoxelGridSameCentroids) {
  for (float leaf : {0.005f, 0.01f, 0.02f}) {
    pcl::VoxelGrid<pcl::PointXYZ> vg;
    vg.setInputCloud(to_pcl(finite_));
    vg.setLeafSize(leaf, leaf, leaf);
    pcl::PointCloud<pcl::PointXYZ> ref;
    vg.filter(ref);
    kernels::VoxelGrid ours;
    ASSERT_TRUE(ours.configure({.leaf_size_m = {leaf, leaf, leaf}}, raw_.size()).is_ok());
    PointCloud out;
    ASSERT_TRUE(ours.run(raw_, out).is_ok());  // NaN points are skipped: same as finite_
    ASSERT_EQ(out.size(), ref.size()) << "leaf " << leaf;
    double worst = 0;
    for (std::size_t i = 0; i < ref.size(); ++i) {  // same order: voxel index, x fastest
      worst =
          std::max({worst, std::abs(double(ref[i].x) - out.x[i]),
                    std::abs(double(ref[i].y) - out.y[i]), std::abs(double(ref[i].z) - out.z[i])});
    }
    EXPECT_LE(worst, 1e-5) << "leaf " << leaf;
  }
}

TEST_P(PclEquivalence, StatisticalOutlierRemovalSameKeptSet) {
  for (int k : {20, 50}) {
    pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
    sor.setInputCloud(to_pcl(voxel_));
    sor.setMeanK(k);
    sor.setStddevMulThresh(1.0);
    pcl::Indices kept_ref;
    sor.filter(kept_ref);
    kernels::StatisticalOutlierRemoval ours;
    ASSERT_TRUE(ours.configure({.mean_k = k, .stddev_mul = 1.0}, voxel_.size()).is_ok());
    PointCloud out;
    ASSERT_TRUE(ours.run(voxel_, out).is_ok());
    std::vector<int> kept;
    for (std::size_t i = 0; i < voxel_.size(); ++i)
      if (!(ours.mean_distances()[i] > ours.threshold_m())) kept.push_back(int(i));
    ASSERT_EQ(kept.size(), out.size());
    EXPECT_EQ(kept.size(), kept_ref.size()) << "k " << k;
    std::vector<int> diff;
    std::set_symmetric_difference(kept.begin(), kept.end(), kept_ref.begin(), kept_ref.end(),
                                  std::back_inserter(diff));
    EXPECT_TRUE(diff.empty()) << diff.size() << " points differ, k " << k;
  }
}

TEST_P(PclEquivalence, MovingLeastSquaresSamePositions) {
  pcl::MovingLeastSquares<pcl::PointXYZ, pcl::PointXYZ> mls;
  mls.setInputCloud(to_pcl(voxel_));
  mls.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
  mls.setSearchRadius(0.015);
  mls.setPolynomialOrder(2);
  pcl::PointCloud<pcl::PointXYZ> ref;
  mls.process(ref);
  kernels::MovingLeastSquares ours;
  ASSERT_TRUE(
      ours.configure({.search_radius_m = 0.015, .polynomial_order = 2}, voxel_.size()).is_ok());
  PointCloud out;
  ASSERT_TRUE(ours.run(voxel_, out).is_ok());
  ASSERT_EQ(out.size(), ref.size());
  double worst = 0;
  std::size_t over = 0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    const double e = std::sqrt(std::pow(ref[i].x - out.x[i], 2) + std::pow(ref[i].y - out.y[i], 2) +
                               std::pow(ref[i].z - out.z[i], 2));
    worst = std::max(worst, e);
    over += e > 1e-4;
  }
  EXPECT_LE(worst, 1e-4) << over << " of " << ref.size() << " points beyond 1e-4 m";
}

// PCL's plane model with a chosen seed (PCL seeds every model with 12345; RANSAC results vary
// by a few percent from seed to seed on real stereo noise, so one run is no reference, and the
// median of 9 runs still wanders by ~2 %: over 101 seeds the two medians agree to 0.2 %).
class SeededPlaneModel : public pcl::SampleConsensusModelPlane<pcl::PointXYZ> {
 public:
  SeededPlaneModel(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud, unsigned seed)
      : pcl::SampleConsensusModelPlane<pcl::PointXYZ>(cloud, false) {
    rng_alg_.seed(seed);
  }
};

struct PlaneRun {
  std::size_t inliers;
  Eigen::Vector3d normal;
};

PlaneRun median_run(std::vector<PlaneRun> runs) {
  std::sort(runs.begin(), runs.end(),
            [](const PlaneRun& a, const PlaneRun& b) { return a.inliers < b.inliers; });
  return runs[runs.size() / 2];
}

TEST_P(PclEquivalence, RansacSamePlane) {
  // What SACSegmentation does with optimize_coefficients: RANSAC, PCA refinement, reselection.
  const auto cloud = to_pcl(voxel_);
  std::vector<PlaneRun> ref_runs, our_runs;
  constexpr unsigned kSeeds = 101;
  for (unsigned seed = 1; seed <= kSeeds; ++seed) {
    auto model = std::make_shared<SeededPlaneModel>(cloud, seed);
    pcl::RandomSampleConsensus<pcl::PointXYZ> sac(model, 0.005);
    sac.setMaxIterations(1000);
    ASSERT_TRUE(sac.computeModel());
    pcl::Indices inliers, refined_inliers;
    sac.getInliers(inliers);
    Eigen::VectorXf coeff, refined;
    sac.getModelCoefficients(coeff);
    model->optimizeModelCoefficients(inliers, coeff, refined);
    model->selectWithinDistance(refined, 0.005, refined_inliers);
    ref_runs.push_back({refined_inliers.size(), refined.head<3>().cast<double>().normalized()});

    kernels::RansacPlanes ours;
    ASSERT_TRUE(
        ours.configure({.distance_threshold_m = 0.005, .max_iterations = 1000, .seed = seed},
                       voxel_.size())
            .is_ok());
    ASSERT_TRUE(ours.run(voxel_).is_ok());
    ASSERT_EQ(ours.planes().size(), 1u);
    our_runs.push_back({ours.planes()[0].inlier_count, ours.planes()[0].normal});
  }
  const PlaneRun ref = median_run(ref_runs), mine = median_run(our_runs);
  const double angle_deg =
      std::acos(std::min(1.0, std::abs(ref.normal.dot(mine.normal)))) * 180 / M_PI;
  EXPECT_LE(angle_deg, 1.0);
  // The bar: inlier count within 1 % of PCL's (medians over the seeds).
  const double ratio = double(mine.inliers) / double(ref.inliers);
  std::printf("RANSAC inliers, medians of %u seeds: PCL %zu, alight %zu (ratio %.4f)\n", kSeeds,
              ref.inliers, mine.inliers, ratio);
  EXPECT_GE(ratio, 0.99) << mine.inliers << " vs " << ref.inliers;
  EXPECT_LE(ratio, 1.01) << mine.inliers << " vs " << ref.inliers;
  for (const PlaneRun& r : our_runs)  // every run finds the same dominant plane
    EXPECT_LE(std::acos(std::min(1.0, std::abs(ref.normal.dot(r.normal)))) * 180 / M_PI, 2.0);

  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(pcl::SACMODEL_PLANE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setDistanceThreshold(0.005);
  seg.setMaxIterations(1000);
  seg.setInputCloud(cloud);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coeff;
  seg.segment(inliers, coeff);
  ASSERT_EQ(coeff.values.size(), 4u);
  const Eigen::Vector3d n_seg =
      Eigen::Vector3d(coeff.values[0], coeff.values[1], coeff.values[2]).normalized();
  // One random draw of PCL's: the same plane, within RANSAC's run-to-run spread.
  EXPECT_LE(std::acos(std::min(1.0, std::abs(n_seg.dot(mine.normal)))) * 180 / M_PI, 2.0);
}

INSTANTIATE_TEST_SUITE_P(RealClouds, PclEquivalence,
                         ::testing::Values("table_scene_mug_stereo_textured.pcd",
                                           "milk_cartoon_all_small_clorox.pcd"));

}  // namespace
}  // namespace alight::pcl_reference

// PCL 1.13's reference chain alone in its own process, for an honest peak-memory figure:
// pcl::io::loadPCDFile, VoxelGrid 0.005 m, StatisticalOutlierRemoval k=20 mul 1.0,
// MovingLeastSquares r=0.015 m order 2, SACSegmentation plane 0.005 m / 1000 iterations.
// Prints one JSON line: peak RSS (getrusage ru_maxrss) after the chain, the RSS at the start
// of main (libraries loaded, no data) and their difference, the data peak.
//
//   pcl_chain_peak [IN.pcd]
#include <sys/resource.h>

#include <pcl/ModelCoefficients.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/sac_segmentation.h>
#include <pcl/surface/mls.h>

#include <chrono>
#include <cstdio>
#include <string>

int main(int argc, char** argv) {
  rusage before{};
  getrusage(RUSAGE_SELF, &before);
  if (argc > 1 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h")) {
    std::printf(
        "usage: pcl_chain_peak [IN.pcd]\nRuns PCL 1.13's reference chain (voxel, SOR, MLS, "
        "RANSAC plane) alone and prints its\npeak RSS as one JSON line. Default input: the "
        "shared table_scene_mug_stereo_textured.pcd.\n");
    return 0;
  }
  const std::string path =
      argc > 1 ? argv[1]
               : std::string(ALIGHT_SHARED_DATA_DIR) + "/pcl/table_scene_mug_stereo_textured.pcd";
  using Cloud = pcl::PointCloud<pcl::PointXYZ>;
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t inliers_count = 0, points = 0;
  {
    auto input = std::make_shared<Cloud>();
    if (pcl::io::loadPCDFile(path, *input) != 0) {
      std::fprintf(stderr, "cannot read %s\n", path.c_str());
      return 1;
    }
    points = input->size();
    auto voxel = std::make_shared<Cloud>(), kept = std::make_shared<Cloud>(),
         smooth = std::make_shared<Cloud>();
    pcl::VoxelGrid<pcl::PointXYZ> vg;
    vg.setInputCloud(input);
    vg.setLeafSize(0.005f, 0.005f, 0.005f);
    vg.filter(*voxel);
    pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
    sor.setInputCloud(voxel);
    sor.setMeanK(20);
    sor.setStddevMulThresh(1.0);
    sor.filter(*kept);
    pcl::MovingLeastSquares<pcl::PointXYZ, pcl::PointXYZ> mls;
    mls.setInputCloud(kept);
    mls.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
    mls.setSearchRadius(0.015);
    mls.setPolynomialOrder(2);
    mls.process(*smooth);
    pcl::SACSegmentation<pcl::PointXYZ> seg;
    seg.setOptimizeCoefficients(true);
    seg.setModelType(pcl::SACMODEL_PLANE);
    seg.setMethodType(pcl::SAC_RANSAC);
    seg.setDistanceThreshold(0.005);
    seg.setMaxIterations(1000);
    seg.setInputCloud(smooth);
    pcl::PointIndices inliers;
    pcl::ModelCoefficients coeff;
    seg.segment(inliers, coeff);
    inliers_count = inliers.indices.size();
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  rusage after{};
  getrusage(RUSAGE_SELF, &after);
  std::printf(
      "{\"chain\": \"pcl\", \"points\": %zu, \"inliers\": %zu, \"ms_including_read\": %.1f, "
      "\"peak_rss_mb\": %.2f, \"rss_before_data_mb\": %.2f, \"data_peak_mb\": %.2f}\n",
      points, inliers_count, ms, after.ru_maxrss / 1024.0, before.ru_maxrss / 1024.0,
      (after.ru_maxrss - before.ru_maxrss) / 1024.0);
  return 0;
}

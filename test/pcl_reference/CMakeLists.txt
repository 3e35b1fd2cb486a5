# Equivalence of the alight kernels with PCL 1.13 (reference only; the product never links PCL).
# Debian's VTK 9.1 (pulled in by pcl_io) names MPI::MPI_C in its link interface without finding
# MPI; without libopenmpi-dev, an empty stand-in keeps configuration working (nothing links it).
find_package(MPI QUIET COMPONENTS C)
if(NOT TARGET MPI::MPI_C)
  add_library(MPI::MPI_C INTERFACE IMPORTED GLOBAL)
endif()
find_package(PCL 1.13 REQUIRED
  COMPONENTS common filters surface sample_consensus segmentation kdtree search io)
alight_test_dir(test_pcl_reference ${CMAKE_CURRENT_SOURCE_DIR} alight_kernels alight_cloud_io
  ${PCL_LIBRARIES})
target_include_directories(test_pcl_reference SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(test_pcl_reference PRIVATE ${PCL_DEFINITIONS})

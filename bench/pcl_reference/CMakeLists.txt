# PCL 1.13 side by side with the alight kernels in one program (reference only).
find_package(MPI QUIET COMPONENTS C)
if(NOT TARGET MPI::MPI_C)  # see test/pcl_reference/CMakeLists.txt
  add_library(MPI::MPI_C INTERFACE IMPORTED GLOBAL)
endif()
find_package(PCL 1.13 REQUIRED
  COMPONENTS common filters surface sample_consensus segmentation kdtree search io)
file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(_src ${_benches})
  get_filename_component(_name ${_src} NAME_WE)
  alight_bench(${_name} SOURCES ${_src} DEPS alight_kernels alight_cloud_io ${PCL_LIBRARIES})
  target_include_directories(${_name} SYSTEM PRIVATE ${PCL_INCLUDE_DIRS}
    ${PROJECT_SOURCE_DIR}/test/pcl_reference)
endforeach()

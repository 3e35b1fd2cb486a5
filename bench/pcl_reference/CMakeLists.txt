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

# Peak memory of each library's chain in its own process (no benchmark library, and the alight
# one links neither PCL nor OpenCV).
add_executable(pcl_chain_peak ${CMAKE_CURRENT_SOURCE_DIR}/pcl_chain_peak.cpp)
target_link_libraries(pcl_chain_peak PRIVATE ${PCL_LIBRARIES})
target_include_directories(pcl_chain_peak SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(pcl_chain_peak PRIVATE ${PCL_DEFINITIONS}
  ALIGHT_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
add_executable(alight_chain_peak ${CMAKE_CURRENT_SOURCE_DIR}/alight_chain_peak.cpp)
target_link_libraries(alight_chain_peak PRIVATE alight_kernels alight_cloud_io)
target_compile_definitions(alight_chain_peak PRIVATE
  ALIGHT_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

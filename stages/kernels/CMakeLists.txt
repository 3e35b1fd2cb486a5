# Pure numeric kernels: Eigen (and optionally oneTBB) only. They know nothing of graphs.
alight_library(alight_kernels ${CMAKE_CURRENT_SOURCE_DIR})
# The cloud kernels' inner loops are written for vectorisation and unrolling, which GCC does
# fully only at -O3 (no fast-math: IEEE results as at -O2).
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/voxel_grid.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/neighbor_grid.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/moving_least_squares.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/statistical_outlier_removal.cpp
    PROPERTIES COMPILE_OPTIONS -O3)
endif()
if(ALIGHT_WITH_TBB)
  if(TARGET alight_kernels)
    get_target_property(_type alight_kernels TYPE)
    if(_type STREQUAL "STATIC_LIBRARY")
      target_link_libraries(alight_kernels PUBLIC TBB::tbb)
      target_compile_definitions(alight_kernels PUBLIC ALIGHT_HAVE_TBB=1)
    endif()
  endif()
endif()

# Point-cloud files (PCD with LZF, PLY). Separate so that the kernels stay Eigen-only.
find_library(LZF_LIBRARY lzf REQUIRED)
alight_library(alight_cloud_io ${CMAKE_CURRENT_SOURCE_DIR}/io alight_kernels)
get_target_property(_io_type alight_cloud_io TYPE)
if(_io_type STREQUAL "STATIC_LIBRARY")
  target_link_libraries(alight_cloud_io PRIVATE ${LZF_LIBRARY})
endif()

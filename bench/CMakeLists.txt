# Google Benchmark programs, one per folder that has sources.
foreach(_dir engine kernels drivers stages)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/CMakeLists.txt)
    add_subdirectory(${_dir})
  endif()
endforeach()
if(ALIGHT_WITH_PCL_REFERENCE)
  add_subdirectory(pcl_reference)
endif()

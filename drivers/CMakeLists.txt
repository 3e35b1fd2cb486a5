# Sources of Frames: sim/ (built-in simulator), replay/ (recorded datasets), v4l2/, libcamera/;
# mavlink/ (the autopilot link's codec).
file(GLOB _driver_srcs CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/replay/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/mavlink/*.cpp)
if(ALIGHT_WITH_V4L2)
  file(GLOB _v4l2_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/v4l2/*.cpp)
  list(APPEND _driver_srcs ${_v4l2_srcs})
endif()
if(ALIGHT_WITH_LIBCAMERA)
  file(GLOB _libcamera_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/libcamera/*.cpp)
  list(APPEND _driver_srcs ${_libcamera_srcs})
endif()
if(_driver_srcs)
  add_library(alight_drivers STATIC ${_driver_srcs})
  target_link_libraries(alight_drivers PUBLIC alight_headers alight_engine alight_kernels yaml-cpp ${OpenCV_LIBS})
  # The simulator promises identical bytes on any x86-64: no fused multiply-add contraction.
  target_compile_options(alight_drivers PRIVATE -ffp-contract=off)
  # The renderer's hot loops at -O3 (no fast-math, and contraction stays off: the same IEEE
  # results as at -O2, which the golden hashes check).
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/sim/raycast.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/sim/simulator.cpp PROPERTIES COMPILE_OPTIONS -O3)
  # The camera sources: ALIGHT_WITH_V4L2 / ALIGHT_WITH_LIBCAMERA = 1 in code that uses them.
  if(ALIGHT_WITH_V4L2)
    target_compile_definitions(alight_drivers PUBLIC ALIGHT_WITH_V4L2=1)
  endif()
  if(ALIGHT_WITH_LIBCAMERA)
    target_compile_definitions(alight_drivers PUBLIC ALIGHT_WITH_LIBCAMERA=1)
    target_link_libraries(alight_drivers PUBLIC PkgConfig::LIBCAMERA)
  endif()
else()
  add_library(alight_drivers INTERFACE)
  target_link_libraries(alight_drivers INTERFACE alight_headers alight_engine)
endif()

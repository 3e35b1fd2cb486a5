# Sources of Frames: sim/ (built-in simulator), replay/ (recorded datasets), v4l2/, libcamera/.
file(GLOB _driver_srcs CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/replay/*.cpp)
if(_driver_srcs)
  add_library(alight_drivers STATIC ${_driver_srcs})
  target_link_libraries(alight_drivers PUBLIC alight_headers alight_engine alight_kernels yaml-cpp ${OpenCV_LIBS})
  # The simulator promises identical bytes on any x86-64: no fused multiply-add contraction.
  target_compile_options(alight_drivers PRIVATE -ffp-contract=off)
else()
  add_library(alight_drivers INTERFACE)
  target_link_libraries(alight_drivers INTERFACE alight_headers alight_engine)
endif()

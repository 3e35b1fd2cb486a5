# Sources of Frames: sim/ (built-in simulator), replay/ (recorded datasets), v4l2/, libcamera/.
file(GLOB _driver_srcs CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/replay/*.cpp)
if(_driver_srcs)
  add_library(alight_drivers STATIC ${_driver_srcs})
  target_link_libraries(alight_drivers PUBLIC alight_headers alight_engine yaml-cpp ${OpenCV_LIBS})
else()
  add_library(alight_drivers INTERFACE)
  target_link_libraries(alight_drivers INTERFACE alight_headers alight_engine)
endif()

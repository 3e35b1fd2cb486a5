# The one `alight` binary. Each subcommand lives in its own cmd_*.cpp and registers itself.
file(GLOB _cmd_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(alight ${_cmd_srcs})
target_link_libraries(alight PRIVATE alight_drivers alight_stages alight_engine alight_kernels
  alight_cloud_io alight_alloc_counter yaml-cpp ${OpenCV_LIBS} Threads::Threads)
target_compile_definitions(alight PRIVATE ALIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

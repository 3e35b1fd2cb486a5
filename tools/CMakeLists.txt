# The one `alight` binary. Each subcommand lives in its own cmd_*.cpp and registers itself.
file(GLOB _cmd_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# run_hooks.cpp registers the stage types (register_cli_stages): compiled once per program.
list(REMOVE_ITEM _cmd_srcs ${CMAKE_CURRENT_SOURCE_DIR}/run_hooks.cpp)
add_library(alight_cli OBJECT ${_cmd_srcs})
target_link_libraries(alight_cli PUBLIC alight_drivers alight_stages alight_engine alight_kernels
  alight_cloud_io yaml-cpp ${OpenCV_LIBS} Threads::Threads)
target_compile_definitions(alight_cli PUBLIC ALIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(alight ${CMAKE_CURRENT_SOURCE_DIR}/run_hooks.cpp)
target_link_libraries(alight PRIVATE alight_cli alight_alloc_counter)
# The test build of the CLI: the same program with the engine's testing stages (counter_source,
# busy, join, seq_check) for the CLI's tests and test/tools/engine_demo.yaml. Not installed.
if(ALIGHT_BUILD_TESTS)
  add_executable(alight_test_cli ${CMAKE_CURRENT_SOURCE_DIR}/run_hooks.cpp)
  target_link_libraries(alight_test_cli PRIVATE alight_cli alight_alloc_counter alight_engine_testing)
  target_compile_definitions(alight_test_cli PRIVATE ALIGHT_ENGINE_TEST_STAGES=1)
endif()

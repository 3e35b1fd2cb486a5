# One GoogleTest program per folder; ctest labels are the program names.
alight_test_dir(test_engine ${CMAKE_CURRENT_SOURCE_DIR}/engine alight_engine alight_engine_testing alight_alloc_counter)
alight_test_dir(test_kernels ${CMAKE_CURRENT_SOURCE_DIR}/kernels alight_kernels alight_cloud_io
  alight_alloc_counter)
if(ALIGHT_CORE_ONLY)
  return()
endif()
alight_test_dir(test_drivers ${CMAKE_CURRENT_SOURCE_DIR}/drivers alight_drivers alight_stages
  alight_alloc_counter)
alight_test_dir(test_stages ${CMAKE_CURRENT_SOURCE_DIR}/stages alight_stages alight_drivers alight_alloc_counter)
alight_test_dir(test_integration ${CMAKE_CURRENT_SOURCE_DIR}/integration
  alight_drivers alight_stages alight_alloc_counter)
# tools/eval-landing.sh against a stub alight (no pipeline run; a few seconds).
add_test(NAME EvalLandingScript COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_eval_landing.sh)
set_tests_properties(EvalLandingScript PROPERTIES LABELS test_tools TIMEOUT 60)
# `alight run` exits 3 when a stage's process() fails, 0 on a clean run, 1 on a bad graph.
add_test(NAME RunExitStatusScript
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_run_exit_status.sh $<TARGET_FILE:alight_test_cli>)
set_tests_properties(RunExitStatusScript PROPERTIES LABELS test_tools TIMEOUT 60)
# Every alight command and --flag that README.md, docs/ and models/ quote is in the CLI's help.
add_test(NAME DocsCommandsScript
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_docs_commands.sh $<TARGET_FILE:alight>)
set_tests_properties(DocsCommandsScript PROPERTIES LABELS test_tools TIMEOUT 120)
# `alight cameras` lists what this machine has and says so when there is nothing.
if(ALIGHT_WITH_V4L2 AND ALIGHT_WITH_LIBCAMERA)
  add_test(NAME CamerasCommand
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_cameras.sh $<TARGET_FILE:alight>)
  set_tests_properties(CamerasCommand PROPERTIES LABELS test_tools TIMEOUT 60)
endif()
if(ALIGHT_WITH_PCL_REFERENCE AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/pcl_reference/CMakeLists.txt)
  add_subdirectory(pcl_reference)
endif()
# The MAVLink link against a test autopilot written with npm's node-mavlink (test/peer/): the
# fixture installs node-mavlink (package-lock.json) into the build folder; without node, npm
# or the registry it says so and the peer tests skip.
add_executable(test_mavlink_peer ${CMAKE_CURRENT_SOURCE_DIR}/peer/test_mavlink_peer.cpp)
target_link_libraries(test_mavlink_peer PRIVATE alight_drivers alight_stages alight_alloc_counter
  GTest::gtest GTest::gtest_main Threads::Threads)
target_compile_definitions(test_mavlink_peer PRIVATE ALIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ALIGHT_PEER_MODULES="${CMAKE_CURRENT_BINARY_DIR}/peer/node_modules")
add_test(NAME MavlinkPeerSetup
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/peer/setup.sh ${CMAKE_CURRENT_BINARY_DIR}/peer)
set_tests_properties(MavlinkPeerSetup PROPERTIES FIXTURES_SETUP mavlink_peer
  LABELS test_mavlink_peer TIMEOUT 700)
include(GoogleTest)
gtest_discover_tests(test_mavlink_peer PROPERTIES LABELS test_mavlink_peer
  FIXTURES_REQUIRED mavlink_peer DISCOVERY_TIMEOUT 60)

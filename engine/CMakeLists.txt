# The dataflow engine: graph, ports, queues, pools, threads, clock, deadlines, trace.
# No vision code here.
alight_library(alight_engine ${CMAKE_CURRENT_SOURCE_DIR} yaml-cpp Threads::Threads)

# Counts heap allocations by replacing the C allocator's entry points (forwarding to glibc's)
# and the global operator new. Linked into the alight binary, the tests and the benchmarks, so
# a run can prove that process() does not allocate.
add_library(alight_alloc_counter OBJECT alloc_counter/alloc_counter.cpp)
target_link_libraries(alight_alloc_counter PUBLIC alight_headers)
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(alight_engine PUBLIC nlohmann_json::nlohmann_json)

# Generic stages for testing the engine on its own: the engine's tests and benchmarks and the
# test build of the CLI (tools/CMakeLists.txt) link them; the product's stage catalogue does not.
if(ALIGHT_BUILD_TESTS OR ALIGHT_BUILD_BENCHMARKS)
  alight_library(alight_engine_testing ${CMAKE_CURRENT_SOURCE_DIR}/testing alight_engine)
endif()

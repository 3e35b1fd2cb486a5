# Small helpers so that each folder's CMakeLists stays a few lines long.
# Sources are globbed with CONFIGURE_DEPENDS: a new file in a folder joins its target.

# alight_library(NAME DIR [DEPS...]): a static library of DIR/*.cpp, or an interface
# library when the folder has no sources yet.
function(alight_library name dir)
  file(GLOB srcs CONFIGURE_DEPENDS ${dir}/*.cpp)
  if(srcs)
    add_library(${name} STATIC ${srcs})
    target_link_libraries(${name} PUBLIC alight_headers ${ARGN})
  else()
    add_library(${name} INTERFACE)
    target_link_libraries(${name} INTERFACE alight_headers ${ARGN})
  endif()
endfunction()

# alight_test_dir(NAME DIR [DEPS...]): one GoogleTest program of DIR/*.cpp, its tests
# discovered into ctest with the label NAME.
function(alight_test_dir name dir)
  file(GLOB srcs CONFIGURE_DEPENDS ${dir}/*.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(${name} ${srcs})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main Threads::Threads)
  target_compile_definitions(${name} PRIVATE
    ALIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    ALIGHT_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  include(GoogleTest)
  gtest_discover_tests(${name} PROPERTIES LABELS ${name} DISCOVERY_TIMEOUT 60)
endfunction()

# alight_bench(NAME SOURCES... DEPS ...): one Google Benchmark program.
function(alight_bench name)
  cmake_parse_arguments(B "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE ${B_DEPS} benchmark::benchmark Threads::Threads)
  target_compile_definitions(${name} PRIVATE
    ALIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    ALIGHT_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
endfunction()

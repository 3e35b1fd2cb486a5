cmake_minimum_required(VERSION 3.25)
project(alight VERSION 0.1.0 LANGUAGES CXX)

# One option per optional part. The product build never links PCL.
option(ALIGHT_BUILD_TESTS "Build the GoogleTest suite" ON)
option(ALIGHT_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(ALIGHT_WITH_TBB "Parallel kernel paths with oneTBB" ON)
option(ALIGHT_WITH_PCL_REFERENCE "Build PCL 1.13 equivalence tests and benchmarks (reference only)" OFF)
# The engine and the point-cloud/map kernels with their tests, without OpenCV, the vision
# stages, the drivers and the tools: what `tools/dev cross` builds for aarch64 (Jetson).
option(ALIGHT_CORE_ONLY "Build only the engine and the kernels (and their tests)" OFF)
# Camera sources (drivers/v4l2, drivers/libcamera; docs/cameras.md), not part of the core build.
option(ALIGHT_WITH_V4L2 "V4L2 camera source (v4l2_source) and alight cameras" ON)
option(ALIGHT_WITH_LIBCAMERA "libcamera camera source (libcamera_source; libcamera-dev)" ON)
set(ALIGHT_SANITIZE "" CACHE STRING "Sanitizer build: address (ASan+UBSan), thread (TSan) or empty")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

add_compile_options(-Wall -Wextra -Wpedantic -Wno-missing-field-initializers)
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  add_compile_options(-O2)
endif()

if(ALIGHT_SANITIZE STREQUAL "address")
  # UBSan findings stop the test (no recovery), so a CTest run cannot pass over one.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
elseif(ALIGHT_SANITIZE STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
if(NOT ALIGHT_CORE_ONLY)
  find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d dnn)
  if(ALIGHT_WITH_LIBCAMERA)
    find_package(PkgConfig REQUIRED)
    pkg_check_modules(LIBCAMERA IMPORTED_TARGET libcamera)
    if(NOT LIBCAMERA_FOUND)
      message(FATAL_ERROR "ALIGHT_WITH_LIBCAMERA: libcamera not found by pkg-config; install "
        "libcamera-dev (tools/setup.sh) or configure with -DALIGHT_WITH_LIBCAMERA=OFF")
    endif()
  endif()
endif()
if(ALIGHT_WITH_TBB)
  find_package(TBB REQUIRED)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(AlightHelpers)

# Public headers live in include/alight: one folder per layer (engine/, stages/, drivers/, and
# kernels/ and vision/ for stages/kernels and stages/vision; drivers/ flat, one header per
# driver), and at its top the types that every layer shares (frame, flight, messages, status,
# types), so that drivers and stages meet on them without including each other.
add_library(alight_headers INTERFACE)
target_include_directories(alight_headers INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(alight_headers INTERFACE Eigen3::Eigen)

# Dependencies point one way: tools -> drivers, stages -> engine; stages/kernels -> Eigen only;
# drivers and stages share only include/alight/*.hpp (no driver includes a stage's header).
add_subdirectory(engine)
if(ALIGHT_CORE_ONLY)
  add_subdirectory(stages/kernels)
else()
  add_subdirectory(stages)
  add_subdirectory(drivers)
  add_subdirectory(tools)
endif()

if(ALIGHT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(test)
endif()
if(ALIGHT_BUILD_BENCHMARKS AND NOT ALIGHT_CORE_ONLY)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

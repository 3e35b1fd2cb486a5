# Cross-compiling for 64-bit ARM Linux (Jetson-class boards) with Debian's
# g++-aarch64-linux-gnu and the arm64 multiarch -dev packages; tests run under qemu-aarch64.
#   cmake -S . -B build-aarch64 -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64-linux-gnu.cmake \
#     -DALIGHT_CORE_ONLY=ON
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
# Debian's multiarch layout: arm64 libraries in /usr/lib/aarch64-linux-gnu, headers shared.
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
# gtest_discover_tests and ctest run the test programs through the emulator, with the
# multiarch arm64 glibc (libc6:arm64) under /. Not `-L /usr/aarch64-linux-gnu`: that is the
# cross compiler's own glibc build, and programs that load the multiarch libraries from there
# hang when a thread exits.
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64)

#!/usr/bin/env bash
# Installs the Debian 12 packages alight needs. Idempotent: installs only what is missing.
#   tools/setup.sh            build, test and benchmark dependencies
#   tools/setup.sh --pcl      also PCL 1.13 (reference for equivalence tests and benchmarks)
#   tools/setup.sh --train    also python3-torch and python3-onnx (segmentation training)
#   tools/setup.sh --cross    also the aarch64 cross compiler, qemu-user and the arm64
#                             libraries of the core build (adds the arm64 dpkg architecture;
#                             yaml-cpp's arm64 -dev package conflicts with the amd64 one, so
#                             `tools/dev cross` unpacks it into its build folder instead)
set -euo pipefail

cross=0
packages=(build-essential cmake pkg-config clang-format
  libeigen3-dev libopencv-dev libyaml-cpp-dev libtbb-dev libboost-dev liblzf-dev
  libgtest-dev libgmock-dev libbenchmark-dev nlohmann-json3-dev libcamera-dev)
for arg in "$@"; do
  case "$arg" in
    --pcl) packages+=(libpcl-dev) ;;
    --train) packages+=(python3-torch python3-onnx python3-numpy python3-opencv python3-yaml) ;;
    --fuzz) packages+=(clang libclang-rt-14-dev) ;;
    --cross) cross=1
      packages+=(g++-aarch64-linux-gnu qemu-user libgtest-dev:arm64 libyaml-cpp0.7:arm64
        liblzf-dev:arm64) ;;
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "setup.sh: unknown option '$arg' (see --help)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
if [ "$cross" -eq 1 ] && ! dpkg --print-foreign-architectures | grep -qx arm64; then
  echo "setup: adding the arm64 architecture (multiarch) for the cross build"
  $SUDO dpkg --add-architecture arm64
fi
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "setup: done"

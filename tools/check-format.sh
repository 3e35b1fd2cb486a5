#!/usr/bin/env bash
# Fails when any tracked C++ file differs from .clang-format's style, when a driver or a kernel
# includes a stage's header, or when tools/check-docs.sh fails (docs that speak of how the
# project was made, CMake options that no build file reads).
set -euo pipefail
cd "$(dirname "$0")/.."
status=0
files=$(git ls-files '*.cpp' '*.hpp' '*.h' '*.cc')
if [ -n "$files" ]; then
  # shellcheck disable=SC2086
  if ! clang-format --dry-run -Werror $files; then
    echo "check-format: run 'clang-format -i' on the files above" >&2
    status=1
  else
    echo "check-format: $(echo "$files" | wc -l) files clean"
  fi
fi
# The layering of CMakeLists.txt: drivers and the kernels never include a stage's header (the
# types both need live at the top of include/alight/).
if layering=$(git grep -n '#include "alight/stages/' -- 'drivers/*' 'stages/kernels/*' \
  'include/alight/drivers/*' 'include/alight/kernels/*'); then
  echo "$layering" >&2
  echo "check-format: the lines above include a stage's header from a driver or a kernel" >&2
  status=1
fi
tools/check-docs.sh || status=1
exit "$status"

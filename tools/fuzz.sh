#!/usr/bin/env bash
# Builds the parser fuzzers with clang + libFuzzer (ASan + UBSan) and runs each briefly.
#   tools/fuzz.sh            ~30 s per fuzzer
#   FUZZ_SECONDS=300 tools/fuzz.sh
# Exits non-zero if a fuzzer finds a crash (the reproducer is left in $OUT_DIR), zero otherwise.
# Needs clang and libclang-rt-14-dev (tools/setup.sh --fuzz).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_FUZZER=${FUZZ_SECONDS:-30}
OUT_DIR=${FUZZ_OUT_DIR:-build-fuzz}
CXX=${FUZZ_CXX:-clang++}
command -v "$CXX" >/dev/null || { echo "fuzz.sh: $CXX not found (tools/setup.sh --fuzz)" >&2; exit 2; }
mkdir -p "$OUT_DIR"

flags=(-std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
  -Iinclude -I/usr/include/eigen3)

echo "== build pcd_fuzzer"
"$CXX" "${flags[@]}" fuzz/pcd_fuzzer.cpp stages/kernels/io/pcd.cpp -llzf -o "$OUT_DIR/pcd_fuzzer"

# Seed corpus: small valid files in every encoding, plus PCL's small test clouds when present.
corpus="$OUT_DIR/pcd_corpus"
mkdir -p "$corpus"
hdr() { printf 'VERSION 0.7\nFIELDS %s\nSIZE %s\nTYPE %s\nCOUNT %s\nWIDTH %s\nHEIGHT %s\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS %s\nDATA %s\n' "$@"; }
{ hdr "x y z" "4 4 4" "F F F" "1 1 1" 2 1 2 ascii; printf '1 2 3\nnan nan nan\n'; } >"$corpus/ascii.pcd"
{ hdr "x y z rgb label" "4 4 4 4 4" "F F F F U" "1 1 1 1 1" 1 2 2 ascii
  printf '1 2 3 4.2e6 7\n4 5 6 0 1\n'; } >"$corpus/organised.pcd"
{ hdr "x y z" "4 4 4" "F F F" "1 1 1" 2 1 2 binary; head -c 24 /dev/zero; } >"$corpus/binary.pcd"
# binary_compressed of 2 zero points: LZF literal run of 24 zero bytes.
{ hdr "x y z" "4 4 4" "F F F" "1 1 1" 2 1 2 binary_compressed
  printf '\x19\x00\x00\x00\x18\x00\x00\x00\x17'; head -c 24 /dev/zero; } >"$corpus/compressed.pcd"
data_dir=../shared/data/pcl
for f in bun0.pcd sac_plane_test.pcd; do
  [ -f "$data_dir/$f" ] && cp "$data_dir/$f" "$corpus/" || true
done

echo "== run pcd_fuzzer for ${SECONDS_PER_FUZZER}s"
"$OUT_DIR/pcd_fuzzer" -max_total_time="$SECONDS_PER_FUZZER" -rss_limit_mb=2048 -max_len=65536 \
  -dict=fuzz/pcd.dict -artifact_prefix="$OUT_DIR/" -print_final_stats=1 "$corpus" \
  2>"$OUT_DIR/pcd_fuzzer.log" || {
  echo "fuzz.sh: pcd_fuzzer found a problem; see $OUT_DIR/pcd_fuzzer.log and $OUT_DIR/crash-*" >&2
  tail -40 "$OUT_DIR/pcd_fuzzer.log" >&2
  exit 1
}
grep -E "stat::number_of_executed_runs|stat::new_units_added" "$OUT_DIR/pcd_fuzzer.log" || true
echo "fuzz.sh: no crash"

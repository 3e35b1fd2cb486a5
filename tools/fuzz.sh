#!/usr/bin/env bash
# Builds the parser fuzzers with clang + libFuzzer (ASan + UBSan) and runs each briefly
# (PCD, MAVLink, graph, scenario, calibration and dataset CSV files).
#   tools/fuzz.sh            30 s per fuzzer (tools/dev test: 20 s)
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

flags=(-std=c++20 -fsized-deallocation -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
  -Iinclude -I/usr/include/eigen3)

# run_fuzzer NAME LIBFUZZER_ARGS...: runs $OUT_DIR/NAME for SECONDS_PER_FUZZER on $corpus (a
# copy of the seeds: libFuzzer adds what it finds there); on a crash it shows the log's tail
# and the script exits 1.
run_fuzzer() {
  local name=$1
  shift
  echo "== run $name for ${SECONDS_PER_FUZZER}s"
  "$OUT_DIR/$name" -max_total_time="$SECONDS_PER_FUZZER" -rss_limit_mb=2048 "$@" \
    -artifact_prefix="$OUT_DIR/" -print_final_stats=1 "$corpus" 2>"$OUT_DIR/$name.log" || {
    echo "fuzz.sh: $name found a problem; see $OUT_DIR/$name.log and $OUT_DIR/crash-*" >&2
    tail -40 "$OUT_DIR/$name.log" >&2
    exit 1
  }
  grep -E "stat::number_of_executed_units|stat::average_exec_per_sec|stat::new_units_added" \
    "$OUT_DIR/$name.log" || true
}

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

run_fuzzer pcd_fuzzer -max_len=65536 -dict=fuzz/pcd.dict

echo "== build mavlink_fuzzer"
"$CXX" "${flags[@]}" fuzz/fuzz_mavlink.cpp drivers/mavlink/codec.cpp -o "$OUT_DIR/mavlink_fuzzer"

# Seed corpus: the test's reference frames (a chunk-size byte, then the frame bytes).
corpus="$OUT_DIR/mavlink_corpus"
mkdir -p "$corpus"
# shellcheck disable=SC2059 # the hex is turned into printf escapes on purpose
hex2bin() { printf "$(printf '%s' "$1" | sed 's/../\\x&/g')"; }
hex2bin 00fd09000007010100000078563412020c5104032144 >"$corpus/heartbeat.bin"
hex2bin 03fd0200000301014d00009001a78efd0a00000901bffd000006616c69676874206f6b330c >"$corpus/ack_text.bin"
hex2bin 00fd3c0000c82abf950000cb04fb711f0100000000803e000000bf000060400000003e0000803d01010000c03f000010c0000060400000803f00000000000000000000000003010bc2 >"$corpus/landing_target.bin"

run_fuzzer mavlink_fuzzer -max_len=4096
echo "== build graph_fuzzer"
"$CXX" "${flags[@]}" fuzz/fuzz_graph_yaml.cpp engine/graph.cpp -lyaml-cpp -o "$OUT_DIR/graph_fuzzer"

# Seed corpus: the shipped graphs, and the seeds kept in fuzz/corpus/graph/.
corpus="$OUT_DIR/graph_corpus"
mkdir -p "$corpus"
cp graphs/*.yaml fuzz/corpus/graph/* "$corpus/"

run_fuzzer graph_fuzzer -max_len=8192
echo "== build scenario_fuzzer"
# parse_scenario reaches the world generators, so the whole simulator is linked.
"$CXX" "${flags[@]}" -I/usr/include/opencv4 fuzz/fuzz_scenario_yaml.cpp drivers/sim/*.cpp \
  -lyaml-cpp $(pkg-config --libs opencv4) -o "$OUT_DIR/scenario_fuzzer"

corpus="$OUT_DIR/scenario_corpus"
mkdir -p "$corpus"
cp graphs/scenarios/*.yaml "$corpus/"

run_fuzzer scenario_fuzzer -max_len=8192 -timeout=10

echo "== build calibration_fuzzer"
"$CXX" "${flags[@]}" -I/usr/include/opencv4 fuzz/fuzz_calibration.cpp \
  drivers/replay/calibration_formats.cpp -lyaml-cpp $(pkg-config --libs opencv4) \
  -o "$OUT_DIR/calibration_fuzzer"

# Seed corpus: a Kalibr camchain, an EuRoC sensor.yaml and a ROS camera_info (fuzz/corpus/).
# libFuzzer adds what it finds to its corpus folder: a copy, not the repository's seeds.
corpus="$OUT_DIR/calibration_corpus"
mkdir -p "$corpus"
cp fuzz/corpus/calibration/* "$corpus/"
run_fuzzer calibration_fuzzer -max_len=8192 -timeout=10
echo "== build dataset_csv_fuzzer"
"$CXX" "${flags[@]}" -I/usr/include/opencv4 fuzz/fuzz_dataset_csv.cpp drivers/replay/csv.cpp \
  drivers/replay/dataset_check.cpp drivers/replay/dataset_reader.cpp drivers/replay/calibration.cpp \
  drivers/replay/calibration_formats.cpp drivers/sim/ground_truth.cpp -lyaml-cpp \
  $(pkg-config --libs opencv4) -o "$OUT_DIR/dataset_csv_fuzzer"

# Seed corpus: small valid and near-valid CSV sets of both layouts (fuzz/corpus/dataset_csv/).
corpus="$OUT_DIR/dataset_csv_corpus"
mkdir -p "$corpus"
cp fuzz/corpus/dataset_csv/* "$corpus/"
run_fuzzer dataset_csv_fuzzer -max_len=4096 -timeout=10
echo "fuzz.sh: no crash"

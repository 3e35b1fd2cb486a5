#!/usr/bin/env bash
# tools/eval-landing.sh against a stub `alight` (no pipeline run, a second or two): world
# selection (--seeds, --generator, files), --segment-mode, the JSON rows and summary, and a
# failing world that is recorded, does not stop the others, and makes the script exit 1.
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/bin/tools"
export STUB_LOG=$tmp/calls.log
cat > "$tmp/bin/tools/alight" <<'STUB'
#!/usr/bin/env bash
# Seed 12: no site; seed 13: the run fails; otherwise one unsafe patch (geometric).
cmd=$1
shift
if [ "$cmd" = run ]; then
  for a in "$@"; do
    case "$a" in
      driver.scenario=*) scenario=${a#*=} ;;
      segment.mode=*) mode=${a#*=} ;;
      map_report.out_dir=*) dir=${a#*=} ;;
    esac
  done
  echo "run $scenario $mode" >> "$STUB_LOG"
  case "$scenario" in
    *:13) echo "a warning"; echo "first line" >&2; echo "boom: world 13 exploded" >&2; exit 3 ;;
    *:12) acc=0.8 rec=null ;;
    *:11) acc=0.9 rec=0.7 ;;
    *) acc=0.95 rec=0.6 ;;
  esac
  mkdir -p "$dir"
  echo "stamp_ns,x_m,y_m,z_m,cost,j_d_m,j_un_m,patch_min_x,patch_min_y,patch_max_x,patch_max_y,false_safe_cells" > "$dir/sites.csv"
  case "$scenario" in *:12) ;; *) echo "1,0,0,0,0,0,0,0,0,4,4,0" >> "$dir/sites.csv" ;; esac
  echo "{\"frames\": 7, \"reports\": {\"map_report\": {\"accuracy\": $acc, \"precision_safe\": 1.0,
    \"recall_safe\": $rec, \"evaluated\": 200, \"unknown\": 50, \"false_safe_in_chosen_patches\": 2},
    \"assess\": {\"site\": null}}}"
elif [ "$cmd" = eval ] && [ "$1" = sites ]; then
  n=$(($(wc -l < "$3") - 1))
  echo "{\"site_messages\": $n, \"patches\": $n, \"patches_unsafe\": $n, \"patches_geometric_hazard\": $n,
    \"patches_semantic_only\": 0, \"unsafe_reasons\": {\"slope\": 0, \"roughness\": $n, \"class_or_obstacle\": 0}}"
else
  exit 9
fi
STUB
chmod +x "$tmp/bin/tools/alight"
fail() { echo "FAIL: $*" >&2; exit 1; }
script=$repo/tools/eval-landing.sh
export BUILD_DIR=$tmp/bin

"$script" --help | grep -q -- "--seeds A..B" || fail "--help does not document --seeds"
for bad in "--seeds 5..2" "--seeds x" "--generator foo" "--segment-mode foo" "--bogus"; do
  rc=0
  # shellcheck disable=SC2086
  "$script" $bad > /dev/null 2>&1 || rc=$?
  [ "$rc" = 2 ] || fail "'$bad' exited $rc, not 2 (a usage error)"
done

rc=0
OUT_DIR=$tmp/out "$script" --json --segment-mode none --seeds 11..13 --generator random \
  graphs/scenarios/hall_long_waypoints.yaml > "$tmp/out.json" 2> "$tmp/err.txt" || rc=$?
[ "$rc" = 1 ] || fail "a failed world must make the script exit 1 (got $rc)"
grep -q "boom: world 13 exploded" "$tmp/err.txt" || fail "the failure is not reported on stderr"
python3 - "$tmp/out.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
rows, s = d["worlds"], d["summary"]
assert [r["scenario"] for r in rows] == ["random_11", "random_12", "random_13",
                                         "hall_long_waypoints"], rows
assert rows[0]["world"] == "random:11" and rows[0]["labels"] == "none", rows[0]
assert rows[0]["unknown_share"] == 0.25 and rows[0]["chosen_patches_geometric_hazard"] == 1
f = rows[2]["failed"]
assert f["step"] == "run" and f["exit_status"] == 3, f
assert f["stderr_tail"][-1] == "boom: world 13 exploded", f
assert rows[3]["failed"] is None and rows[3]["accuracy"] == 0.95
assert s["worlds"] == 4 and s["failed"] == 1 and s["failed_worlds"] == ["random_13"], s
assert abs(s["mean_accuracy"] - (0.9 + 0.8 + 0.95) / 3) < 1e-9, s
assert s["worst_accuracy"] == 0.8 and s["worst_accuracy_world"] == "random_12", s
assert abs(s["mean_recall_safe"] - 0.65) < 1e-9 and s["worst_recall_safe_world"] == "hall_long_waypoints", s
assert s["chosen_patches_unsafe"] == 2 and s["chosen_patches_geometric_hazard"] == 2, s
assert s["worlds_without_site"] == 1 and s["worlds_without_site_names"] == ["random_12"], s
PY
grep -q "^run random:11 none$" "$STUB_LOG" || fail "seed 11 was not flown as random:11 with segment.mode=none"
grep -q "^run graphs/scenarios/hall_long_waypoints.yaml none$" "$STUB_LOG" || fail "file world"

: > "$STUB_LOG"
OUT_DIR=$tmp/out2 "$script" --ground-truth-labels --seeds 11 > "$tmp/out.txt"
grep -q "^run hazard:11 ground_truth$" "$STUB_LOG" || fail "the default generator is not hazard"
grep -q "^hazard_11 " "$tmp/out.txt" || fail "no row for hazard_11"
grep -q "mean accuracy 90.00% over 1 worlds" "$tmp/out.txt" || fail "no summary line"
echo "eval-landing script test: ok"

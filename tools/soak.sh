#!/usr/bin/env bash
# Soak test of the landing graph: replays N frames through graphs/landing_replay.yaml and
# watches the process's resident memory, which must stay flat once the graph is warm.
#   tools/soak.sh [--frames N] [--deterministic] [--interval S] [--warmup N]
#                 [--max-slope-kb KB] [--recording DIR] [--json] [-- ALIGHT_RUN_ARGS...]
#   OUT_DIR=DIR tools/soak.sh --report-only [--warmup N] [--max-slope-kb KB] [--json]
# The recording is a short flight over the paper's hall (120 frames at 4 Hz, rendered once by
# `alight sim`, or DIR from --recording, any alight-layout dataset); the replayed dataset
# loops it: its CSV rows name the recording's images over and over, with strictly increasing
# stamps, and each frame keeps its recorded pose, so the map covers the same ground on every
# loop. Real time by default (the graph's 8 Hz source, drops and deadline misses as in
# flight); --deterministic runs as fast as the machine allows, with back-pressure (no drops).
# VmRSS is read from /proc/PID/status every S seconds (default 5); a sample's frame is
# estimated from its time (the run's frames over its wall time). After the warm-up (default:
# 10% of the frames run, and at least two loops) the RSS is fitted with a line against frames;
# PASS when its slope is at most --max-slope-kb kB per 10^4 frames (default 512, a leak of
# about 52 bytes a frame) and no stage failed.
# Progress goes to stderr when it is a terminal; the summary table (or JSON) to stdout.
# Needs a built `alight` (BUILD_DIR, default build) and python3. Files go to OUT_DIR
# (default: a new temporary folder): samples.tsv (seconds, frame, kB), summary.json, run.log.
# --report-only recomputes the figures of the run in OUT_DIR. Exit status: 0 PASS, 1 FAIL, 2 a
# usage or setup error. Not run in CI (it takes hours).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
frames=100000 deterministic=0 interval=5 warmup="" max_slope=512 recording="" json=0 report=0
run_args=()
need() { [ "$2" -gt 1 ] || { echo "soak: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --frames) need "$1" $#; frames=$2; shift 2 ;;
    --interval) need "$1" $#; interval=$2; shift 2 ;;
    --warmup) need "$1" $#; warmup=$2; shift 2 ;;
    --max-slope-kb) need "$1" $#; max_slope=$2; shift 2 ;;
    --recording) need "$1" $#; recording=$2; shift 2 ;;
    --deterministic) deterministic=1; shift ;;
    --json) json=1; shift ;;
    --report-only) report=1; shift ;;
    --) shift; run_args=("$@"); break ;;
    -h|--help) sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "soak: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if ! [[ "$frames" =~ ^[0-9]+$ ]] || [ "$frames" -lt 100 ]; then
  echo "soak: --frames must be an integer >= 100" >&2
  exit 2
fi
if [ "$report" = 1 ]; then
  if [ -z "${OUT_DIR:-}" ] || [ ! -f "$OUT_DIR/run.times" ]; then
    echo "soak: --report-only needs OUT_DIR with a run's files" >&2
    exit 2
  fi
  out=$OUT_DIR
  read -r t_launch t_end rc mode loop_frames run_warmup interval <"$out/run.times"
  [ -n "$warmup" ] || warmup=$run_warmup
else
alight="$BUILD_DIR/tools/alight"
[ -x "$alight" ] || { echo "soak: $alight not built (BUILD_DIR=$BUILD_DIR)" >&2; exit 2; }
command -v python3 >/dev/null || { echo "soak: python3 not found" >&2; exit 2; }
out=${OUT_DIR:-$(mktemp -d /tmp/alight-soak.XXXXXX)}
mkdir -p "$out"
tty=0
[ -t 2 ] && tty=1
say() { echo "soak: $*" >&2; }

# --- The recording, and the looped dataset built on it ---------------------------------------
if [ -z "$recording" ]; then
  recording="$out/recording"
  if [ ! -f "$recording/calib.yaml" ]; then
    say "rendering the recording (120 frames of graphs/scenarios/hall_high_density_low.yaml)"
    "$alight" sim graphs/scenarios/hall_high_density_low.yaml --out "$recording" --every 5 \
      --frames 120 --threads 2 >"$out/sim.log"
  fi
fi
if [ ! -f "$recording/calib.yaml" ] || [ ! -f "$recording/cam0/data.csv" ]; then
  echo "soak: $recording is not an alight-layout dataset" >&2
  exit 2
fi
recording=$(cd "$recording" && pwd)
loop="$out/loop"
rm -rf "$loop"
mkdir -p "$loop"
cp "$recording/calib.yaml" "$loop/"
[ -d "$recording/ground_truth" ] && ln -s "$recording/ground_truth" "$loop/ground_truth"
python3 - "$recording" "$loop" "$frames" <<'PY'
import os, sys
src, dst, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
def rows(path):
    with open(path) as f:
        return [l.rstrip("\r\n").split(",") for l in f if l.strip() and not l.startswith("#")]
cam0 = rows(f"{src}/cam0/data.csv")
stamps = [int(r[0]) for r in cam0]
if len(stamps) < 2:
    sys.exit("soak: the recording needs at least 2 frames")
period = (stamps[-1] - stamps[0]) // (len(stamps) - 1)
span = stamps[-1] - stamps[0] + period  # one loop
streams = [s for s in ("cam0", "cam1", "rgb", "depth", "labels")
           if os.path.exists(f"{src}/{s}/data.csv")]
files = {s: {int(r[0]): r[1] for r in rows(f"{src}/{s}/data.csv")} for s in streams}
# Each frame's pose: the recorded row at its stamp, else the nearest one before it.
poses = [(int(r[0]), r[1:]) for r in rows(f"{src}/pose/data.csv")]
frame_pose, j = {}, 0
for t in stamps:
    while j + 1 < len(poses) and poses[j + 1][0] <= t:
        j += 1
    frame_pose[t] = poses[j][1]
k = len(stamps)
for s in streams:
    os.makedirs(f"{dst}/{s}")
    os.symlink(f"{src}/{s}/data", f"{dst}/{s}/data")
    with open(f"{dst}/{s}/data.csv", "w") as f:
        f.write("#timestamp [ns],filename\n")
        for i in range(n):
            t = stamps[i % k]
            if t in files[s]:
                f.write(f"{t + (i // k) * span},{files[s][t]}\n")
os.makedirs(f"{dst}/pose")
with open(f"{dst}/pose/data.csv", "w") as f:
    f.write("#timestamp [ns],p_x [m],p_y [m],p_z [m],q_w,q_x,q_y,q_z\n")
    for i in range(n):
        t = stamps[i % k]
        f.write(f"{t + (i // k) * span}," + ",".join(frame_pose[t]) + "\n")
print(k, file=open(f"{dst}/loop_frames", "w"))
PY
loop_frames=$(cat "$loop/loop_frames")
[ -n "$warmup" ] || warmup=auto

# --- The run ---------------------------------------------------------------------------------
mode=realtime
args=(run graphs/landing_replay.yaml --set "driver.dataset=$loop"
  --set "map_report.out_dir=$out/map" --frames "$frames" --summary-out "$out/summary.json")
if [ "$deterministic" = 1 ]; then
  args+=(--deterministic)
  mode=deterministic
fi
args+=("${run_args[@]}")
say "alight ${args[*]}"
say "$frames frames ($mode), a loop of $loop_frames recorded frames, RSS every ${interval}s"
: >"$out/samples.raw"
t_launch=$(date +%s.%N)
"$alight" "${args[@]}" >"$out/run.log" 2>&1 &
pid=$!
trap 'kill "$pid" 2>/dev/null || true' INT TERM
while kill -0 "$pid" 2>/dev/null; do
  now=$(date +%s.%N)
  rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  hwm=$(awk '/^VmHWM:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  threads=$(awk '/^Threads:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  if [ -n "$rss" ] && [ -n "$hwm" ] && [ -n "$threads" ]; then
    el=$(awk -v a="$now" -v b="$t_launch" 'BEGIN {printf "%.1f", a - b}')
    echo "$el $rss $hwm $threads" >>"$out/samples.raw"
    if [ "$tty" = 1 ]; then
      printf '\rsoak: %6.0fs  RSS %d kB, peak %d kB  ' "$el" "$rss" "$hwm" >&2
    fi
  fi
  sleep "$interval"
done
rc=0
wait "$pid" || rc=$?
t_end=$(date +%s.%N)
trap - INT TERM
[ "$tty" = 1 ] && echo >&2
[ -f "$out/summary.json" ] || { echo "soak: the run left no summary (exit $rc); see $out/run.log" >&2; tail -5 "$out/run.log" >&2; exit 2; }

echo "$t_launch $t_end $rc $mode $loop_frames $warmup $interval" >"$out/run.times"
fi

# --- The figures -----------------------------------------------------------------------------
python3 - "$out" "$t_launch" "$t_end" "$rc" "$warmup" "$max_slope" "$json" "$mode" "$loop_frames" "$interval" <<'PY'
import json, sys
out, t_launch, t_end, rc, warmup, max_slope, as_json, mode, loop_frames, interval = sys.argv[1:]
t_launch, t_end, rc = float(t_launch), float(t_end), int(rc)
max_slope, interval = float(max_slope), float(interval)
s = json.load(open(f"{out}/summary.json"))
frames, wall = int(s["frames"]), float(s["wall_s"])
# The warm-up: 10% of the frames the run made (a --duration may end it early), at least two loops.
warmup = max(frames // 10, 2 * int(loop_frames)) if warmup == "auto" else int(warmup)
# The graph's threads live from its start to its end, so the samples with the most threads
# are the run's (the others are setup and teardown). Its frames are spread evenly over its
# wall time, which ends about half a sampling interval after its last sample.
raw = [tuple(float(v) for v in line.split()) for line in open(f"{out}/samples.raw")]
most = max((r[3] for r in raw), default=0)
in_run = [r for r in raw if r[3] == most]
t_run_end = min(in_run[-1][0] + interval / 2, t_end - t_launch) if in_run else t_end - t_launch
t0 = t_run_end - wall
samples = []
for el, rss, hwm, _ in in_run:
    f = 0 if wall <= 0 else round(frames * min(max((el - t0) / wall, 0.0), 1.0))
    samples.append((el, f, int(rss), int(hwm)))
hwm_all = max((int(r[2]) for r in raw), default=None)
with open(f"{out}/samples.tsv", "w") as f:
    f.write("seconds\tframe_est\trss_kb\n")
    for el, fr, rss, _ in samples:
        f.write(f"{el}\t{fr}\t{rss}\n")
after = [(fr, rss) for _, fr, rss, _ in samples if fr >= warmup]
slope = None
if len(after) >= 3 and after[-1][0] > after[0][0]:
    n = len(after)
    mx = sum(x for x, _ in after) / n
    my = sum(y for _, y in after) / n
    sxx = sum((x - mx) ** 2 for x, _ in after)
    sxy = sum((x - mx) * (y - my) for x, y in after)
    slope = sxy / sxx * 1e4 if sxx > 0 else 0.0
stages = s["stages"]
misses = sum(st["deadline_misses"] for st in stages)
failures = sum(st["failures"] for st in stages)
missed_ticks = sum(st["missed_ticks"] for st in stages)
drops = sum(e["dropped_overflow"] + e["dropped_unmatched"] for e in s["edges"])
res = {
    "mode": mode,
    "frames": frames,
    "wall_s": round(wall, 1),
    "loop_frames": int(loop_frames),
    "warmup_frames": warmup,
    "samples": len(samples),
    "rss_start_kb": samples[0][2] if samples else None,
    "rss_warmup_kb": after[0][1] if after else None,
    "rss_end_kb": samples[-1][2] if samples else None,
    "rss_max_kb": hwm_all,
    "slope_kb_per_1e4_frames": None if slope is None else round(slope, 1),
    "max_slope_kb_per_1e4_frames": max_slope,
    "drops": drops,
    "missed_ticks": missed_ticks,
    "deadline_misses": misses,
    "deadline_misses_by_stage": {st["name"]: st["deadline_misses"] for st in stages
                                 if st["deadline_misses"]},
    "failures": failures,
    "exit_status": rc,
    "out_dir": out,
}
ok = slope is not None and slope <= max_slope and failures == 0 and rc == 0
res["verdict"] = "PASS" if ok else "FAIL"
if slope is None:
    res["why"] = "too few samples after the warm-up"
elif not ok:
    res["why"] = "; ".join(w for w in (
        f"slope {slope:.0f} kB per 10^4 frames > {max_slope:.0f}" if slope > max_slope else "",
        f"{failures} stage failures" if failures else "",
        f"alight run exited {rc}" if rc else "") if w)
json.dump(res, open(f"{out}/soak.json", "w"), indent=2)
if as_json == "1":
    print(json.dumps(res, indent=2))
    sys.exit(0 if ok else 1)
def kb(v):
    return "-" if v is None else f"{v} kB ({v / 1024:.1f} MiB)"
rows = [
    ("mode", mode),
    ("frames", f"{frames} in {wall:.0f} s ({frames / wall:.1f} frames/s)" if wall > 0 else str(frames)),
    ("warm-up", f"{warmup} frames (loop of {loop_frames})"),
    ("RSS at warm-up", kb(res["rss_warmup_kb"])),
    ("RSS at end", kb(res["rss_end_kb"])),
    ("RSS max (VmHWM)", kb(res["rss_max_kb"])),
    ("slope", "-" if slope is None else f"{slope:.1f} kB per 10^4 frames (limit {max_slope:.0f})"),
    ("drops", f"{drops} on edges, {missed_ticks} missed source ticks"),
    ("deadline misses", f"{misses}" + (" (" + ", ".join(f"{k} {v}" for k, v in
                         res["deadline_misses_by_stage"].items()) + ")" if misses else "")),
    ("stage failures", str(failures)),
    ("verdict", res["verdict"] + (f": {res['why']}" if "why" in res else "")),
]
w = max(len(k) for k, _ in rows)
for k, v in rows:
    print(f"{k:<{w}}  {v}")
print(f"(samples: {out}/samples.tsv, summary: {out}/summary.json)")
sys.exit(0 if ok else 1)
PY

#!/usr/bin/env bash
# Flies a suite of closed-loop landing missions (`alight mission`, graphs/mission.yaml) and
# prints one row per mission: the outcome (landed, gave_up, crashed, failed), whether the
# touchdown was safe on the true surface, its distance from the final planned point, time to
# land, distance flown, aborts, map updates per second, deadline misses and map accuracy;
# then a summary: landed / gave up / crashed / failed counts, unsafe touchdowns, touchdown
# error (median, worst), the slowest map update rate, and deadline misses.
#   tools/eval-missions.sh [--seeds A..B|N]... [--variant plain|walk|intruder]...
#                          [--deterministic] [--set NODE.PARAM=VALUE]... [--json]
#                          [SCENARIO...]
# Worlds: scenario files (or any `alight mission` SCENARIO, e.g. hazard:12+walk), and
# generated worlds: --seeds A..B adds hazard:SEED for each seed and each --variant (default
# plain; walk adds people who walk across the area, intruder a person who walks onto the
# chosen site during the descent; both need the simulator's walkers). With no worlds: every
# shipped scenario (graphs/scenarios/hall_*.yaml and outdoor_field.yaml).
# --deterministic flies every mission on the replay clock: the same outcomes, digests and
# JSON on every run. --set is passed to every mission. --json prints {"missions": [...],
# "summary": {...}} instead of the table.
# A mission whose `alight mission` fails to run (exit 1 or 2) is reported as failed, the others
# still fly, and the script exits 1. An unsafe touchdown or a crash also exits 1.
# On a terminal, stderr shows progress: [i/n] NAME ... outcome (seconds).
# Needs a built binary (BUILD_DIR, default build). A mission takes a minute or two. Each
# mission's JSON (OUT_DIR/NAME.json), stderr and map (OUT_DIR/NAME/) stay in OUT_DIR (default:
# a new temporary folder).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
alight=$BUILD_DIR/tools/alight
usage() { echo "eval-missions: $*" >&2; exit 2; }
json=0 sets=() worlds=() seeds=() variants=() mission_args=()
while [ $# -gt 0 ]; do
  arg=$1
  shift
  case "$arg" in
    --seeds)
      [ $# -gt 0 ] || usage "$arg needs A..B or N"
      if [[ $1 =~ ^([0-9]+)\.\.([0-9]+)$ ]]; then
        a=$((10#${BASH_REMATCH[1]})) b=$((10#${BASH_REMATCH[2]}))
        [ "$a" -le "$b" ] || usage "--seeds $1: the first seed is above the last"
      elif [[ $1 =~ ^[0-9]+$ ]]; then
        a=$((10#$1)) b=$a
      else
        usage "--seeds: '$1' is not A..B or N (non-negative integers)"
      fi
      for ((k = a; k <= b; k++)); do seeds+=("$k"); done
      shift ;;
    --variant)
      [ $# -gt 0 ] || usage "$arg needs plain, walk or intruder"
      case "$1" in
        plain | walk | intruder) variants+=("$1") ;;
        *) usage "--variant: '$1' is not plain, walk or intruder" ;;
      esac
      shift ;;
    --set)
      [ $# -gt 0 ] || usage "$arg needs NODE.PARAM=VALUE"
      sets+=(--set "$1")
      shift ;;
    --deterministic) mission_args+=(--deterministic) ;;
    --json) json=1 ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) usage "unknown option '$arg' (see --help)" ;;
    *) worlds+=("$arg") ;;
  esac
done
[ ${#variants[@]} -gt 0 ] || variants=(plain)
for s in ${seeds[@]+"${seeds[@]}"}; do
  for v in "${variants[@]}"; do
    case "$v" in
      plain) worlds+=("hazard:$s") ;;
      walk) worlds+=("hazard:$s+walk") ;;
      intruder) worlds+=("hazard:$s+intruder") ;;
    esac
  done
done
if [ ${#worlds[@]} -eq 0 ]; then
  for s in graphs/scenarios/hall_*.yaml graphs/scenarios/outdoor_field.yaml; do worlds+=("$s"); done
fi
[ -x "$alight" ] || usage "$alight: not built (set BUILD_DIR, or build the alight target)"
out=${OUT_DIR:-$(mktemp -d)}
mkdir -p "$out"
progress=0
[ -t 2 ] && progress=1
manifest=$out/manifest.tsv
: > "$manifest"
n=${#worlds[@]} i=0
for w in "${worlds[@]}"; do
  i=$((i + 1))
  name=$(basename "$w" .yaml | tr ':+' '__')
  [ "$progress" = 0 ] || printf '[%d/%d] %s ... ' "$i" "$n" "$name" >&2
  t0=$(date +%s.%N)
  rc=0
  rm -rf "${out:?}/$name"
  "$alight" mission "$w" --json --out "$out/$name" ${sets[@]+"${sets[@]}"} \
    ${mission_args[@]+"${mission_args[@]}"} > "$out/$name.json" 2> "$out/$name.stderr" || rc=$?
  secs=$(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" \
    "$t0" "$(date +%s.%N)")
  printf '%s\t%s\t%s\t%s\n' "$name" "$w" "$secs" "$rc" >> "$manifest"
  if [ "$progress" = 1 ]; then
    outcome=$(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(r['outcome'] + ('' if r['outcome'] != 'landed' else (' safe' if r['touchdown_safe'] else ' UNSAFE')))" "$out/$name.json" 2>/dev/null || echo "did not run (exit $rc)")
    echo "$outcome (${secs} s)" >&2
  fi
  if [ "$rc" = 1 ] || [ "$rc" = 2 ]; then
    echo "eval-missions: $name: alight mission exited $rc; last lines of its stderr:" >&2
    tail -n 5 "$out/$name.stderr" | sed 's/^/  /' >&2
  fi
done
det=0
[ ${#mission_args[@]} -gt 0 ] && det=1
python3 - "$out" "$json" "$det" <<'PY'
import json, os, statistics, sys
out, as_json, det = sys.argv[1], sys.argv[2] == "1", sys.argv[3] == "1"
rows = []
for line in open(os.path.join(out, "manifest.tsv")):
    name, world, secs, rc = line.rstrip("\n").split("\t")
    row = {"mission": name, "world": world, "seconds": float(secs), "exit_status": int(rc)}
    try:
        r = json.load(open(os.path.join(out, name + ".json")))
        for k in ("outcome", "touchdown_safe", "touchdown_error_m", "time_to_land_s",
                  "distance_m", "aborts", "map_accuracy", "map_updates_hz", "deadline_misses",
                  "stage_failures", "digest"):
            row[k] = r.get(k)
        aborts = r.get("reports", {}).get("mission", {}).get("aborts", [])
        row["abort_reasons"] = [a["reason"] for a in aborts]
        drv = r.get("reports", {}).get("driver", {})
        row["intruder_sent"] = drv.get("intruder_sent", False)
        if row["intruder_sent"]:
            # The first abort after the intruder set off, and how high above its site.
            sent, site = drv["intruder_sent_s"], drv["intruder_site"]
            after = [a for a in aborts if a["t_s"] >= sent]
            row["intruder_abort_height_m"] = (after[0]["above_site_m"] if after else None)
        row["touchdown_person_m"] = drv.get("touchdown_person_m")
    except (OSError, ValueError, KeyError, TypeError) as e:
        row["outcome"] = "failed"
        row["error"] = f"{type(e).__name__}: {e}"
    if det:
        # Replay: wall-clock figures differ from run to run; everything else must not.
        row.pop("seconds", None)
        row.pop("deadline_misses", None)
    rows.append(row)

def count(o):
    return sum(1 for r in rows if r.get("outcome") == o)
landed = [r for r in rows if r.get("outcome") == "landed"]
errors = sorted(r["touchdown_error_m"] for r in landed if r.get("touchdown_error_m") is not None)
rates = [(r["map_updates_hz"], r["mission"]) for r in rows if r.get("map_updates_hz")]
summary = {
    "missions": len(rows), "landed": len(landed), "gave_up": count("gave_up"),
    "crashed": count("crashed"), "failed": count("failed"),
    "unsafe_touchdowns": sum(1 for r in landed if not r.get("touchdown_safe")),
    "landed_share": len(landed) / len(rows) if rows else None,
    "touchdown_error_median_m": statistics.median(errors) if errors else None,
    "touchdown_error_max_m": errors[-1] if errors else None,
    "touchdowns_over_0_1_m": sum(1 for e in errors if e > 0.1),
    "aborts": sum(r.get("aborts") or 0 for r in rows),
    "slowest_map_updates_hz": min(rates)[0] if rates else None,
    "slowest_map_updates_mission": min(rates)[1] if rates else None,
    "deadline_misses": None if det else sum(r.get("deadline_misses") or 0 for r in rows),
    "intruder_missions": sum(1 for r in rows if r.get("intruder_sent")),
    "intruder_aborted_above_1m": sum(1 for r in rows if r.get("intruder_sent")
                                     and r.get("intruder_abort_height_m") is not None
                                     and r["intruder_abort_height_m"] > 1.0),
}
if as_json:
    print(json.dumps({"missions": rows, "summary": summary}, indent=2, sort_keys=True))
else:
    def f(v, fmt):
        return "-" if v is None else fmt.format(v)
    print(f"{'mission':<34} {'outcome':<8} {'safe':<5} {'err m':>6} {'land s':>7} "
          f"{'dist m':>7} {'aborts':>6} {'map Hz':>6} {'miss':>5} {'map acc':>8}")
    for r in rows:
        safe = "-" if r.get("outcome") != "landed" else ("yes" if r.get("touchdown_safe") else "NO")
        print(f"{r['mission']:<34} {r.get('outcome', '?'):<8} {safe:<5} "
              f"{f(r.get('touchdown_error_m'), '{:.3f}'):>6} {f(r.get('time_to_land_s'), '{:.1f}'):>7} "
              f"{f(r.get('distance_m'), '{:.1f}'):>7} {f(r.get('aborts'), '{}'):>6} "
              f"{f(r.get('map_updates_hz'), '{:.1f}'):>6} {f(r.get('deadline_misses'), '{}'):>5} "
              f"{f(r.get('map_accuracy'), '{:.2%}'):>8}")
        for reason in r.get("abort_reasons", []):
            print(f"{'':<36}abort: {reason}")
        if r.get("intruder_sent"):
            h = r.get("intruder_abort_height_m")
            print(f"{'':<36}intruder on the site: " +
                  ("NO abort" if h is None else f"aborted at {h:.2f} m"))
    s = summary
    print(f"\n{s['missions']} missions: {s['landed']} landed, {s['gave_up']} gave up, "
          f"{s['crashed']} crashed, {s['failed']} failed; {s['unsafe_touchdowns']} unsafe "
          f"touchdowns; {s['aborts']} aborts")
    if errors:
        print(f"touchdown error: median {s['touchdown_error_median_m']:.3f} m, worst "
              f"{s['touchdown_error_max_m']:.3f} m, {s['touchdowns_over_0_1_m']} over 0.1 m")
    if s["intruder_missions"]:
        print(f"intruders: {s['intruder_missions']} walked onto the chosen site, "
              f"{s['intruder_aborted_above_1m']} aborted above 1 m")
    if rates:
        print(f"map updates: slowest {s['slowest_map_updates_hz']:.1f} Hz "
              f"({s['slowest_map_updates_mission']}); {s['deadline_misses']} deadline misses")
bad = summary["failed"] or summary["crashed"] or summary["unsafe_touchdowns"]
sys.exit(1 if bad else 0)
PY

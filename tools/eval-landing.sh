#!/usr/bin/env bash
# Runs graphs/landing.yaml on a set of simulated worlds and prints, one row per world, the map
# accuracy, safe precision and safe recall against the simulator's ground truth, the share of
# scored cells the map never observed, the false-safe cells inside chosen patches (per-cell
# truth), and the distinct chosen patches that fail the paper's limits judged whole on the
# true surface (`alight eval sites`), with how many of those hold a geometric hazard; then a
# summary over the worlds.
#   tools/eval-landing.sh [--seeds A..B|N]... [--generator hazard|random]
#                         [--segment-mode model|ground_truth|none] [--ground-truth-labels]
#                         [--truth-plane-radius-cells N] [--set NODE.PARAM=VALUE]... [--frames N]
#                         [--json]
#                         [SCENARIO.yaml...]
# Worlds: scenario files, and generated worlds: --seeds A..B adds the seeds A to B (--seeds N
# the one seed N), each flown as `--set driver.scenario=GEN:SEED` and named GEN_SEED. GEN is
# the --generator, one for every seed: hazard (default: worlds built around landing hazards)
# or random (the segmentation training worlds, random_scenario). Files and seeds may be mixed
# and run in the order given. With neither: every shipped scenario
# (graphs/scenarios/hall_*.yaml and outdoor_field.yaml).
# --segment-mode MODE passes --set segment.mode=MODE: model (default, the network),
# ground_truth (the simulator's labels; --ground-truth-labels is the same), or none (every
# point a candidate, no semantic evidence: geometry alone).
# --set is passed to every `alight run` (e.g. --set segment.model_path=other.onnx).
# --frames N flies only the first N camera frames of each world (generated flights are long:
# a few thousand frames); the map is scored over the cells overflown until then.
# --truth-plane-radius-cells 0 scores against the stricter truth of one plane per 0.1 m cell
# (default 1: the plane under the drone's 0.3 m footprint; docs/simulator.md).
# Columns: accuracy, precision and recall (positive class safe) over the overflown cells;
# unknown: share of them the map never observed; false-safe: cells the per-cell truth calls
# unsafe inside chosen patches (each site message counted); unsafe: distinct chosen patches
# unsafe judged whole, of all distinct chosen patches; geometric: of the unsafe ones, those
# whose plane exceeds the slope or roughness limit (an obstacle or a height step inside shows
# here: what a geometry-only map should see); the rest are semantic only (flat but of an
# unsafe class, e.g. water; `alight eval sites --help`).
# Summary: mean and worst accuracy and safe recall (with the world), total unsafe and
# geometric-hazard patches, and the worlds where no site was chosen at any frame.
# --json prints {"worlds": [one object per world], "summary": {...}} instead of the table.
# A world whose `alight run` or `alight eval sites` fails is reported as failed (the exit
# status and the last lines of its stderr, in its row and on stderr), the others still run,
# and the script exits 1 at the end. Usage errors exit 2.
# On a terminal, stderr shows progress: [i/n] NAME ... done (seconds).
# Needs a built binary (BUILD_DIR, default build). Each run takes about half a minute. Each
# world's map and sites.csv (OUT_DIR/NAME/), run summary (OUT_DIR/NAME.json), stderr
# (OUT_DIR/NAME.stderr) and patch verdicts (OUT_DIR/NAME.sites.json) stay in OUT_DIR
# (default: a new temporary folder).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
alight=$BUILD_DIR/tools/alight
usage() { echo "eval-landing: $*" >&2; exit 2; }
mode=model json=0 truth_radius=1 generator=hazard sets=() worlds=() run_args=()
while [ $# -gt 0 ]; do
  arg=$1
  shift
  case "$arg" in
    --ground-truth-labels) mode=ground_truth ;;
    --segment-mode)
      [ $# -gt 0 ] || usage "$arg needs model, ground_truth or none"
      case "$1" in
        model | ground_truth | none) mode=$1 ;;
        *) usage "--segment-mode: '$1' is not model, ground_truth or none" ;;
      esac
      shift ;;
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
      for ((k = a; k <= b; k++)); do worlds+=("seed:$k"); done
      shift ;;
    --generator)
      [ $# -gt 0 ] || usage "$arg needs hazard or random"
      case "$1" in
        hazard | random) generator=$1 ;;
        *) usage "--generator: '$1' is not hazard or random" ;;
      esac
      shift ;;
    --truth-plane-radius-cells)
      [ $# -gt 0 ] || usage "$arg needs a value"
      truth_radius=$1
      shift ;;
    --set)
      [ $# -gt 0 ] || usage "$arg needs NODE.PARAM=VALUE"
      sets+=(--set "$1")
      shift ;;
    --frames)
      [ $# -gt 0 ] || usage "$arg needs a count"
      [[ $1 =~ ^[1-9][0-9]*$ ]] || usage "--frames: '$1' is not a positive integer"
      run_args+=(--frames "$1")
      shift ;;
    --json) json=1 ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) usage "unknown option '$arg' (see --help)" ;;
    *) worlds+=("file:$arg") ;;
  esac
done
if [ ${#worlds[@]} -eq 0 ]; then
  for s in graphs/scenarios/hall_*.yaml graphs/scenarios/outdoor_field.yaml; do
    worlds+=("file:$s")
  done
fi
[ -x "$alight" ] || usage "$alight: not built (set BUILD_DIR, or build the alight target)"
out=${OUT_DIR:-$(mktemp -d)}
mkdir -p "$out"
progress=0
[ -t 2 ] && progress=1
# One line per world for the report: NAME<TAB>SCENARIO ARGUMENT<TAB>SECONDS<TAB>FAILED STEP<TAB>RC
manifest=$out/manifest.tsv
: > "$manifest"
declare -A used
n=${#worlds[@]} i=0
for w in "${worlds[@]}"; do
  i=$((i + 1))
  if [ "${w%%:*}" = seed ]; then
    scenario=$generator:${w#seed:}
    name=${generator}_${w#seed:}
  else
    scenario=${w#file:}
    name=$(basename "$scenario" .yaml)
  fi
  base=$name k=2
  while [ -n "${used[$name]:-}" ]; do name=${base}_$k k=$((k + 1)); done
  used[$name]=1
  [ "$progress" = 0 ] || printf '[%d/%d] %s ... ' "$i" "$n" "$name" >&2
  t0=$(date +%s.%N)
  step="" rc=0
  rm -rf "${out:?}/$name" "$out/$name.json" "$out/$name.sites.json"
  "$alight" run graphs/landing.yaml --json --set "driver.scenario=$scenario" \
    --set "segment.mode=$mode" --set "driver.truth_plane_radius_cells=$truth_radius" \
    --set "map_report.out_dir=$out/$name" ${sets[@]+"${sets[@]}"} ${run_args[@]+"${run_args[@]}"} \
    > "$out/$name.json" 2> "$out/$name.stderr" || { rc=$?; step=run; }
  if [ -z "$step" ]; then
    "$alight" eval sites "$scenario" "$out/$name/sites.csv" --json > "$out/$name.sites.json" \
      2>> "$out/$name.stderr" || { rc=$?; step="eval sites"; }
  fi
  secs=$(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" \
    "$t0" "$(date +%s.%N)")
  printf '%s\t%s\t%s\t%s\t%s\n' "$name" "$scenario" "$secs" "$step" "$rc" >> "$manifest"
  if [ -n "$step" ]; then
    [ "$progress" = 0 ] || echo "FAILED (${secs} s)" >&2
    echo "eval-landing: $name: alight $step exited $rc; last lines of its stderr:" >&2
    tail -n 5 "$out/$name.stderr" | sed 's/^/  /' >&2
  else
    [ "$progress" = 0 ] || echo "done (${secs} s)" >&2
  fi
done
python3 - "$out" "$json" "$mode" "$generator" <<'PY'
import json, os, sys
out, as_json, mode, generator = sys.argv[1], sys.argv[2] == "1", sys.argv[3], sys.argv[4]

def tail(path, n=5):
    try:
        with open(path, errors="replace") as f:
            return [l.rstrip("\n") for l in f.readlines()[-n:]]
    except OSError:
        return []

rows = []
for line in open(os.path.join(out, "manifest.tsv")):
    name, scenario, secs, step, rc = line.rstrip("\n").split("\t")
    row = {"scenario": name, "world": scenario, "labels": mode, "seconds": float(secs),
           "failed": None}
    if not step:
        try:
            r = json.load(open(os.path.join(out, name + ".json")))
            ps = json.load(open(os.path.join(out, name + ".sites.json")))
            m = r.get("reports", {}).get("map_report", {})
            ev, unk = m.get("evaluated"), m.get("unknown")
            row.update({
                "frames": r["frames"], "accuracy": m.get("accuracy"),
                "precision_safe": m.get("precision_safe"), "recall_safe": m.get("recall_safe"),
                "evaluated_cells": ev, "unknown_cells": unk,
                "unknown_share": unk / ev if ev and unk is not None else None,
                "false_safe_in_chosen_patches": m.get("false_safe_in_chosen_patches"),
                "site": r.get("reports", {}).get("assess", {}).get("site"),
                "site_messages": ps["site_messages"],
                "chosen_patches": ps["patches"],
                "chosen_patches_unsafe": ps["patches_unsafe"],
                "chosen_patches_geometric_hazard": ps.get("patches_geometric_hazard"),
                "chosen_patches_semantic_only": ps.get("patches_semantic_only"),
                "unsafe_reasons": ps.get("unsafe_reasons")})
            if m.get("error"):
                row["map_report_error"] = m["error"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            step, rc = "read results", "1"
            row["failed_reason"] = f"{type(e).__name__}: {e}"
    if step:
        row["failed"] = {"step": step, "exit_status": int(rc),
                         "stderr_tail": tail(os.path.join(out, name + ".stderr"))}
    rows.append(row)

ok = [r for r in rows if not r["failed"]]
def figures(key):
    return [(r[key], r["scenario"]) for r in ok if r.get(key) is not None]
def mean(v):
    return sum(x for x, _ in v) / len(v) if v else None
acc, rec = figures("accuracy"), figures("recall_safe")
worst_acc, worst_rec = min(acc, default=(None, None)), min(rec, default=(None, None))
summary = {
    "worlds": len(rows), "failed": len(rows) - len(ok),
    "failed_worlds": [r["scenario"] for r in rows if r["failed"]],
    "labels": mode,
    "mean_accuracy": mean(acc), "worst_accuracy": worst_acc[0],
    "worst_accuracy_world": worst_acc[1],
    "mean_recall_safe": mean(rec), "worst_recall_safe": worst_rec[0],
    "worst_recall_safe_world": worst_rec[1],
    "chosen_patches": sum(r["chosen_patches"] for r in ok),
    "chosen_patches_unsafe": sum(r["chosen_patches_unsafe"] for r in ok),
    "chosen_patches_geometric_hazard": sum(r["chosen_patches_geometric_hazard"] or 0 for r in ok),
    "chosen_patches_semantic_only": sum(r["chosen_patches_semantic_only"] or 0 for r in ok),
    "worlds_without_site": sum(1 for r in ok if r["chosen_patches"] == 0),
    "worlds_without_site_names": [r["scenario"] for r in ok if r["chosen_patches"] == 0],
    "out_dir": out}
if as_json:
    print(json.dumps({"worlds": rows, "summary": summary}, indent=2))
    sys.exit(1 if summary["failed"] else 0)

def pct(v, width=8):
    return f"{100 * v:{width - 1}.2f}%" if v is not None else f"{'-':>{width}s}"
w = max([30] + [len(r["scenario"]) for r in rows])
print(f"{'world':{w}s} {'frames':>6s} {'accuracy':>8s} {'precision':>9s} {'recall':>8s}"
      f" {'unknown':>8s} {'false-safe':>10s} {'unsafe':>11s} {'geometric':>9s}")
for r in rows:
    if r["failed"]:
        f = r["failed"]
        last = f["stderr_tail"][-1] if f["stderr_tail"] else r.get("failed_reason", "")
        print(f"{r['scenario']:{w}s} FAILED: alight {f['step']} exited {f['exit_status']}: {last}")
        continue
    patches = f"{r['chosen_patches_unsafe']} of {r['chosen_patches']}"
    geo = r["chosen_patches_geometric_hazard"]
    print(f"{r['scenario']:{w}s} {r['frames']:6d} {pct(r['accuracy'])} "
          f"{pct(r['precision_safe'], 9)} {pct(r['recall_safe'])} {pct(r['unknown_share'])} "
          f"{r['false_safe_in_chosen_patches']:10d} {patches:>11s} "
          f"{geo if geo is not None else '-':>9}")
s = summary
if ok:
    print(f"mean accuracy {pct(s['mean_accuracy'], 1)} over {len(ok)} worlds ({mode} labels); "
          f"worst {pct(s['worst_accuracy'], 1)} ({s['worst_accuracy_world']})")
    if s["mean_recall_safe"] is not None:
        print(f"mean safe recall {pct(s['mean_recall_safe'], 1)}; worst "
              f"{pct(s['worst_recall_safe'], 1)} ({s['worst_recall_safe_world']})")
    print(f"unsafe chosen patches: {s['chosen_patches_unsafe']} of {s['chosen_patches']} "
          f"({s['chosen_patches_geometric_hazard']} geometric hazard, "
          f"{s['chosen_patches_semantic_only']} semantic only)")
    names = ", ".join(s["worlds_without_site_names"])
    print(f"worlds with no site chosen: {s['worlds_without_site']}"
          + (f" ({names})" if names else ""))
if s["failed"]:
    print(f"FAILED: {s['failed']} of {s['worlds']} worlds ({', '.join(s['failed_worlds'])}); "
          f"their stderr in {out}/<world>.stderr")
print("false-safe: cells the per-cell truth calls unsafe inside chosen patches (each site")
print("message counted); unsafe: distinct chosen patches that fail the slope or roughness")
print("limit, hold an obstacle or an unsafe class, judged as a whole on the true surface;")
print("geometric: those over the slope or roughness limit (the rest: flat, of an unsafe class)")
print(f"maps and sites.csv in {out}/<world>/, run summaries in {out}/<world>.json")
sys.exit(1 if s["failed"] else 0)
PY

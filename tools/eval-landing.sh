#!/usr/bin/env bash
# Runs graphs/landing.yaml on every shipped scenario and prints the map accuracy, the safe
# precision, the false-safe cells inside chosen patches (per-cell truth) and the chosen
# patches that fail the paper's limits as a whole on the true surface (`alight eval sites`),
# one line per scenario.
#   tools/eval-landing.sh [--ground-truth-labels] [--truth-plane-radius-cells N] [--json]
#                         [--set NODE.PARAM=VALUE]... [SCENARIO.yaml...]
# --set is passed to every `alight run` (e.g. --set segment.model_path=other.onnx).
# --truth-plane-radius-cells 0 scores against the stricter truth of one plane per 0.1 m cell
# (default 1: the plane under the drone's 0.3 m footprint; docs/simulator.md).
# Needs a built binary (BUILD_DIR, default build). Each run takes about half a minute. Each
# scenario's map and sites.csv (OUT_DIR/NAME/) and run summary (OUT_DIR/NAME.json) stay in
# OUT_DIR (default: a new temporary folder).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
mode=model json=0 scenarios=() truth_radius=1 sets=()
while [ $# -gt 0 ]; do
  arg=$1
  shift
  case "$arg" in
    --ground-truth-labels) mode=ground_truth ;;
    --truth-plane-radius-cells)
      [ $# -gt 0 ] || { echo "eval-landing: $arg needs a value" >&2; exit 2; }
      truth_radius=$1
      shift ;;
    --set)
      [ $# -gt 0 ] || { echo "eval-landing: $arg needs NODE.PARAM=VALUE" >&2; exit 2; }
      sets+=(--set "$1")
      shift ;;
    --json) json=1 ;;
    -h|--help) sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "eval-landing: unknown option '$arg' (see --help)" >&2; exit 2 ;;
    *) scenarios+=("$arg") ;;
  esac
done
[ ${#scenarios[@]} -gt 0 ] || scenarios=(graphs/scenarios/hall_*.yaml graphs/scenarios/outdoor_field.yaml)
out=${OUT_DIR:-$(mktemp -d)}
mkdir -p "$out"
i=0
for s in "${scenarios[@]}"; do
  i=$((i + 1))
  name=$(basename "$s" .yaml)
  [ "$json" = 1 ] || printf '[%d/%d] %s ... ' "$i" "${#scenarios[@]}" "$name" >&2
  "$BUILD_DIR/tools/alight" run graphs/landing.yaml --json --set "driver.scenario=$s" \
    --set "segment.mode=$mode" --set "driver.truth_plane_radius_cells=$truth_radius" \
    --set "map_report.out_dir=$out/$name" ${sets[@]+"${sets[@]}"} > "$out/$name.json"
  "$BUILD_DIR/tools/alight" eval sites "$s" "$out/$name/sites.csv" --json > "$out/$name.sites.json"
  [ "$json" = 1 ] || echo "done" >&2
done
python3 - "$out" "$json" "$mode" "${scenarios[@]}" <<'PY'
import json, os, sys
out, as_json, mode, scen = sys.argv[1], sys.argv[2] == "1", sys.argv[3], sys.argv[4:]
rows = []
for s in scen:
    name = os.path.basename(s)[:-5]
    r = json.load(open(os.path.join(out, name + ".json")))
    m = r.get("reports", {}).get("map_report", {})
    site = r.get("reports", {}).get("assess", {}).get("site")
    ps = json.load(open(os.path.join(out, name + ".sites.json")))
    rows.append({"scenario": name, "labels": mode, "frames": r["frames"],
                 "accuracy": m.get("accuracy"), "precision_safe": m.get("precision_safe"),
                 "false_safe_in_chosen_patches": m.get("false_safe_in_chosen_patches"),
                 "evaluated_cells": m.get("evaluated"), "site": site,
                 "chosen_patches": ps["patches"], "chosen_patches_unsafe": ps["patches_unsafe"]})
if as_json:
    print(json.dumps(rows, indent=2))
else:
    print(f"{'scenario':34s} {'frames':>6s} {'accuracy':>9s} {'precision':>9s} {'false-safe':>10s}"
          f" {'unsafe patches':>16s}")
    for r in rows:
        patches = f"{r['chosen_patches_unsafe']} of {r['chosen_patches']}"
        print(f"{r['scenario']:34s} {r['frames']:6d} {100*r['accuracy']:8.2f}% "
              f"{100*r['precision_safe']:8.2f}% {r['false_safe_in_chosen_patches']:10d} {patches:>16s}")
    acc = [r["accuracy"] for r in rows]
    print(f"mean accuracy {100*sum(acc)/len(acc):.2f}% over {len(rows)} scenarios "
          f"({mode} labels); worst {100*min(acc):.2f}%")
    print("false-safe: cells the per-cell truth calls unsafe inside chosen patches (each site")
    print("message counted); unsafe patches: distinct chosen patches that fail the slope or")
    print("roughness limit, or hold an obstacle, judged as a whole on the true surface")
    print(f"maps and sites.csv in {out}/<scenario>/, run summaries in {out}/<scenario>.json")
PY

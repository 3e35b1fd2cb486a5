#!/usr/bin/env bash
# Scores `alight assess` (planes -> grid -> assess on a world-frame cloud) on survey clouds of
# the shipped scenarios: `alight survey` samples each scenario's true surface, `alight assess`
# builds the map and picks a site, `alight eval map` scores the map against the simulator's
# ground truth and `alight eval sites` judges the chosen patch on the true surface.
#   tools/eval-survey.sh [--spacing-m M] [--noise-m M] [--mls-radius-m M] [--json]
#                        [SCENARIO.yaml...]
# Defaults: 0.02 m spacing (the simulator's own height-map resolution), no height noise, no
# smoothing (--mls-radius-m is passed to `alight assess`), the shipped scenarios
# (graphs/scenarios/hall_*.yaml and outdoor_field.yaml). Needs a built `alight` (BUILD_DIR,
# default build). Files go to OUT_DIR (default: a new temporary folder).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
spacing=0.02 noise=0 mls=0 json=0 scenarios=()
while [ $# -gt 0 ]; do
  arg=$1
  shift
  case "$arg" in
    --spacing-m|--noise-m|--mls-radius-m)
      [ $# -gt 0 ] || { echo "eval-survey: $arg needs a value" >&2; exit 2; }
      case "$arg" in
        --spacing-m) spacing=$1 ;;
        --noise-m) noise=$1 ;;
        --mls-radius-m) mls=$1 ;;
      esac
      shift ;;
    --json) json=1 ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "eval-survey: unknown option '$arg' (see --help)" >&2; exit 2 ;;
    *) scenarios+=("$arg") ;;
  esac
done
[ -x "$BUILD_DIR/tools/alight" ] || { echo "eval-survey: $BUILD_DIR/tools/alight not built" >&2; exit 2; }
[ ${#scenarios[@]} -gt 0 ] || scenarios=(graphs/scenarios/hall_*.yaml graphs/scenarios/outdoor_field.yaml)
out=${OUT_DIR:-$(mktemp -d)}
mkdir -p "$out"
alight="$BUILD_DIR/tools/alight"
i=0
for s in "${scenarios[@]}"; do
  i=$((i + 1))
  name=$(basename "$s" .yaml)
  [ "$json" = 1 ] || printf '[%d/%d] %s ... ' "$i" "${#scenarios[@]}" "$name" >&2
  "$alight" survey "$s" --out "$out/$name.pcd" --spacing-m "$spacing" --noise-m "$noise" \
    --truth "$out/$name.truth" --json > "$out/$name.survey.json"
  "$alight" assess --cloud "$out/$name.pcd" --save-map "$out/$name.map/map.yaml" \
    --out "$out/$name.png" --mls-radius-m "$mls" --json > "$out/$name.assess.json"
  "$alight" eval map --map "$out/$name.map/map.yaml" --truth "$out/$name.truth" --json \
    > "$out/$name.eval.json"
  # The chosen patch as a one-line sites.csv, for `alight eval sites`.
  python3 - "$out/$name.assess.json" "$out/$name.sites.csv" <<'PY'
import json, sys
site = json.load(open(sys.argv[1]))["site"]
with open(sys.argv[2], "w") as f:
    f.write("stamp_ns,x_m,y_m,z_m,cost,j_d_m,j_un_m,patch_min_x,patch_min_y,patch_max_x,"
            "patch_max_y,false_safe_cells\n")
    if site:
        p = site["patch_cells"]
        f.write(f"0,{site['x_m']},{site['y_m']},{site['z_m']},{site['cost']},{site['j_d_m']},"
                f"{site['j_un_m']},{p[0]},{p[1]},{p[2]},{p[3]},0\n")
PY
  "$alight" eval sites "$s" "$out/$name.sites.csv" --cells --json > "$out/$name.sites.json"
  [ "$json" = 1 ] || echo "done" >&2
done
python3 - "$out" "$json" "$spacing" "$noise" "$mls" "${scenarios[@]}" <<'PY'
import json, os, sys
out, as_json, spacing, noise, mls = sys.argv[1], sys.argv[2] == "1", sys.argv[3], sys.argv[4], sys.argv[5]
scen = sys.argv[6:]
rows = []
for s in scen:
    name = os.path.basename(s)[:-5]
    load = lambda k: json.load(open(os.path.join(out, f"{name}.{k}.json")))
    a, e, st = load("assess"), load("eval"), load("sites")
    rows.append({"scenario": name, "points": a["points"], "seconds": a["seconds"],
                 "accuracy": e["accuracy"], "precision_safe": e["precision_safe"],
                 "fp": e["fp"], "fn": e["fn"], "site": a["site"],
                 "site_unsafe_whole": st["patches_unsafe"],
                 "site_false_safe_cells": st["cells"]["unsafe_radius1"] if "cells" in st else 0})
if as_json:
    print(json.dumps({"spacing_m": float(spacing), "noise_m": float(noise),
                      "mls_radius_m": float(mls), "out": out,
                      "scenarios": rows}, indent=2))
else:
    print(f"survey spacing {spacing} m, height noise {noise} m, MLS radius {mls} m; files in {out}")
    print(f"{'scenario':30s} {'points':>8s} {'accuracy':>9s} {'precision':>9s} {'FP':>6s}"
          f" {'FN':>6s} {'site':>14s} {'site cells unsafe':>18s} {'s':>6s}")
    for r in rows:
        site = "none" if not r["site"] else f"({r['site']['x_m']:.2f}, {r['site']['y_m']:.2f})"
        print(f"{r['scenario']:30s} {r['points']:8d} {100*r['accuracy']:8.2f}% "
              f"{100*r['precision_safe']:8.2f}% {r['fp']:6d} {r['fn']:6d} {site:>14s}"
              f" {r['site_false_safe_cells']:18d} {r['seconds']:6.2f}")
PY

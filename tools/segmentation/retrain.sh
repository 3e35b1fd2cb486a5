#!/usr/bin/env bash
# Retrains the segmentation network from nothing in under an hour on a 2-core machine: renders
# the training and held-out scenes with `alight sim`, trains BiSeNetV2 in one run of the
# paper's schedule, exports it to ONNX and scores it with the C++ runner.
#   tools/segmentation/retrain.sh [--out DIR] [--minutes M] [--threads N]
#                                 [--train-seeds A-B] [--val-seeds A-B] [--json]
# Defaults: --out build-vision/retrain, --minutes 50, --threads 2, training seeds 1-300 (six
# frames per flight), held-out seeds 10001-10030 (four per flight, the model card's held-out
# set). Scenes already rendered under DIR are kept, so a rerun only trains. Writes
# DIR/ckpt.pt, DIR/model.onnx, DIR/train.log and DIR/eval.json; prints progress and ends with
# the held-out mIoU and the time each step took (--json: progress on stderr, the summary as
# JSON on stdout).
# The recipe: from scratch, SGD lr 0.05, momentum 0.9, weight decay 5e-4, poly 0.9 to 1e-4,
# OHEM 0.7, class weights freq^-0.25 (models/README.md, "One-run recipe").
# Needs a built `alight` (BUILD_DIR, default build) and Debian's python3-torch and
# python3-onnx (tools/setup.sh --train).
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD_DIR=${BUILD_DIR:-build}
out=build-vision/retrain minutes=50 threads=2 train_seeds=1-300 val_seeds=10001-10030 json=0
usage() { sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  opt=$1
  shift
  case "$opt" in
    -h|--help) usage; exit 0 ;;
    --json) json=1 ;;
    --out|--minutes|--threads|--train-seeds|--val-seeds)
      [ $# -gt 0 ] || { echo "retrain: $opt needs a value (see --help)" >&2; exit 2; }
      case "$opt" in
        --out) out=$1 ;;
        --minutes) minutes=$1 ;;
        --threads) threads=$1 ;;
        --train-seeds) train_seeds=$1 ;;
        --val-seeds) val_seeds=$1 ;;
      esac
      shift ;;
    *) echo "retrain: unknown argument '$opt' (see --help)" >&2; exit 2 ;;
  esac
done
seed_range() {  # "A-B" -> "A B", or an error naming the option
  if [[ "$2" =~ ^([0-9]+)-([0-9]+)$ ]] && [ "${BASH_REMATCH[1]}" -le "${BASH_REMATCH[2]}" ]; then
    echo "${BASH_REMATCH[1]} ${BASH_REMATCH[2]}"
  else
    echo "retrain: $1 '$2': expected FIRST-LAST seeds, e.g. 1-300" >&2
    return 2
  fi
}
read -r t0 t1 < <(seed_range --train-seeds "$train_seeds") || exit 2
read -r v0 v1 < <(seed_range --val-seeds "$val_seeds") || exit 2
[ -x "$BUILD_DIR/tools/alight" ] || { echo "retrain: $BUILD_DIR/tools/alight not built" >&2; exit 2; }
mkdir -p "$out/train" "$out/val"

# Renders seeds FIRST..LAST into DIR/<seed>, FRAMES frames per flight, EVERY frames apart.
render() {
  local dir=$1 first=$2 last=$3 every=$4 frames=$5 total=$(($3 - $2 + 1)) k=0 s
  for s in $(seq "$first" "$last"); do
    k=$((k + 1))
    if [ ! -f "$dir/$s/rgb/data.csv" ]; then
      rm -rf "$dir/$s"
      "$BUILD_DIR/tools/alight" sim "random:$s" --out "$dir/$s" --every "$every" \
        --frames "$frames" > "$dir/$s.log" 2>&1 ||
        { echo "retrain: rendering seed $s failed, see $dir/$s.log" >&2; exit 1; }
    fi
    printf '\rretrain: render %s [%d/%d] seed %d ' "$(basename "$dir")" "$k" "$total" "$s" >&2
  done
  echo >&2
}

start=$(date +%s)
render "$out/train" "$t0" "$t1" 170 6
render "$out/val" "$v0" "$v1" 250 4
rendered=$(date +%s)

/usr/bin/python3 tools/segmentation/train.py --train "$out"/train/*/ --val "$out"/val/*/ \
  --out "$out/ckpt.pt" --minutes "$minutes" --threads "$threads" --lr 0.05 \
  --class-weight-power 0.25 --ohem 0.7 --save-every 1000 2>&1 | tee "$out/train.log" >&2
trained=$(date +%s)

/usr/bin/python3 tools/segmentation/export_onnx.py "$out/ckpt.pt" "$out/model.onnx" >&2
val_sets=()
for d in "$out"/val/*/; do val_sets+=(--dataset "$d"); done
"$BUILD_DIR/tools/alight" eval segmentation --model "$out/model.onnx" "${val_sets[@]}" \
  --json > "$out/eval.json"
done_at=$(date +%s)

python3 - "$out" "$json" "$start" "$rendered" "$trained" "$done_at" <<'PY'
import json, sys
out, as_json = sys.argv[1], sys.argv[2] == "1"
start, rendered, trained, done = map(int, sys.argv[3:])
e = json.load(open(f"{out}/eval.json"))
if as_json:
    print(json.dumps({"model": f"{out}/model.onnx", "val_miou": e["miou"],
                      "val_pixel_accuracy": e["pixel_accuracy"], "val_frames": e["frames"],
                      "render_min": (rendered - start) / 60, "train_min": (trained - rendered) / 60,
                      "export_score_min": (done - trained) / 60, "total_min": (done - start) / 60,
                      "classes": e.get("classes")}, indent=2))
    sys.exit(0)
print("\n=== retrain summary ===")
print(f"held-out mIoU {100 * e['miou']:.2f} % (C++ runner, {e['frames']} frames), "
      f"pixel accuracy {100 * e['pixel_accuracy']:.2f} %")
print(f"render {(rendered - start) / 60:.1f} min, train {(trained - rendered) / 60:.1f} min, "
      f"export + score {(done - trained) / 60:.1f} min, total {(done - start) / 60:.1f} min")
print(f"model: {out}/model.onnx (to use it: --set segment.model_path={out}/model.onnx)")
PY

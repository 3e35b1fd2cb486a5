#!/usr/bin/env bash
# `alight cameras` on this machine (CI has no camera) and on an empty device folder: exit 0,
# one line each for V4L2 and libcamera, "no video devices" when there are none, and JSON with
# both lists. A camera on the machine is listed, not failed on.
#   test_cameras.sh PATH/TO/alight
set -uo pipefail
alight=${1:?usage: test_cameras.sh PATH/TO/alight}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
fail() {
  echo "FAIL: $*" >&2
  fails=$((fails + 1))
}

out=$("$alight" cameras 2>"$tmp/err") || fail "alight cameras exited $?: $(cat "$tmp/err")"
echo "$out"
grep -q '^V4L2: ' <<<"$out" || fail "no V4L2 line"
grep -q '^libcamera ' <<<"$out" || fail "no libcamera line"
[ -s "$tmp/err" ] && fail "stderr not empty: $(cat "$tmp/err")"

none=$("$alight" cameras --dev-dir "$tmp") || fail "alight cameras --dev-dir exited $?"
grep -q "^V4L2: no video devices ($tmp/video\* absent)" <<<"$none" || fail "no 'none' line: $none"

json=$("$alight" cameras --json --dev-dir "$tmp") || fail "alight cameras --json exited $?"
echo "$json"
grep -q '^{"v4l2": \[\], "libcamera": {"version": "[0-9.]*", "error": null, "cameras": \[' \
  <<<"$json" || fail "unexpected JSON: $json"

"$alight" cameras --bogus 2>/dev/null
[ $? -eq 2 ] || fail "a bad option is not exit 2"
"$alight" cameras --help | grep -q 'usage: alight cameras' || fail "--help"

[ "$fails" -eq 0 ] && echo "test_cameras: ok"
exit "$fails"

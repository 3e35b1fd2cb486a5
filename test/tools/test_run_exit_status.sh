#!/usr/bin/env bash
# `alight run` exit status: 0 for a clean run, 3 when a stage's process() returned an error
# (with the node and its first error on stderr), 1 when the graph does not build. Uses the
# engine's testing stages (busy fail_every) in deterministic mode: well under a second.
#   test_run_exit_status.sh PATH/TO/alight
set -uo pipefail
alight=${1:?usage: test_run_exit_status.sh PATH/TO/alight}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
fail() {
  echo "FAIL: $*" >&2
  fails=$((fails + 1))
}

# FAIL_EVERY 0 never fails; 5 fails every fifth call.
graph() {
  cat <<YAML
name: exit_status_$1
nodes:
  - {name: source, stage: counter_source, params: {count: 20}}
  - {name: work, stage: busy, params: {fail_every: $1}}
  - {name: check, stage: seq_check}
edges:
  - {from: source.out, to: work.in}
  - {from: work.out, to: check.in}
YAML
}
graph 0 > "$tmp/good.yaml"
graph 5 > "$tmp/bad.yaml"
printf 'nodes:\n  - {name: a, stage: no_such_stage}\n' > "$tmp/broken.yaml"

# run NAME ARGS...: runs alight, leaves its exit status in $rc and stderr in $tmp/NAME.err.
run() {
  local name=$1
  shift
  rc=0
  "$alight" "$@" > "$tmp/$name.out" 2> "$tmp/$name.err" || rc=$?
}

run good run "$tmp/good.yaml" --deterministic
[ "$rc" = 0 ] || fail "good graph exited $rc (want 0): $(cat "$tmp/good.err")"

run bad run "$tmp/bad.yaml" --deterministic
[ "$rc" = 3 ] || fail "failing graph exited $rc (want 3)"
grep -q "node 'work'.*injected failure" "$tmp/bad.err" ||
  fail "failing graph: stderr does not name the node and its first error: $(cat "$tmp/bad.err")"
[ "$(wc -l < "$tmp/bad.err")" = 1 ] || fail "failing graph: want one stderr line: $(cat "$tmp/bad.err")"
grep -q "work" "$tmp/bad.out" || fail "failing graph: the summary was not printed"

# The JSON summary still comes out (and parses) when the run failed.
run bad_json run "$tmp/bad.yaml" --deterministic --json --summary-out "$tmp/summary.json"
[ "$rc" = 3 ] || fail "failing graph with --json exited $rc (want 3)"
python3 -c 'import json, sys; s = json.load(open(sys.argv[1]))
assert any(n["failures"] > 0 for n in s["stages"]), s' "$tmp/summary.json" ||
  fail "failing graph: --summary-out does not record the failures"

run broken run "$tmp/broken.yaml"
[ "$rc" = 1 ] || fail "unbuildable graph exited $rc (want 1)"

run help run --help
[ "$rc" = 0 ] || fail "--help exited $rc"
grep -q "Exit status" "$tmp/help.out" "$tmp/help.err" || fail "--help does not document the exit status"

[ "$fails" = 0 ] && echo "test_run_exit_status: ok"
exit $((fails > 0))

#!/usr/bin/env bash
# Fails, naming file:line, when
#   - README.md, docs/ or models/ speak of how the project was made (rounds or passes of work,
#     sessions, tickets, issue or PR numbers, "since fixed", "no longer", "previously"): the
#     docs describe the product as it is; its history belongs in commit messages;
#   - a CMake option(...) is read by no build file (a dead option);
#   - docs/guide.md's example stage is not test/engine/test_guide_stage.cpp's code.
# Called by tools/check-format.sh, so `tools/dev test` (CI) runs it.
set -euo pipefail
cd "$(dirname "$0")/.."

fail=0
files() { git ls-files --cached --others --exclude-standard -- "$@"; }

# --- Docs that speak of their own making -----------------------------------------------------
# Each pattern is a Perl regex matched case-insensitively, with the reason printed on a hit.
# They are chosen to leave product words alone: "round trip", "round" pits, "a lower pass" of
# the drone, a "second pass" of an algorithm, "commit 85ac1e2" as a figure's provenance.
patterns=(
  '\b(?:round|pass|session|sprint)\s+#?[0-9]+\b|a numbered round or pass of work'
  '\b(?:first|second|third|fourth|fifth|sixth|seventh|eighth|ninth|tenth|eleventh|twelfth|last|previous|earlier|later|next|this|final)\s+round\b(?!\s+trip)|a round of work'
  '\b(?:fourth|fifth|sixth|seventh|eighth|ninth|tenth|eleventh|twelfth|previous|earlier|this|final)\s+pass\b|a pass of work'
  '^#+\s.*\b(?:first|second|third|fourth|fifth|sixth|seventh|eighth|ninth|tenth|final)\s+(?:pass|round)\b|a heading that names a pass or round of work'
  '\brounds?\s+of\s+work\b|rounds of work'
  '\b(?:work|coding|review|dev|this|previous|earlier|last|next|a later)\s+sessions?\b|a working session'
  '\btickets?\b|a ticket'
  '\b(?:issue|ticket|bug|pr|pull request)\s*#\s*[0-9]+|an issue or PR number'
  '\bthis\s+(?:pr|pull request|patch|change ?set)\b|this PR'
  '\bsince fixed\b|\bwas fixed\b|\bhas been fixed\b|what was fixed'
  '\bno longer\b|"no longer": what changed'
  '\bpreviously\b|"previously": what changed'
)
doc_files=$(files README.md 'docs/*.md' 'docs/**/*.md' 'models/*.md' 'models/**/*.md' | sort -u)
for entry in "${patterns[@]}"; do
  re=${entry%|*}
  why=${entry##*|}
  # shellcheck disable=SC2086
  hits=$(grep -nHiP -- "$re" $doc_files 2>/dev/null || true)
  if [ -n "$hits" ]; then
    fail=1
    while IFS= read -r h; do
      loc=$(echo "$h" | cut -d: -f1,2)
      text=$(echo "$h" | cut -d: -f3- | sed 's/^[[:space:]]*//' | cut -c1-110)
      echo "$loc: docs speak of how the project was made ($why): $text"
    done <<<"$hits"
  fi
done

# --- docs/guide.md's example stage is test/engine/test_guide_stage.cpp's, line for line ------
guide=docs/guide.md example=test/engine/test_guide_stage.cpp
if [ -f "$guide" ] && [ -f "$example" ]; then
  snippet=$(awk '/^```cpp$/ {on = 1; next} on && /^```$/ {exit} on' "$guide")
  first=$(echo "$snippet" | head -n 1)
  start=$(grep -nxF -- "$first" "$example" | head -n 1 | cut -d: -f1)
  if [ -z "$snippet" ] || [ -z "$start" ] ||
    ! diff <(echo "$snippet") <(tail -n "+$start" "$example" | head -n "$(echo "$snippet" | wc -l)") \
      >/dev/null; then
    fail=1
    line=$(grep -n '^```cpp$' "$guide" | head -n 1 | cut -d: -f1)
    echo "$guide:${line:-1}: the example stage differs from $example (copy it over)"
  fi
fi

# --- CMake options that no build file reads --------------------------------------------------
build_files=$(files 'CMakeLists.txt' '*/CMakeLists.txt' '*.cmake' | sort -u)
# shellcheck disable=SC2086
while IFS=: read -r file line rest; do
  name=$(echo "$rest" | sed -E 's/.*option\(\s*([A-Za-z0-9_]+).*/\1/')
  # Every mention of the name in any build file, other than the option() line itself.
  # shellcheck disable=SC2086
  uses=$(grep -nHw -- "$name" $build_files | grep -v "^$file:$line:" |
    sed -E 's/^[^:]+:[0-9]+://' | grep -cvE '^\s*#' || true)
  if [ "$uses" -eq 0 ]; then
    fail=1
    echo "$file:$line: CMake option $name is read by no build file"
  fi
done < <(grep -nHE '^\s*(cmake_dependent_)?option\(' $build_files || true)

if [ "$fail" -ne 0 ]; then
  echo "check-docs: fix the lines above (the docs state the product as it is)" >&2
  exit 1
fi
echo "check-docs: $(echo "$doc_files" | wc -l) docs and $(echo "$build_files" | wc -l) build files clean"

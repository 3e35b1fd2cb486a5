#!/usr/bin/env bash
# The alight commands that README.md, docs/ and models/ quote (in code spans and code blocks)
# exist, and every --flag they give is in that command's --help. Fails naming file:line.
#   test_docs_commands.sh PATH/TO/alight [DOC...]
set -uo pipefail
alight=$(readlink -f "${1:?usage: test_docs_commands.sh PATH/TO/alight [DOC...]}")
shift
docs=()
for d in "$@"; do docs+=("$(readlink -f "$d")"); done
cd "$(dirname "$0")/../.."
[ ${#docs[@]} -gt 0 ] || docs=(README.md docs/*.md models/README.md)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# One line per quoted invocation: FILE:LINE: alight WORDS... (up to a pipe, ;, & or #).
for f in "${docs[@]}"; do
  awk -v F="$f" '
    /^```/ { blk = !blk; next }
    {
      line = $0; n = 0
      if (blk) { segs[++n] = line }
      else while (match(line, /`[^`]*`/)) {
        segs[++n] = substr(line, RSTART + 1, RLENGTH - 2); line = substr(line, RSTART + RLENGTH)
      }
      for (i = 1; i <= n; i++)
        if (match(segs[i], /(^|[ \/(])alight [a-z][a-z]+[^|;&#]*/))
          print F ":" NR ": " substr(segs[i], RSTART, RLENGTH)
    }' "$f"
done > "$tmp/uses"

fails=0
checked=0
while IFS= read -r use; do
  loc=${use%%: *}
  cmd=${use#*: }
  cmd=${cmd#*alight }
  read -r w1 w2 _ <<<"$cmd"
  # A command with subcommands (trace summarize, dataset check, eval map) has its own help.
  # Each help text is asked for once (help.KEY: the text; help.KEY.bad: not a command).
  key="$w1"
  if [[ "$w2" =~ ^[a-z]+$ ]]; then
    h="$tmp/help.$w1.$w2"
    [ -e "$h" ] || [ -e "$h.bad" ] || "$alight" "$w1" "$w2" --help > "$h" 2>&1 || mv "$h" "$h.bad"
    [ -e "$h" ] && key="$w1 $w2"
  fi
  h="$tmp/help.${key// /.}"
  [ -e "$h" ] || [ -e "$h.bad" ] || "$alight" $key --help > "$h" 2>&1 || mv "$h" "$h.bad"
  if [ ! -e "$h" ]; then
    echo "$loc: 'alight $w1' is not a command of $alight" >&2
    fails=$((fails + 1))
    continue
  fi
  for flag in $(grep -oE -- '--[a-z][a-z0-9-]*' <<<"$cmd"); do
    checked=$((checked + 1))
    if ! grep -qE -- "(^|[[:space:]])$flag([[:space:]=]|$)" "$h"; then
      echo "$loc: 'alight $key' has no option $flag (see alight $key --help)" >&2
      fails=$((fails + 1))
    fi
  done
done < "$tmp/uses"

if [ "$fails" -ne 0 ]; then
  echo "test_docs_commands: $fails problems" >&2
  exit 1
fi
echo "test_docs_commands: $(wc -l < "$tmp/uses") invocations, $checked options, all in the CLI's help"

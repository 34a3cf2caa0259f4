#!/usr/bin/env bash
# A benchmark's smoke test (benchmarks/CMakeLists.txt, ctest label bench-smoke): runs COMMAND, shows
# what it printed, and passes only when it exited 0 and printed its figures.
#   benchmarks/smoke.sh [--benchmarks] [--expect ERE]... -- COMMAND [ARG...]
# --expect ERE  a line of COMMAND's output (stdout and stderr) must match the extended regex ERE.
# --benchmarks  COMMAND is a Google Benchmark program: every benchmark it lists with the same
#               arguments (--benchmark_list_tests=true) must have printed a result line (name,
#               time, CPU time, iterations), and none may have reported an error.
set -euo pipefail
expects=()
benchmarks=0
while [ $# -gt 0 ]; do
  case $1 in
    --expect) [ $# -ge 2 ] || { echo "smoke: --expect wants a regex" >&2; exit 2; }; expects+=("$2"); shift 2 ;;
    --benchmarks) benchmarks=1; shift ;;
    --) shift; break ;;
    *) echo "smoke: unknown option $1 (usage: smoke.sh [--benchmarks] [--expect ERE]... -- COMMAND [ARG...])" >&2; exit 2 ;;
  esac
done
[ $# -gt 0 ] || { echo "smoke: no command" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

start=$(date +%s.%N)
rc=0
"$@" >"$tmp/out" 2>&1 || rc=$?
end=$(date +%s.%N)
cat "$tmp/out"

fail=()
[ "$rc" -eq 0 ] || fail+=("$1 exited $rc")
for e in ${expects[@]+"${expects[@]}"}; do
  grep -Eq -- "$e" "$tmp/out" || fail+=("no line matches: $e")
done
if [ "$benchmarks" = 1 ]; then
  if "$@" --benchmark_list_tests=true >"$tmp/list" 2>"$tmp/list.err"; then
    [ -s "$tmp/list" ] || fail+=("$1 lists no benchmarks")
    while read -r name; do
      [ -n "$name" ] || continue
      awk -v n="$name" 'index($0, n " ") == 1 && $0 ~ /^[^ ]+ +[0-9.]+ (ns|us|ms|s) +[0-9.]+ (ns|us|ms|s) +[0-9]+/ { found = 1 }
                        END { exit !found }' "$tmp/out" || fail+=("no result line for $name")
    done <"$tmp/list"
  else
    fail+=("$1 --benchmark_list_tests=true failed: $(cat "$tmp/list.err")")
  fi
  ! grep -q "ERROR OCCURRED" "$tmp/out" || fail+=("a benchmark reported an error (ERROR OCCURRED above)")
fi

if [ ${#fail[@]} -gt 0 ]; then
  printf 'smoke: FAIL: %s\n' "${fail[@]}" >&2
  exit 1
fi
awk -v a="$start" -v b="$end" -v n="${#expects[@]}" -v k="$benchmarks" 'BEGIN {
  printf "smoke: ok in %.1f s (exit 0, %d expected line%s%s)\n", b - a, n, n == 1 ? "" : "s", k ? ", every listed benchmark" : "" }'

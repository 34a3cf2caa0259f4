#!/usr/bin/env bash
# Wake-up lateness of papilio's control loop at 1 kHz next to cyclictest's, in one run on this
# machine, and their ratio.
#   Usage: benchmarks/latency_vs_cyclictest.sh [seconds] [papilio binary] [config]
# seconds: whole seconds for each of the two runs (default 10); papilio: default build/bin/papilio;
# config: default benchmarks/latency-1khz.toml, config/sim.toml's sculpture at 1 kHz on a simulated
# board that takes 1000 frames/s (config/sim.toml's takes 333, and papilio refuses a faster loop).
# Needs rt-tests (cyclictest; scripts/install-deps.sh installs it); run as root for SCHED_FIFO and
# mlockall, like the service does. When either program fails, or prints no figures, its own
# messages are shown and the script exits non-zero.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
secs=${1:-10}
bin=${2:-build/bin/papilio}
config=${3:-$here/latency-1khz.toml}

die() { echo "latency_vs_cyclictest: error: $*" >&2; exit 1; }
# show FILE WHO: WHO's stderr, indented, when there is any.
show() { if [ -s "$1" ]; then echo "$2 said:" >&2; sed 's/^/  /' "$1" >&2; fi; }

[[ $secs =~ ^[1-9][0-9]*$ ]] || die "seconds must be a whole number of at least 1, not '$secs'"
command -v cyclictest >/dev/null ||
  die "cyclictest is missing. Fix: apt-get install rt-tests (scripts/install-deps.sh installs it)"
[ -x "$bin" ] || die "no papilio binary at $bin. Fix: build it (cmake --build --preset release --target papilio) or pass its path"
[ -f "$config" ] || die "no config at $config"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# cyclictest: histogram in µs buckets, turned into percentiles here.
rc=0
cyclictest -m -t1 -p80 -i1000 -D "${secs}s" -q -h 20000 >"$tmp/cyclictest.out" 2>"$tmp/cyclictest.err" || rc=$?
show "$tmp/cyclictest.err" cyclictest
[ "$rc" -eq 0 ] || die "cyclictest -m -t1 -p80 -i1000 failed (exit $rc). It needs root (or CAP_SYS_NICE and an unlimited memlock limit) for -p80 and -m"
read -r samples c50 c99 c999 cmax < <(awk '
  /^[0-9]/ { n[$1+0] = $2+0; total += $2 }
  /Max Latencies/ { max = $4+0 }
  END {
    split("0.5 0.99 0.999", q, " "); seen = 0; k = 1
    for (us = 0; us < 20000 && k <= 3 && total > 0; us++) { seen += n[us]; while (k <= 3 && seen >= q[k] * total) { p[k++] = us } }
    printf "%d %d %d %d %d\n", total, p[1], p[2], p[3], max
  }' "$tmp/cyclictest.out")
[ "$samples" -gt 0 ] || { cat "$tmp/cyclictest.out" >&2; die "cyclictest printed no histogram (above: what it printed)"; }

rc=0
"$bin" run --config "$config" --latency-test --duration "$secs" >"$tmp/papilio.out" 2>"$tmp/papilio.err" || rc=$?
# Its warnings matter even when it runs: no SCHED_FIFO or no mlockall and the figures mean little.
show "$tmp/papilio.err" "papilio run"
[ "$rc" -eq 0 ] || { cat "$tmp/papilio.out" >&2; die "$bin run --config $config --latency-test failed (exit $rc)"; }
# latency test: N wake-ups at HZ Hz over S s; lateness p50 A µs, p99 B µs, p99.9 C µs, max D µs; E overruns
read -r hz p50 p99 p999 pmax overruns < <(sed -nE 's/^latency test: [0-9]+ wake-ups at ([0-9.]+) Hz over [0-9.]+ s; lateness p50 ([0-9.]+) µs, p99 ([0-9.]+) µs, p99\.9 ([0-9.]+) µs, max ([0-9.]+) µs; (-?[0-9]+) overruns$/\1 \2 \3 \4 \5 \6/p' "$tmp/papilio.out") || true
[ -n "${pmax:-}" ] || { cat "$tmp/papilio.out" >&2; die "papilio printed no 'latency test:' line (above: what it printed)"; }
[ "$hz" = 1000 ] || die "$config runs the loop at $hz Hz; cyclictest's -i1000 compares with 1000 Hz only"

printf 'wake-up lateness at 1 kHz over %s s (µs)   p50      p99    p99.9      max\n' "$secs"
printf '  cyclictest -m -t1 -p80 -i1000        %7s  %7s  %7s  %7s\n' "$c50" "$c99" "$c999" "$cmax"
printf '  papilio run --latency-test           %7s  %7s  %7s  %7s   (%s overruns)\n' "$p50" "$p99" "$p999" "$pmax" "$overruns"
awk -v a="$p99" -v b="$c99" -v c="$pmax" -v d="$cmax" 'BEGIN {
  printf "  ratio papilio / cyclictest           p99 %.2f, max %.2f\n", (b > 0 ? a / b : 0), (d > 0 ? c / d : 0) }'

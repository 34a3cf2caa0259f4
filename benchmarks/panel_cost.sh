#!/usr/bin/env bash
# The live panel's cost (docs/panel.md, "The cost"): papilio run with the simulated sculpture in
# real time, S seconds each, four ways in one go: without [panel]; with it and no client; with one
# client; with five, each client subscribed to every object at 20 Hz and reading all it is sent.
# For each: papilio's CPU over the run (utime + stime from /proc, % of one core), its RSS at the
# end and at its peak (VmRSS, VmHWM), and the tick's wake-up lateness p99 and max from the summary.
# The clients are separate processes: their own CPU is not papilio's and is not counted.
#   benchmarks/panel_cost.sh [PAPILIO] [SECONDS]
set -euo pipefail
papilio=$(realpath "${1:-build/bin/papilio}")
seconds=${2:-20}
src=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python=/usr/bin/python3
hz=$(getconf CLK_TCK)

# stall_s 5: on a machine shared with other work a late wake-up must not end a run early; the
# lateness is measured either way.
sed -e "s#calibration_file = \"sim.calibration.toml\"#calibration_file = \"$src/config/sim.calibration.toml\"#" \
  -e 's#^\[safety\]$#[safety]\nstall_s = 5.0#' "$src/config/sim.toml" > "$tmp/plain.toml"
{ cat "$tmp/plain.toml"; printf '\n[panel]\nlisten = "127.0.0.1:0"\n'; } > "$tmp/panel.toml"

# A client: subscribes to everything at 20 Hz and reads until the server goes.
cat > "$tmp/client.py" <<'PY'
import base64, json, os, socket, struct, sys
host, port = sys.argv[1], int(sys.argv[2])
s = socket.create_connection((host, port))
s.sendall(("GET /rpc HTTP/1.1\r\nHost: %s:%d\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
           "Sec-WebSocket-Key: %s\r\nSec-WebSocket-Version: 13\r\n\r\n" %
           (host, port, base64.b64encode(os.urandom(16)).decode())).encode())
req = json.dumps({"jsonrpc": "2.0", "method": "subscribe", "id": 1,
                  "params": {"objects": ["angles", "joints", "position", "limiter", "status"], "rate_hz": 20}}).encode()
mask = os.urandom(4)
s.sendall(bytes([0x81, 0x80 | 126]) + struct.pack(">H", len(req)) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(req)))
n = 0
while True:
    d = s.recv(65536)
    if not d:
        break
    n += len(d)
print(n)
PY

# One run: $1 its name, $2 its config, $3 clients. Prints a row.
measure() {
  local name=$1 cfg=$2 clients=$3 log=$tmp/$1.log
  "$papilio" run --config "$cfg" --duration "$seconds" -q > "$log" 2>&1 &
  local pid=$!
  local url=""
  for _ in $(seq 1 100); do
    url=$(grep -o 'http://[0-9.]*:[0-9]*/' "$log" || true)
    [ -n "$url" ] || [ "$cfg" = "$tmp/plain.toml" ] && grep -q "papilio run:" "$log" && break
    sleep 0.05
  done
  local pids=()
  if [ "$clients" -gt 0 ]; then
    local hostport=${url#http://}
    hostport=${hostport%/}
    for _ in $(seq 1 "$clients"); do
      "$python" "$tmp/client.py" "${hostport%:*}" "${hostport#*:}" > "$tmp/$name.client.$RANDOM" &
      pids+=($!)
    done
  fi
  # Skip the start (homing, the clients' handshakes): measure from 2 s in to 1 s before the end.
  sleep 2
  local t0 c0 t1 c1 rss hwm
  read -r c0 < <(awk '{print $14 + $15}' "/proc/$pid/stat")
  t0=$(date +%s.%N)
  sleep $((seconds - 3))
  read -r c1 < <(awk '{print $14 + $15}' "/proc/$pid/stat")
  t1=$(date +%s.%N)
  rss=$(awk '/VmRSS/ {print $2}' "/proc/$pid/status")
  hwm=$(awk '/VmHWM/ {print $2}' "/proc/$pid/status")
  wait "$pid" || true
  for p in "${pids[@]}"; do wait "$p" || true; done
  local late
  late=$(sed -n 's/.*wake-up lateness p50 [0-9.]* p99 \([0-9.]*\) max \([0-9.]*\) µs.*/\1 \2/p' "$log")
  awk -v n="$name" -v c0="$c0" -v c1="$c1" -v t0="$t0" -v t1="$t1" -v hz="$hz" -v rss="$rss" -v hwm="$hwm" \
      -v late="$late" 'BEGIN { split(late, l, " ");
        printf "%-16s %7.2f %% %8.1f MB %8.1f MB %10s %10s\n", n, 100 * (c1 - c0) / hz / (t1 - t0), rss / 1024, hwm / 1024, l[1], l[2] }'
}

echo "papilio run, simulated sculpture, real time, ${seconds} s each (CPU from 2 s in to 1 s before the end)"
printf '%-16s %9s %11s %11s %10s %10s\n' run "CPU" "RSS" "peak RSS" "late p99" "late max"
printf '%-16s %9s %11s %11s %10s %10s\n' "" "(1 core)" "" "" "(µs)" "(µs)"
measure "no panel" "$tmp/plain.toml" 0
measure "panel, 0 clients" "$tmp/panel.toml" 0
measure "panel, 1 client" "$tmp/panel.toml" 1
measure "panel, 5 clients" "$tmp/panel.toml" 5

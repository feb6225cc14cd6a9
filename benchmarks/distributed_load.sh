#!/usr/bin/env bash
# Load / soak of a rig over several PCs, on this host's loopback only: NODES `kinmocap node` processes with
# DEVICES_PER_NODE simulated devices each (one simulated rig, two people, 30 fps, kinmocap's stand-in SDKs), one
# `kinmocap serve` fusing them for SECONDS. Bounded in count (at most 9 devices: one sync chain) and in time.
# Prints the server's summary, its CPU share and its memory over the run (resident set, sampled every second:
# first quarter against the end, for "memory flat"), and the sets that did not have every device.
# SECURE=1: the same with DDS Security (keys by `kinmocap rig-keys`; every node and the server --keys).
#   benchmarks/distributed_load.sh build-release/apps/kinmocap/kinmocap [NODES] [DEVICES_PER_NODE] [SECONDS]
set -euo pipefail
kinmocap="$1"
nodes="${2:-4}"
per_node="${3:-2}"
seconds="${4:-60}"
devices=$((nodes * per_node))
if [ "$devices" -lt 1 ] || [ "$devices" -gt 9 ] || [ "$seconds" -gt 900 ]; then
  echo "distributed_load: 1..9 devices (one sync chain) and at most 900 s" >&2
  exit 2
fi
work="$(mktemp -d)"
pids=()
trap 'for p in "${pids[@]}"; do kill -9 "$p" 2> /dev/null || true; done; rm -rf "$work"' EXIT
rig="load$$"
"$kinmocap" --quiet simulate --preset calibration_walk --devices "$devices" --out "$work/walk" > /dev/null
"$kinmocap" --quiet calibrate "$work/walk" --out "$work/rig.json" > /dev/null
length=$((seconds + 30))
node_keys=() server_keys=()
if [ "${SECURE:-0}" = "1" ]; then
  names=""
  for ((n = 0; n < nodes; n++)); do names+="${names:+,}n$n"; done
  "$kinmocap" --quiet rig-keys --rig "$rig" --out "$work/keys" --nodes "$names" > /dev/null
  node_keys=(--keys "$work/keys") server_keys=(--keys "$work/keys")
  echo "DDS Security on (keys for $names and server)"
fi
for ((n = 0; n < nodes; n++)); do
  list=""
  for ((k = 0; k < per_node; k++)); do list+="${list:+,}$((n * per_node + k))"; done
  "$kinmocap" --quiet node --rig "$rig" --name "n$n" --simulated-rig two_people --devices "$devices" \
    --node-devices "$list" --standin-chain "$work/chain" --duration "$length" "${node_keys[@]}" > "$work/n$n.out" 2>&1 &
  pids+=($!)
done
"$kinmocap" --quiet serve --rig "$rig" --calib "$work/rig.json" --out "$work/load.kmsession" --duration "$seconds" \
  --wait 120 "${server_keys[@]}" > "$work/serve.out" 2>&1 &
server=$!
pids+=("$server")
ticks=$(getconf CLK_TCK)
start_cpu="" samples=()
while kill -0 "$server" 2> /dev/null; do
  if grep -q "serving" "$work/serve.out" 2> /dev/null; then
    read -r -a stat < "/proc/$server/stat" || break
    cpu=$((stat[13] + stat[14]))
    [ -z "$start_cpu" ] && start_cpu=$cpu && start_s=$(date +%s.%N)
    end_cpu=$cpu
    end_s=$(date +%s.%N)
    # The server may end between the two reads: stop sampling then (set -e would end the script).
    rss=$(awk '/VmRSS/ {print $2}' "/proc/$server/status" 2> /dev/null) || break
    samples+=("$rss")
  fi
  sleep 1
done
wait "$server" || { echo "serve failed"; cat "$work/serve.out"; exit 1; }
for pid in "${pids[@]}"; do kill -INT "$pid" 2> /dev/null || true; done
wait 2> /dev/null || true
pids=()
sed -n '/serve ended/,$p' "$work/serve.out"
# Where the sets without every device are: the first 2 s (the chain starting) or later; and which device missed.
python3 - "$work/load.kmsession" << 'PY'
import sqlite3, sys
db = sqlite3.connect("file:" + sys.argv[1] + "?mode=ro&immutable=1", uri=True)
devices = db.execute("SELECT COUNT(*) FROM devices").fetchone()[0]
sets = db.execute("SELECT timestamp_us, sequence FROM sets ORDER BY set_index").fetchall()
t0 = sets[0][0]
early = late = 0
for t, blob in sets:
    present = sum(1 for d in range(devices) if int.from_bytes(blob[8 * d:8 * d + 8], "little", signed=True) >= 0)
    if present < devices:
        if t - t0 < 2_000_000: early += 1
        else: late += 1
print("sets without every device: %d in the first 2 s, %d after" % (early, late))
PY
n=${#samples[@]}
if [ "$n" -ge 8 ]; then
  quarter=$(printf '%s\n' "${samples[@]:1:$((n / 4))}" | sort -n | tail -1)
  last=$(printf '%s\n' "${samples[@]:$((n - n / 4))}" | sort -n | tail -1)
  cpu_pct=$(awk -v c=$((end_cpu - start_cpu)) -v t="$ticks" -v a="$start_s" -v b="$end_s" \
    'BEGIN { printf "%.1f", 100 * c / t / (b - a) }')
  echo "server: ${devices} devices on ${nodes} nodes for ${seconds} s: CPU ${cpu_pct} % of one core;" \
    "resident ${quarter} kB (max, first quarter) -> ${last} kB (max, last quarter):" \
    "$(awk -v a="$quarter" -v b="$last" 'BEGIN { printf "%+.1f %%", 100 * (b - a) / a }')"
fi

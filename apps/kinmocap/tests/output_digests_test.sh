#!/usr/bin/env bash
# Usage: output_digests_test.sh KINMOCAP_BINARY DIGESTS_FILE [--update]
# The outputs of the demo, the small accuracy suite and the command chain, bit for bit: SHA-256 of every file
# they write (timings excluded: the demo's report.json) against the committed list. A refactor that changes no
# algorithm must not change one byte; a change that does must update the list (--update) and say why in its
# commit. The list is for this project's CI build (Debian 12, GCC 12, the sanitizer build of scripts/run-tests):
# another compiler or optimisation level may round differently.
set -uo pipefail
kinmocap="$(realpath "$1")"
digests="$(realpath -m "$2")"
update="${3:-}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$here/cli_lib.sh"
cd "$work" || exit 1

expect_ok "simulate" "$kinmocap" -q simulate --preset default --duration 8 --seed 3 --out sim
expect_ok "calibrate" "$kinmocap" -q calibrate sim/device*.kmbs --out calib.json
expect_ok "simulate a calibration walk" "$kinmocap" -q simulate --preset calibration_walk --duration 15 --seed 2 --out walk
expect_ok "calibrate with depth offsets" "$kinmocap" -q calibrate walk/device*.kmbs --depth-offsets on --out walk.json
expect_ok "fuse" "$kinmocap" -q fuse sim/device*.kmbs --calib calib.json --out fused
expect_ok "fuse (paper's rule)" "$kinmocap" -q fuse sim/device*.kmbs --calib calib.json --fusion paper --out fused_paper
expect_ok "fuse with depth offsets" "$kinmocap" -q fuse walk/device*.kmbs --calib walk.json --out fused_walk
expect_ok "angles" "$kinmocap" -q angles fused/fused.jsonl --out angles.csv
expect_ok "eval" "$kinmocap" -q eval --truth sim/truth fused --streams sim/device*.kmbs --calib calib.json --out eval.json
expect_ok "demo" "$kinmocap" -q demo --out demo
expect_ok "bench-accuracy --small" "$kinmocap" -q bench-accuracy --small --json suite.json \
  --cmu-scenario "$here/../../../scenarios/cmu_walk.json"

find . -type f ! -name out.txt ! -name err.txt ! -name 'digests.*' ! -path ./demo/report.json -print0 | LC_ALL=C sort -z \
  | xargs -0 sha256sum > digests.now
if [ "$update" = "--update" ]; then
  cp digests.now "$digests"
  echo "wrote $(wc -l < digests.now) digests to $digests"
fi
if diff -u "$digests" digests.now > digests.diff; then
  pass "$(wc -l < digests.now) output files are bit for bit the committed ones"
else
  fail "outputs differ from $digests:"; grep '^[-+][0-9a-f]' digests.diff | head -40
fi
finish

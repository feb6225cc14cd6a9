#!/usr/bin/env bash
# Usage: output_safety_test.sh KINMOCAP_BINARY TEST_DATA_DIR
# No command ever destroys data (issue 11): outputs that are inputs, links or special files are refused;
# a command's outputs are replaced together (kill -9, SIGINT, SIGTERM, a full disk leave the complete old
# outputs); simulate refuses a folder holding another take. Every loop is bounded in count and time.
set -uo pipefail
kinmocap="$1"
data="$2"
source "$(dirname "${BASH_SOURCE[0]}")/cli_lib.sh"

# A take long enough that fuse spends a while writing (its fused.jsonl is ~5 MB).
expect_ok "simulate" "$kinmocap" -q simulate --preset default --duration 60 --seed 5 --out "$work/sim"
streams=("$work"/sim/device*.kmbs)
expect_ok "calibrate" "$kinmocap" -q calibrate "${streams[@]}" --out "$work/calib.json"
expect_ok "fuse (paper's rule: the 'old' outputs)" "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" \
  --fusion paper --out "$work/old"
expect_ok "fuse (kinmocap: the 'new' outputs)" "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" \
  --out "$work/new"
# Every command below reads these; none may change them.
inputs_sum=$(cat "${streams[@]}" "$work/calib.json" "$work"/sim/truth/* | md5sum)
owned=(fused.jsonl fused.csv angles.csv projections.csv sync_report.json options.json quality.txt quality.json)

# Which complete run the files in $1 are from: prints old, new or mixed.
which_run() {
  local dir="$1" old=1 new=1
  for f in "${owned[@]}"; do
    cmp -s "$dir/$f" "$work/old/$f" || old=0
    cmp -s "$dir/$f" "$work/new/$f" || new=0
  done
  if [ "$old" -eq 1 ]; then echo old; elif [ "$new" -eq 1 ]; then echo new; else echo mixed; fi
}
leftovers() { find "$1" -mindepth 1 \( -name '.kinmocap-staging-*' -o -name '*.kinmocap-tmp-*' -o -name '.kinmocap.lock' \
  -o -name '*.tmp-*' \) | wc -l; }

# --- Outputs that are inputs, links or special files: refused, nothing changes -----------------------
cp "$work/calib.json" "$work/calib.keep"
master_sum=$(md5sum < "${streams[0]}")
expect_error "calibrate --out an input stream" "is the input" \
  "$kinmocap" calibrate "${streams[@]}" --out "${streams[0]}"
[ "$(md5sum < "${streams[0]}")" = "$master_sum" ] && pass "the master stream is intact" || fail "the master stream is intact"
expect_error "angles --out its input" "is the input" \
  "$kinmocap" angles "$work/new/fused.jsonl" --out "$work/new/fused.jsonl"
[ "$(which_run "$work/new")" = new ] && pass "fused.jsonl intact" || fail "fused.jsonl intact"
expect_error "eval --out its fused input" "is the input" \
  "$kinmocap" eval --truth "$work/sim/truth" "$work/new/fused.jsonl" --out "$work/new/fused.jsonl"
expect_error "eval --out a truth file" "is the input" \
  "$kinmocap" eval --truth "$work/sim/truth" "$work/new" --out "$work/sim/truth/ground_truth.json"
cp "$data/pymocapviewer-azure-vicon/azure_positions.csv" "$data/pymocapviewer-azure-vicon/azure_orientations.csv" "$work/"
expect_error "import --out its input" "is the input" "$kinmocap" import "$work/azure_positions.csv" --out "$work/azure_positions.csv"
cmp -s "$work/azure_positions.csv" "$data/pymocapviewer-azure-vicon/azure_positions.csv" && pass "CSV intact" || fail "CSV intact"
ln "${streams[1]}" "$work/hardlink.kmbs"
expect_error "an input under another name (hard link)" "is the input" \
  "$kinmocap" calibrate "${streams[@]}" --out "$work/hardlink.kmbs"
expect_error "fuse into the folder of its calibration file as options.json" "is the input" \
  "$kinmocap" fuse "${streams[@]}" --calib "$work/sim/options.json" --out "$work/sim"
ln -s "$work/calib.keep" "$work/link.json"
expect_error "--out a symbolic link" "symbolic link" "$kinmocap" calibrate "${streams[@]}" --out "$work/link.json"
[ -L "$work/link.json" ] && cmp -s "$work/calib.keep" "$work/calib.json" && pass "the link and its target are unchanged" \
  || fail "the link and its target are unchanged"
mkfifo "$work/fifo"
expect_error "--out a FIFO" "not a regular file" "$kinmocap" angles "$work/new/fused.jsonl" --out "$work/fifo"
[ -p "$work/fifo" ] && pass "the FIFO is still a FIFO" || fail "the FIFO is still a FIFO"
if [ -w /dev/null ]; then
  expect_error "--out /dev/null" "not a regular file" "$kinmocap" angles "$work/new/fused.jsonl" --out /dev/null
  [ -c /dev/null ] && pass "/dev/null is still a device" || fail "/dev/null is still a device"
fi
mkdir "$work/adir"
expect_error "--out a folder where a file is expected" "is a folder" \
  "$kinmocap" angles "$work/new/fused.jsonl" --out "$work/adir"

# --- simulate into a folder holding another take -----------------------------------------------------
printf '{"version": 1, "seed": 3, "duration_s": 2.0, "rig": {"devices": 9}}\n' > "$work/nine.json"
expect_ok "simulate 9 devices" "$kinmocap" -q simulate --scenario "$work/nine.json" --out "$work/take"
echo "mine" > "$work/take/notes.txt"
expect_error "simulate 3 devices into the 9-device folder" "another simulated take" \
  "$kinmocap" simulate --preset default --duration 2 --out "$work/take"
[ "$(ls "$work"/take/device*.kmbs | wc -l)" -eq 9 ] && pass "refused: all 9 streams still there" || fail "refused: 9 streams"
expect_ok "simulate --force" "$kinmocap" -q simulate --preset default --duration 2 --out "$work/take" --force
[ "$(ls "$work"/take/device*.kmbs | wc -l)" -eq 3 ] && [ "$(ls "$work"/take/device*_factory_calibration.json | wc -l)" -eq 3 ] \
  && pass "--force removed device3-8 exactly" || fail "--force removed device3-8 exactly"
[ "$(cat "$work/take/notes.txt")" = mine ] && pass "a file simulate does not own is kept" || fail "foreign file kept"
expect_ok "calibrate the new take" "$kinmocap" -q calibrate "$work"/take/device*.kmbs --out "$work/take.json"
grep -q "rig calibration, 3 devices" <("$kinmocap" info "$work/take.json") && pass "3 devices, one take" || fail "3 devices"

# --- Signals during a long fuse: the old outputs stand, nothing is left behind -----------------------
# Starts fuse (kinmocap) over a copy of the old outputs and sends $1 once it stages files (or after $2 s).
interrupt_fuse() {
  local signal="$1" delay="$2" target="$work/target"
  rm -rf "$target"; cp -r "$work/old" "$target"
  "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --out "$target" > /dev/null 2> "$work/sig.err" &
  local pid=$! i
  for i in $(seq 1 500); do  # <= 10 s
    compgen -G "$target/.kinmocap-staging-*" > /dev/null && break
    kill -0 "$pid" 2> /dev/null || break
    sleep 0.02
  done
  sleep "$delay"
  kill "-$signal" "$pid" 2> /dev/null
  wait "$pid"
  echo $?
}
for signal in INT TERM; do
  rc=$(interrupt_fuse "$signal" 0.05)
  run=$(which_run "$work/target")
  if [ "$rc" -ne 0 ]; then
    [ "$run" = old ] && [ "$(leftovers "$work/target")" -eq 0 ] \
      && pass "SIG$signal (exit $rc): old outputs intact, no temporary file" \
      || { fail "SIG$signal: run '$run', $(leftovers "$work/target") leftovers"; ls -la "$work/target"; }
  else
    [ "$run" = new ] && pass "SIG$signal arrived after the commit: new outputs complete" || fail "SIG$signal after commit: $run"
  fi
done

# kill -9 at several moments of the write: old or new outputs, never a mix; the next run cleans up.
killed_mid_write=0
for delay in 0 0.02 0.05 0.1 0.2 0.4; do
  rc=$(interrupt_fuse KILL "$delay")
  if [ -e "$work/target/.kinmocap-journal" ]; then
    run="journal"  # killed inside the commit itself (microseconds): the next writer completes it
  else
    run=$(which_run "$work/target")
  fi
  case "$run" in
    old|new|journal) pass "kill -9 after ${delay} s (exit $rc): $run outputs" ;;
    *) fail "kill -9 after ${delay} s: mixed outputs"; ls -la "$work/target" ;;
  esac
  # Killed while staging: its staging folder is still there, for the next run to remove.
  [ "$rc" -eq 137 ] && [ "$run" = old ] && [ "$(leftovers "$work/target")" -ge 1 ] \
    && killed_mid_write=$((killed_mid_write + 1))
  expect_ok "the next fuse into the folder" "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --out "$work/target"
  [ "$(which_run "$work/target")" = new ] && [ "$(leftovers "$work/target")" -eq 0 ] \
    && pass "next run: new outputs, the killed run's files removed" || fail "next run cleans up"
done
[ "$killed_mid_write" -ge 1 ] && pass "$killed_mid_write kills landed while files were being staged (left a staging folder)" \
  || fail "no kill landed while files were being staged"

# Temporary files of older kinmocap versions next to an output are recognised by name and removed.
rm -rf "$work/target"; cp -r "$work/old" "$work/target"
echo junk > "$work/target/fused.jsonl.tmp-12345-0"; echo keep > "$work/target/my.tmp-notes"
expect_ok "fuse over a legacy temporary file" "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --out "$work/target"
[ ! -e "$work/target/fused.jsonl.tmp-12345-0" ] && [ -e "$work/target/my.tmp-notes" ] \
  && pass "legacy temporary removed, other files kept" || fail "legacy temporary removed, other files kept"

# --- A full disk (file-size limit): the old outputs stand, the error names the file --------------------
rm -rf "$work/target"; cp -r "$work/old" "$work/target"
(ulimit -f 1024; "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --out "$work/target") \
  > "$work/out.txt" 2> "$work/err.txt"
rc=$?
[ "$rc" -eq 1 ] && grep -q "^kinmocap: error: .*fused.jsonl.*File too large" "$work/err.txt" \
  && pass "file-size limit: one error line naming fused.jsonl" || { fail "file-size limit (exit $rc)"; cat "$work/err.txt"; }
[ "$(which_run "$work/target")" = old ] && [ "$(leftovers "$work/target")" -eq 0 ] \
  && pass "file-size limit: old outputs intact, nothing left behind" || fail "file-size limit: outputs"
(ulimit -f 1024; "$kinmocap" -q simulate --preset default --duration 60 --out "$work/fresh") > /dev/null 2>&1
[ ! -e "$work/fresh" ] && pass "a failed run into a new folder leaves no folder" || { fail "failed run left a folder"; ls -la "$work/fresh"; }

# --- Two runs into one folder at once: the second waits, both complete ---------------------------------
rm -rf "$work/target"
"$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --out "$work/target" > /dev/null 2>&1 & a=$!
"$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --fusion paper --out "$work/target" > /dev/null 2>&1 & b=$!
wait "$a"; ra=$?; wait "$b"; rb=$?
run=$(which_run "$work/target")
[ "$ra" -eq 0 ] && [ "$rb" -eq 0 ] && { [ "$run" = old ] || [ "$run" = new ]; } && [ "$(leftovers "$work/target")" -eq 0 ] \
  && pass "concurrent runs: both exit 0, the folder holds one complete run ($run)" \
  || fail "concurrent runs ($ra, $rb, $run)"

[ "$(cat "${streams[@]}" "$work/calib.json" "$work"/sim/truth/* | md5sum)" = "$inputs_sum" ] \
  && pass "no input was modified by any command above" || fail "an input was modified"

finish

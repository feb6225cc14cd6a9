#!/usr/bin/env bash
# Usage: implausible_input_test.sh KINMOCAP_BINARY TEST_DATA_DIR
# Finite but impossible values (issue 11), through the commands a user runs: header, calibration and
# sidecar values beyond physical limits are one-line errors naming the file, field and limit; impossible
# samples inside streams are dropped with one warning per kind (--strict: an error); a damaged
# calibration attachment in a recording is a warning, and an error where the calibration is needed.
set -uo pipefail
kinmocap="$1"
data="$2"
source "$(dirname "${BASH_SOURCE[0]}")/cli_lib.sh"
csv="$data/pymocapviewer-azure-vicon"

expect_ok "simulate" "$kinmocap" -q simulate --preset default --duration 6 --seed 4 --out "$work/sim"
streams=("$work"/sim/device*.kmbs)
expect_ok "calibrate" "$kinmocap" -q calibrate "${streams[@]}" --out "$work/calib.json"

# --- Rig calibrations -------------------------------------------------------------------------------
# Device 1's translation (first row, last column of its 4x4) replaced.
with_translation() {  # VALUE OUT: device 1's x translation set to VALUE
  awk -v v="$1" '/"master_depth_from_device_depth_mm"/ { n++ } n == 2 && !done && /\[/ && /,/ {
      sub(/[-0-9.e+]+\]/, v "]"); done = 1 } { print }' "$work/calib.json" > "$2"
}
with_translation 1e308 "$work/huge.json"
grep -q "1e308" "$work/huge.json" && pass "made a calibration with a 1e308 translation" || fail "edit the calibration"
expect_error "fuse with a 1e308 mm translation" "huge.json.*translation.*beyond the physical limit of 100 m" \
  "$kinmocap" fuse "${streams[@]}" --calib "$work/huge.json" --out "$work/f1"
[ ! -e "$work/f1" ] && pass "nothing written" || fail "nothing written"
with_translation 1e30 "$work/big.json"
expect_error "fuse with a 1e30 mm translation" "beyond the physical limit" \
  "$kinmocap" fuse "${streams[@]}" --calib "$work/big.json" --out "$work/f1"
# The whole calibration in metres: every number of the translation column divided by 1000.
awk '/"master_depth_from_device_depth_mm"/ { rows = 3; print; next }
     rows > 0 && match($0, /[-0-9.e+]+\]/) {
       value = substr($0, RSTART, RLENGTH - 1)
       $0 = substr($0, 1, RSTART - 1) sprintf("%.6f", value / 1000.0) substr($0, RSTART + RLENGTH - 1); rows-- }
     { print }' "$work/calib.json" > "$work/metres.json"
expect_error "a calibration written in metres" "units look like metres" \
  "$kinmocap" fuse "${streams[@]}" --calib "$work/metres.json" --out "$work/f1"

# --- Device sidecars ----------------------------------------------------------------------------------
cp "$csv/azure_positions.csv" "$csv/azure_orientations.csv" "$work/"
sidecar() { printf '{"version": 1, %s}\n' "$1" > "$work/side.json"; }
sidecar '"serial": "000111222333", "fps": 1e308'
expect_error "sidecar fps 1e308" "side.json.*fps.*\[1, 240\]" \
  "$kinmocap" import "$work/azure_positions.csv" --sidecar "$work/side.json" --out "$work/x.kmbs"
sidecar '"serial": "000111222333", "role": "SUBORDINATE", "subordinate_delay_off_master_us": -5'
expect_error "sidecar delay -5 us" "subordinate_delay_off_master_us" \
  "$kinmocap" import "$work/azure_positions.csv" --sidecar "$work/side.json" --out "$work/x.kmbs"
sidecar '"serial": "000111222333", "depth_delay_off_color_us": 1000000000000'
expect_error "sidecar delay 1e12 us" "depth_delay_off_color_us" \
  "$kinmocap" import "$work/azure_positions.csv" --sidecar "$work/side.json" --out "$work/x.kmbs"
sidecar '"serial": ""'
expect_error "sidecar with an empty serial" "serial" \
  "$kinmocap" import "$work/azure_positions.csv" --sidecar "$work/side.json" --out "$work/x.kmbs"
[ ! -e "$work/x.kmbs" ] && pass "no stream written on any of these" || fail "no stream written"

# --- Impossible samples in a real k4abt CSV: dropped, counted, one warning per kind --------------------
# Frame 10: PELVIS x = 3e38. Frame 20: a second body with the same id. Orientations frame 30: zero quaternion.
awk -F';' -v OFS=';' 'NR == 11 { $4 = "3e38" } { print } NR == 21 { print }' "$csv/azure_positions.csv" \
  > "$work/bad_positions.csv"
awk -F';' -v OFS=';' 'NR == 21 { print } NR == 31 { $3 = 0; $4 = 0; $5 = 0; $6 = 0 } { print }' \
  "$csv/azure_orientations.csv" > "$work/bad_orientations.csv"
expect_ok "import a CSV with impossible samples" "$kinmocap" import "$work/bad_positions.csv" --out "$work/bad.kmbs"
grep -q "beyond ±100 m: 1 joint sample dropped (first: frame 9" "$work/err.txt" \
  && pass "one warning for the 3e38 joint, naming its frame" || { fail "3e38 warning"; cat "$work/err.txt"; }
grep -q "same id\|duplicate" "$work/err.txt" && pass "one warning for the duplicate body" || fail "duplicate warning"
grep -q "orientation" "$work/err.txt" && pass "one warning for the zero quaternion" || fail "zero-quaternion warning"
[ "$(grep -c "bad_positions.csv: " "$work/err.txt")" -eq 3 ] && pass "three warnings, one per kind" \
  || { fail "$(grep -c "bad_positions.csv: " "$work/err.txt") warnings"; cat "$work/err.txt"; }
expect_ok "info on the import" "$kinmocap" info --json "$work/bad.kmbs"
grep -q '"frames": 1105' "$work/out.txt" && pass "no frame lost: 1105 frames" || fail "frames kept"
expect_error "--strict makes it an error" "impossible samples (strict)" \
  "$kinmocap" import "$work/bad_positions.csv" --strict --out "$work/strict.kmbs"
[ ! -e "$work/strict.kmbs" ] && pass "--strict: nothing written" || fail "--strict: nothing written"

# --- Fused streams: swapped and negative timestamps ------------------------------------------------------
expect_ok "fuse" "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --out "$work/fused"
awk 'NR == 4 { held = $0; next } NR == 5 { print; print held; next } { print }' "$work/fused/fused.jsonl" \
  > "$work/swapped.jsonl"
expect_ok "angles on a fused stream with two frames swapped" "$kinmocap" angles "$work/swapped.jsonl" --out "$work/a.csv"
grep -q "timestamps not increasing: 1 frame dropped" "$work/err.txt" && pass "one warning, one frame dropped" \
  || { fail "swapped-timestamp warning"; cat "$work/err.txt"; }
sed '3s/"timestamp_us":[0-9]*/"timestamp_us":-5/' "$work/fused/fused.jsonl" > "$work/negative.jsonl"
expect_ok "angles on a fused stream with a negative timestamp" "$kinmocap" angles "$work/negative.jsonl" --out "$work/a.csv"
grep -q "negative" "$work/err.txt" && pass "negative timestamp warned about" || { fail "negative warning"; cat "$work/err.txt"; }
expect_error "angles --strict" "swapped.jsonl: impossible frames (strict)" "$kinmocap" angles "$work/swapped.jsonl" --strict --out "$work/a2.csv"

# --- A recording whose calibration attachment is damaged ---------------------------------------------
# Same length, so the Matroska structure is intact: the attachment's JSON no longer parses.
LC_ALL=C sed 's/"CalibrationInformation"/"CalibrationInformatio\x01"/' "$data/pyk4a-recording/recording.mkv" \
  > "$work/damaged.mkv"
[ "$(stat -c %s "$work/damaged.mkv")" -eq "$(stat -c %s "$data/pyk4a-recording/recording.mkv")" ] \
  && ! cmp -s "$work/damaged.mkv" "$data/pyk4a-recording/recording.mkv" && pass "damaged a copy of the recording" \
  || fail "damage the recording"
expect_ok "info on it" "$kinmocap" info "$work/damaged.mkv"
grep -q "Calibration: none (calibration.json attachment does not parse" "$work/out.txt" \
  && pass "info says why there is no calibration" || { fail "info on a damaged attachment"; cat "$work/out.txt"; }
expect_ok "import --recording with it" "$kinmocap" import "$csv/azure_positions.csv" --recording "$work/damaged.mkv" \
  --out "$work/r.kmbs"
grep -q "warning: .*damaged.mkv: calibration.json attachment does not parse" "$work/out.txt" \
  && pass "import warns that the recording's calibration is unusable" || { fail "import warning"; cat "$work/out.txt"; }
expect_error "calibrate --board needs the calibration" "damaged.mkv.*no usable factory calibration" \
  "$kinmocap" calibrate --board chessboard:9x6:15mm "$work/damaged.mkv" --out "$work/b.json"

finish

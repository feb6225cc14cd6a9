#!/usr/bin/env bash
# Usage: check_calibration_test.sh KINMOCAP_BINARY TEST_DATA_DIR
# A rig from several takes and a rig that moved (issue 13 item 3), end to end: three short simulated walks of
# one rig (same devices, different paths) and one with a subordinate moved 40 mm; `calibrate` with two take
# folders, then `check-calibration` of the third take (ok, exit 0) and of the moved one (MOVED, exit 3), and
# bad input (exactly one 'kinmocap: error:' line naming the file or device, exit 1).
# Every check prints "ok - ..." or "not ok - ..."; the script exits non-zero if any failed.
set -uo pipefail
kinmocap="$1"
source "$(dirname "${BASH_SOURCE[0]}")/cli_lib.sh"

# scenario FILE HEADING RADIUS CCW DEVICE1_DX: an 8 s walk on the default ring (explicit poses), seed 4 (the
# same devices and tracker errors in every take); DEVICE1_DX moves subordinate 1 along world x (mm).
scenario() {
  cat > "$1" << EOF
{
  "version": 1,
  "seed": 4,
  "duration_s": 8.0,
  "rig": {
    "poses": [
      {"position_mm": [2500.0, 0.0, 1200.0], "look_at_mm": [0.0, 0.0, 1000.0]},
      {"position_mm": [$(awk -v dx="$5" 'BEGIN { printf "%.3f", -1250.0 + dx }'), 2165.064, 1200.0], "look_at_mm": [0.0, 0.0, 1000.0]},
      {"position_mm": [-1250.0, -2165.064, 1200.0], "look_at_mm": [0.0, 0.0, 1000.0]}
    ]
  },
  "people": [
    {"motion": {"type": "walk_circle", "heading_deg": $2, "walk_radius_mm": $3, "walk_speed_mm_per_s": 800.0,
                "walk_counter_clockwise": $4}}
  ]
}
EOF
}
scenario "$work/a.json" 0 1000 true 0
scenario "$work/b.json" 140 800 false 0
scenario "$work/c.json" 250 900 true 0
scenario "$work/moved.json" 60 900 false 40
for take in a b c moved; do
  expect_ok "simulate take $take" "$kinmocap" -q simulate --scenario "$work/$take.json" --out "$work/$take"
done

# One rig from two take folders.
expect_ok "calibrate two takes" "$kinmocap" -q calibrate "$work/a" "$work/b" --out "$work/rig.json"
cat "$work/out.txt"
grep -q "one rig from 2 takes: '$work/a' [0-9]* of [0-9]* sets, '$work/b' [0-9]* of [0-9]* sets" "$work/out.txt" \
  && pass "the summary names the takes and their sets" || fail "the summary names the takes and their sets"
grep -q '"takes"' "$work/rig.options.json" && pass "options.json lists the takes" || fail "options.json lists the takes"
# One folder is one take: the same rig as its stream files.
expect_ok "calibrate one take folder" "$kinmocap" -q calibrate "$work/a" --out "$work/a_folder.json"
expect_ok "calibrate its stream files" "$kinmocap" -q calibrate "$work"/a/device*.kmbs --out "$work/a_files.json"
cmp -s "$work/a_folder.json" "$work/a_files.json" && pass "one folder = its stream files" \
  || fail "one folder = its stream files"

# The third take of the unmoved rig agrees; the moved take is flagged, exit status 3.
expect_ok "check-calibration of an unmoved take" "$kinmocap" -q check-calibration --calib "$work/rig.json" "$work/c"
cat "$work/out.txt"
grep -q "device 'SIM000000001': ok" "$work/out.txt" && grep -q "device 'SIM000000002': ok" "$work/out.txt" \
  && grep -q "all 2 subordinates agree with the rig" "$work/out.txt" && pass "unmoved: every device ok" \
  || fail "unmoved: every device ok"
"$kinmocap" -q check-calibration --calib "$work/rig.json" "$work"/moved/device*.kmbs > "$work/out.txt" 2> "$work/err.txt"
rc=$?
cat "$work/out.txt"
[ "$rc" -eq 3 ] && pass "moved: exit status 3" || { fail "moved: exit status 3 (got $rc)"; cat "$work/err.txt"; }
grep -q "device 'SIM000000001': MOVED (translation" "$work/out.txt" && grep -q "device 'SIM000000002': ok" "$work/out.txt" \
  && pass "moved: the moved device is named, the other is ok" || fail "moved: the moved device is named, the other is ok"

# Bad input: one error line, exit 1.
expect_error "missing rig file" "does-not-exist.json" "$kinmocap" check-calibration --calib "$work/does-not-exist.json" "$work/c"
"$kinmocap" -q check-calibration --calib "$work/does-not-exist.json" "$work/c" > /dev/null 2>&1
rc=$?
[ "$rc" -eq 1 ] && pass "missing rig file: exit 1" || fail "missing rig file: exit 1 (got $rc)"
sed 's/SIM000000002/OTHER0000002/' "$work/rig.json" > "$work/other.json"
expect_error "rig with other serials" "other.json.*SIM000000002.*not in the calibration" \
  "$kinmocap" check-calibration --calib "$work/other.json" "$work/c"
"$kinmocap" -q check-calibration --calib "$work/other.json" "$work/c" > /dev/null 2>&1
rc=$?
[ "$rc" -eq 1 ] && pass "rig with other serials: exit 1" || fail "rig with other serials: exit 1 (got $rc)"
expect_error "a take missing a device" "take '$work/short'.*SIM000000002" bash -c \
  "mkdir -p '$work/short' && cp '$work'/b/device0_*.kmbs '$work'/b/device1_*.kmbs '$work/short/' && \
   '$kinmocap' -q calibrate '$work/a' '$work/short' --out '$work/x.json'"
expect_error "folders and files mixed" "is a file among take folders" \
  "$kinmocap" calibrate "$work/a" "$work"/b/device0_*.kmbs --out "$work/y.json"
mkdir -p "$work/empty"
expect_error "a folder without streams" "empty' holds no body streams" \
  "$kinmocap" calibrate "$work/a" "$work/empty" --out "$work/z.json"
expect_error "check-calibration of two takes" "one take at a time" \
  "$kinmocap" check-calibration --calib "$work/rig.json" "$work/a" "$work/b"

finish

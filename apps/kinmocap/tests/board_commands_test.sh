#!/usr/bin/env bash
# Usage: board_commands_test.sh KINMOCAP_BINARY TEST_DATA_DIR
# The board calibration end to end (issue 5): simulate-board -> calibrate --board --images against the
# true rig, previews, the real OpenCV stereo pair with --estimate-intrinsics, a real recording without a
# board, and bad input (exactly one 'kinmocap: error:' line naming the device / file, non-zero exit).
# Every check prints "ok - ..." or "not ok - ..."; the script exits non-zero if any failed.
set -uo pipefail
kinmocap="$1"
data="$2"
source "$(dirname "${BASH_SOURCE[0]}")/cli_lib.sh"
# lt A B: A < B as numbers
lt() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a + 0 < b + 0) }'; }

board="charuco:5x7:150mm:90mm:DICT_4X4_50"
sim="$work/sim"
# 12 views keep the test fast under sanitizers (the unit tests and the benchmark cover 30 and 100).
expect_ok "simulate-board" "$kinmocap" -q simulate-board --board "$board" --views 12 --seed 3 --out "$sim"
grep -q "kinmocap calibrate --board $board --images" "$work/out.txt" && pass "simulate-board prints the next command" \
  || fail "simulate-board prints the next command"
images=$(ls "$sim"/sub1/*.png 2> /dev/null | wc -l)
[ "$images" -eq 12 ] && [ -s "$sim/master.calibration.json" ] && [ -s "$sim/truth_calibration.json" ] \
  && pass "simulate-board wrote 12 images per device, factory and truth calibrations" || fail "simulate-board outputs ($images images)"
folders=("$sim/master" "$sim/sub1" "$sim/sub2")
factories=("$sim/master.calibration.json" "$sim/sub1.calibration.json" "$sim/sub2.calibration.json")

expect_ok "calibrate --board --images" "$kinmocap" -q calibrate --board "$board" --images "${folders[@]}" \
  --device-calibration "${factories[@]}" --out "$work/board.json" --compare "$sim/truth_calibration.json" \
  --preview "$work/preview"
cat "$work/out.txt"
grep -q "views detected" "$work/out.txt" && pass "per-device report" || fail "per-device report"
grep -q '"method": "charuco"' "$work/board.json" && grep -q '"reprojection_rms_px"' "$work/board.json" \
  && pass "calibration file content" || fail "calibration file content"
worst=$(grep "worst:" "$work/out.txt" | head -1)
worst_mm=$(echo "$worst" | awk '{print $2}')
worst_deg=$(echo "$worst" | awk '{print $4}')
if [ -n "$worst_mm" ] && lt "$worst_mm" 2.0 && lt "$worst_deg" 0.1; then
  pass "error vs truth $worst_mm mm, $worst_deg deg (< 2 mm, < 0.1 deg)"
else
  fail "error vs truth '$worst' (goal < 2 mm, < 0.1 deg)"
fi
previews=$(find "$work/preview" -name '*.png' 2> /dev/null | wc -l)
[ "$previews" -ge 12 ] && [ "$(ls -d "$work"/preview/device*_* | wc -l)" -eq 3 ] \
  && pass "--preview wrote $previews PNGs in 3 device folders" || fail "--preview ($previews PNGs)"
# The factory calibrations are found next to the folders (DIR.calibration.json) without --device-calibration.
expect_ok "calibrate finds DIR.calibration.json" "$kinmocap" -q calibrate --board "$board" --images "${folders[@]}" \
  --out "$work/board2.json" --threads 1
[ -s "$work/board2.json" ] && pass "calibration written" || fail "calibration written"

# The real stereo pair (640x480 non-Kinect cameras, 9x6 corners, unknown square size): intrinsics estimated.
stereo="$data/opencv-stereo-chessboard"
mkdir -p "$work/left" "$work/right"
for f in "$stereo"/left*.jpg; do n=$(basename "$f" .jpg); cp "$f" "$work/left/${n#left}.jpg"; done
for f in "$stereo"/right*.jpg; do n=$(basename "$f" .jpg); cp "$f" "$work/right/${n#right}.jpg"; done
expect_ok "calibrate the real stereo pair with --estimate-intrinsics" "$kinmocap" -q calibrate \
  --board chessboard:9x6:25mm --images "$work/left" "$work/right" --estimate-intrinsics --out "$work/stereo.json"
cat "$work/out.txt"
grep -q "intrinsics 'left'" "$work/out.txt" && grep -q "fx" "$work/out.txt" && [ -s "$work/stereo.json" ] \
  && grep -q '"estimated_intrinsics"' "$work/stereo.options.json" \
  && pass "stereo: intrinsics and calibration written" || fail "stereo outputs"
# The right camera sits beside the left one: the baseline is (almost) along x, the rotation small.
pose=$(grep "device 'right' in the master depth frame" "$work/out.txt")
tx=$(echo "$pose" | sed 's/.*t = (\([^,]*\), \([^,]*\), \([^)]*\)).*/\1/')
tnorm=$(echo "$pose" | sed 's/.*|t| = \([0-9.]*\) mm.*/\1/')
angle=$(echo "$pose" | sed 's/.*rotation \([0-9.]*\) deg.*/\1/')
if [ -n "$tnorm" ] && lt 0 "$tnorm" && awk -v x="$tx" -v n="$tnorm" 'BEGIN { exit !((x < 0 ? -x : x) > 0.99 * n) }' \
  && lt "$angle" 5; then
  pass "stereo: baseline along x ($tx of $tnorm mm), rotation $angle deg"
else
  fail "stereo pose '$pose'"
fi
# The same pair with the exhaustive sector-based chessboard detector: every view still found.
expect_ok "stereo with --chessboard-detector sector" "$kinmocap" -q calibrate --board chessboard:9x6:25mm \
  --images "$work/left" "$work/right" --estimate-intrinsics --chessboard-detector sector --out "$work/stereo_sb.json"
grep -q "views detected 13/13" "$work/out.txt" && pass "sector detector finds all 13 views" \
  || { fail "sector detector finds all 13 views"; cat "$work/out.txt"; }
expect_error "unknown chessboard detector" "chessboard-detector" "$kinmocap" calibrate --board chessboard:9x6:25mm \
  --images "$work" --chessboard-detector fancy --out "$work/x.json"

# A real k4arecorder recording (no board in view): a clean error naming the device, with a hint.
expect_error "recording without a board" "found in any of the 1 views of device '001514394512'" \
  "$kinmocap" calibrate --board chessboard:9x6:15mm "$data/pyk4a-recording/recording.mkv" --out "$work/rec.json"
grep -q "Check that" "$work/err.txt" && pass "recording error has a hint" || fail "recording error has a hint"
expect_error "--recordings takes the same path" "device '001514394512'" \
  "$kinmocap" calibrate --board chessboard:9x6:15mm --recordings "$data/pyk4a-recording/recording.mkv" --out "$work/rec.json"
[ ! -e "$work/rec.json" ] && pass "no calibration written on error" || fail "no calibration written on error"

# Bad input.
expect_error "board spec without a unit" "square size '15'" \
  "$kinmocap" calibrate --board chessboard:9x6:15 --images "${folders[@]}" --out "$work/e1.json"
expect_error "board spec that does not match the images (wrong dictionary)" "device 'SIM000000000'" \
  "$kinmocap" calibrate --board charuco:5x7:150mm:90mm:DICT_5X5_100 --images "${folders[@]}" --out "$work/e2.json"
[ ! -e "$work/e2.json" ] && pass "no calibration written on error" || fail "no calibration written on error"
# A device whose images show no board: blank grey images with sub2's timestamps.
mkdir -p "$work/blank"
for f in "$sim"/sub2/*.png; do
  { printf 'P5\n1280 720\n255\n'; head -c 921600 /dev/zero | tr '\0' '\200'; } > "$work/blank/$(basename "$f" .png).pgm"
done
expect_error "no board in any view of a device" "in any of the 12 views of device 'SIM000000002'" \
  "$kinmocap" calibrate --board "$board" --images "$sim/master" "$sim/sub1" "$work/blank" \
  --device-calibration "${factories[@]}" --out "$work/e3.json"
grep -q "Check that" "$work/err.txt" && pass "no-board error says what to try" || fail "no-board error says what to try"
# An image of another size than the calibration expects.
cp -r "$sim/sub1" "$work/sized"
{ printf 'P5\n640 480\n255\n'; head -c 307200 /dev/zero; } > "$work/sized/999999999999.pgm"
expect_error "image of a different size" "999999999999.pgm' is 640x480 but the calibration expects 1280x720" \
  "$kinmocap" calibrate --board "$board" --images "$sim/master" "$work/sized" "$sim/sub2" \
  --device-calibration "${factories[@]}" --out "$work/e4.json"
grep -q "device 'SIM000000001'" "$work/err.txt" && pass "size error names the device" || fail "size error names the device"
# An unreadable image.
cp -r "$sim/sub2" "$work/broken"
echo "not a png" > "$work/broken/$(ls "$sim/sub2" | sed -n 3p)"
expect_error "unreadable image" "cannot decode image.*broken/" \
  "$kinmocap" calibrate --board "$board" --images "$sim/master" "$sim/sub1" "$work/broken" \
  --device-calibration "${factories[@]}" --out "$work/e5.json"
expect_error "missing folder" "does-not-exist" \
  "$kinmocap" calibrate --board "$board" --images "$sim/master" "$work/does-not-exist" --out "$work/e6.json"
# Fewer views than needed: two views per device.
for d in master sub1 sub2; do
  mkdir -p "$work/few/$d"
  for f in $(ls "$sim/$d" | head -2); do cp "$sim/$d/$f" "$work/few/$d/"; done
  cp "$sim/$d.calibration.json" "$work/few/$d.calibration.json"
done
expect_error "fewer views than needed" "at least 3" \
  "$kinmocap" calibrate --board "$board" --images "$work/few/master" "$work/few/sub1" "$work/few/sub2" --out "$work/e7.json"
mkdir -p "$work/nocal" && cp -r "$sim/master" "$work/nocal/master"
expect_error "image folder without a factory calibration" "nocal/master.*estimate-intrinsics" \
  "$kinmocap" calibrate --board "$board" --images "$work/nocal/master" "$sim/sub1" --out "$work/e8.json"
expect_error "wrong number of device calibrations" "2 files for 3 devices" \
  "$kinmocap" calibrate --board "$board" --images "${folders[@]}" --device-calibration "${factories[@]:0:2}" \
  --out "$work/e9.json"
expect_error "--board without inputs" "images" "$kinmocap" calibrate --board "$board" --out "$work/e10.json"
expect_error "--images without --board" "board" "$kinmocap" calibrate --images "${folders[@]}" --out "$work/e11.json"
expect_error "simulate-board with a bad spec" "board spec" "$kinmocap" simulate-board --board charuco:5x7 --out "$work/s2"

finish

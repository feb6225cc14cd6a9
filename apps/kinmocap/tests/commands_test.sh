#!/usr/bin/env bash
# Usage: commands_test.sh KINMOCAP_BINARY TEST_DATA_DIR
# Every check prints "ok - ..." or "not ok - ..."; the script exits non-zero if any failed.
set -uo pipefail
kinmocap="$1"
data="$2"
source "$(dirname "${BASH_SOURCE[0]}")/cli_lib.sh"

expect_ok "version" "$kinmocap" version
grep -q "kinmocap 0" "$work/out.txt" || fail "version prints the version"

# A short simulated session, then the whole command chain on its files.
expect_ok "simulate" "$kinmocap" -q simulate --preset default --duration 8 --seed 3 --out "$work/sim"
streams=("$work"/sim/device0_*.kmbs "$work"/sim/device1_*.kmbs "$work"/sim/device2_*.kmbs)
[ -f "${streams[0]}" ] && [ -f "$work/sim/truth/ground_truth.json" ] && [ -f "$work/sim/options.json" ] \
  && pass "simulate wrote streams, truth and options" || fail "simulate outputs"
expect_ok "simulate is deterministic" "$kinmocap" -q simulate --preset default --duration 8 --seed 3 --out "$work/sim2"
cmp -s "${streams[1]}" "$work/sim2/$(basename "${streams[1]}")" && pass "same seed, same bytes" || fail "same seed, same bytes"

expect_ok "info on a body stream" "$kinmocap" info "${streams[0]}"
grep -q "MASTER" "$work/out.txt" && pass "info names the master" || fail "info names the master"
expect_ok "info --json" "$kinmocap" info --json "${streams[1]}"
grep -q '"role": "SUBORDINATE"' "$work/out.txt" && pass "info --json role" || fail "info --json role"

expect_ok "calibrate" "$kinmocap" -q calibrate "${streams[@]}" --out "$work/calib.json"
grep -q "master_depth_from_device_depth" "$work/calib.json" && pass "calibration file content" || fail "calibration file content"
grep -q "warning: depth offsets not observable from this take" "$work/out.txt" \
  && pass "standing take: offsets near the prior, says why" || fail "standing take: offsets near the prior, says why"
grep -q '"depth_offset_prior_mean_mm": -20.0' "$work/calib.options.json" && pass "options.json records the prior" \
  || fail "options.json records the prior"
# Without the prior (sigma 0): the take's estimate alone behind the 2 mm gate, so the rigid fit is kept here.
grep -q "world frame: not estimated: the foot contacts span only" "$work/out.txt" \
  && pass "standing take: no world frame, says why" || fail "standing take: no world frame, says why"
grep -q "world_from_master_color" "$work/calib.json" && fail "standing take: no world frame in the file" \
  || pass "standing take: no world frame in the file"
expect_ok "calibrate without the prior" "$kinmocap" -q calibrate "${streams[@]}" --depth-offset-prior-sigma-mm 0 \
  --out "$work/calib_no_prior.json"
grep -q "depth offsets not estimated, rigid fit kept" "$work/out.txt" && pass "without the prior: rigid fit, says why" \
  || fail "without the prior: rigid fit, says why"
expect_ok "info on a calibration" "$kinmocap" info "$work/calib.json"
grep -q "rig calibration, 3 devices" "$work/out.txt" && pass "info describes the calibration" || fail "info describes the calibration"

# A short calibration walk with the depth offsets forced on: written to the file, shown by info.
expect_ok "simulate a calibration walk" "$kinmocap" -q simulate --preset calibration_walk --duration 15 --seed 2 --out "$work/walk"
expect_ok "calibrate with depth offsets" "$kinmocap" -q calibrate "$work"/walk/device*.kmbs --depth-offsets on --out "$work/walk.json"
grep -Eq "^world frame: floor from [0-9]+ foot contacts \(RMS [0-9.]+ mm\), up from the floor \(no IMU in the inputs\), origin below the rig centre, Z up$" "$work/out.txt" \
  && pass "walk: world frame line" || fail "walk: world frame line"
grep -Eq '"depth_offset_mm": -[0-9]' "$work/walk.json" && pass "depth offsets in the file" || fail "depth offsets in the file"
expect_ok "info --json on a calibration" "$kinmocap" info --json "$work/walk.json"
grep -q '"depth_offset_sigma_mm"' "$work/out.txt" && pass "info --json depth offsets" || fail "info --json depth offsets"
grep -q '"world_from_master_color_mm"' "$work/walk.json" && grep -q '"up_axis": "z"' "$work/walk.json" \
  && pass "walk: world frame in the file, Z up" || fail "walk: world frame in the file, Z up"
# info on the calibration: the master colour camera's height above the estimated floor, against the simulator's
# rig (master depth camera at 1200 mm; the colour camera is a few mm from it).
expect_ok "info on a calibration with a world frame" "$kinmocap" info "$work/walk.json"
height="$(grep -o 'the master colour camera [0-9]* mm above the floor' "$work/out.txt" | grep -o '[0-9]*' | head -1)"
[ -n "$height" ] && [ "$height" -ge 1175 ] && [ "$height" -le 1225 ] \
  && pass "info: master camera ${height} mm above the floor (rig: 1200)" || fail "info: master camera height '$height'"
expect_ok "calibrate --up y" "$kinmocap" -q calibrate "$work"/walk/device*.kmbs --up y --out "$work/walk_y.json"
grep -q ", Y up$" "$work/out.txt" && grep -q '"up_axis": "y"' "$work/walk_y.json" && pass "--up y" || fail "--up y"
expect_ok "calibrate --no-world-frame" "$kinmocap" -q calibrate "$work"/walk/device*.kmbs --no-world-frame --out "$work/walk_none.json"
grep -q "world" "$work/walk_none.json" "$work/out.txt" && fail "--no-world-frame: none" || pass "--no-world-frame: none"
expect_error "bad --up" "up" "$kinmocap" calibrate "$work"/walk/device*.kmbs --up x --out "$work/w3.json"
expect_error "calibrate --gravity: the recording must be the master's" "is device 001514394512, not the take's master" \
  "$kinmocap" calibrate "$work"/walk/device*.kmbs --gravity "$data/pyk4a-recording/recording.mkv" --out "$work/w4.json"
expect_error "calibrate --gravity needs the world frame" "needs the world frame" "$kinmocap" calibrate \
  "$work"/walk/device*.kmbs --gravity "$data/pyk4a-recording/recording.mkv" --no-world-frame --out "$work/w5.json"
# The walk fused and exported in its calibration's world frame: feet on the floor, pelvis at standing height.
expect_ok "fuse the walk, --export trc,csv" "$kinmocap" -q fuse "$work"/walk/device*.kmbs --calib "$work/walk.json" \
  --out "$work/walk_fused" --export trc,csv
grep -q "^wrote $work/walk_fused/take.trc: person" "$work/out.txt" && grep -q "^wrote $work/walk_fused/take.csv" "$work/out.txt" \
  && pass "fuse --export names its files" || fail "fuse --export names its files"
expect_ok "export trc in the world frame" "$kinmocap" -q export "$work/walk_fused/fused.jsonl" --calib "$work/walk.json" \
  --format trc --out "$work/walk.trc"
grep -q "^frame: the world frame of $work/walk.json" "$work/out.txt" && pass "export names its world frame" \
  || fail "export names its world frame"
cmp -s <(tail -n +2 "$work/walk.trc") <(tail -n +2 "$work/walk_fused/take.trc") \
  && pass "fuse --export trc = export --format trc" || fail "fuse --export trc = export --format trc"
# CSV: kinmocap's world frame (Z up) = TRC's OpenSim axes (Y up) turned: csv z = trc y, csv x = trc x.
python3 - "$work/walk.trc" "$work/walk_fused/take.csv" << 'PY' && pass "export csv: the TRC's markers, Z up" \
  || fail "export csv: the TRC's markers, Z up"
import sys
trc = [l.split("\t") for l in open(sys.argv[1]).read().splitlines()[6:] if l]
csv = [l.split(",") for l in open(sys.argv[2]).read().splitlines()]
assert csv[0][:5] == ["frame", "time_s", "PELVIS_x", "PELVIS_y", "PELVIS_z"], csv[0][:5]
assert len(csv) - 1 == len(trc), (len(csv), len(trc))
for t, c in zip(trc, csv[1:]):
    for j in range(32):
        tx, ty, tz = t[2 + 3 * j: 5 + 3 * j]
        cx, cy, cz = c[2 + 3 * j: 5 + 3 * j]
        if tx == "":
            assert cx == "" and cz == ""
            continue
        assert abs(float(cx) - float(tx)) < 0.002 and abs(float(cz) - float(ty)) < 0.002
        assert abs(float(cy) + float(tz)) < 0.002
PY
python3 - "$work/walk.trc" > "$work/heights.txt" << 'PY' && pass "world frame: $(cat "$work/heights.txt")" \
  || fail "world frame heights: $(cat "$work/heights.txt")"
import sys
lines = open(sys.argv[1]).read().splitlines()
names = lines[3].split("\t")
rows = [l.split("\t") for l in lines[6:] if l]
def heights(name):  # OpenSim axes: Y up
    c = names.index(name)
    return sorted(float(r[c + 1]) for r in rows if r[c])
foot = heights("FOOT_LEFT")[len(rows) // 20]  # 5th percentile: the foot on the floor
pelvis = heights("PELVIS")[len(rows) // 2]
print(f"FOOT_LEFT 5th percentile {foot:.0f} mm (body model: 35-40), PELVIS median {pelvis:.0f} mm")
sys.exit(0 if 0 <= foot <= 70 and 800 <= pelvis <= 1000 else 1)
PY
expect_error "bad --depth-offsets" "depth-offsets" "$kinmocap" calibrate "$work"/walk/device*.kmbs --depth-offsets maybe --out "$work/w2.json"

expect_ok "fuse" "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --out "$work/fused"
for f in fused.jsonl fused.csv angles.csv projections.csv sync_report.json options.json quality.txt quality.json; do
  [ -s "$work/fused/$f" ] && pass "fuse wrote $f" || fail "fuse wrote $f"
done
grep -q "bone-length CV" "$work/fused/quality.txt" && pass "fuse reports quality without truth" || fail "quality report"
expect_ok "angles" "$kinmocap" -q angles "$work/fused/fused.jsonl" --out "$work/angles.csv"
head -1 "$work/angles.csv" | grep -q "A_right_elbow" && pass "angles header" || fail "angles header"
expect_ok "export bvh" "$kinmocap" -q export "$work/fused/fused.jsonl" --format bvh --out "$work/export/take.bvh"
head -2 "$work/export/take.bvh" | grep -q "ROOT PELVIS" && pass "export bvh: hierarchy rooted at the pelvis" \
  || fail "export bvh: hierarchy rooted at the pelvis"
grep -q "fixed bones move the joints by" "$work/out.txt" && pass "export bvh reports the fixed-bone residual" \
  || fail "export bvh reports the fixed-bone residual"
[ "$(grep -c '^JOINT\|^ *JOINT' "$work/export/take.bvh")" -eq 31 ] && pass "export bvh: 31 joints below the root" \
  || fail "export bvh: 31 joints below the root"
expect_ok "export trc" "$kinmocap" -q export "$work/fused/fused.jsonl" --format trc --out "$work/export/take.trc"
sed -n 3p "$work/export/take.trc" | grep -Pq '^30.00\t30.00\t[0-9]+\t32\tmm\t' && pass "export trc header" \
  || fail "export trc header"
# FBX through Blender's exporter, read back by Blender's FBX importer: 32 SDK bones, every frame, and the root
# where the TRC of the same stream puts the pelvis (Blender's world = (-z, -x, y) of OpenSim's axes, metres).
if command -v blender > /dev/null; then
  expect_ok "export fbx" "$kinmocap" -q export "$work/fused/fused.jsonl" --format fbx --out "$work/export/take.fbx"
  if blender -b --factory-startup --python-exit-code 1 --python "$(dirname "${BASH_SOURCE[0]}")/../../../tests/blender/fbx_check.py" \
    -- "$work/export/take.fbx" "$work/fbx.csv" > "$work/blender.txt" 2>&1; then
    grep -q "fbx_check: 32 bones, $(sed -n 3p "$work/export/take.trc" | cut -f3) frames" "$work/blender.txt" \
      && pass "Blender reads the FBX: 32 bones, every frame" || fail "Blender reads the FBX: $(grep fbx_check "$work/blender.txt")"
    python3 - "$work/export/take.trc" "$work/fbx.csv" > "$work/fbx_compare.txt" << 'PY' \
      && pass "FBX root follows the TRC pelvis ($(cat "$work/fbx_compare.txt"))" || fail "FBX root vs TRC: $(cat "$work/fbx_compare.txt")"
import sys
trc = [line.split("\t") for line in open(sys.argv[1]).read().splitlines()[6:] if line]
fbx = {int(r[0]): tuple(map(float, r[2:5])) for r in (l.split(",") for l in open(sys.argv[2]).read().splitlines()[1:]) if r[1] == "PELVIS"}
worst = 0.0
for row in trc:
    if not row[2]:
        continue
    x, y, z = (float(v) for v in row[2:5])
    b = fbx[int(row[0]) - 1]
    worst = max(worst, max(abs(b[0] * 1000 + z), abs(b[1] * 1000 + x), abs(b[2] * 1000 - y)))
print(f"worst {worst:.3f} mm")
sys.exit(0 if worst < 1.0 else 1)
PY
  else
    fail "Blender imports the FBX: $(tail -1 "$work/blender.txt")"
  fi
elif [ "${CI:-}" = "true" ]; then
  fail "export fbx: blender is not installed (scripts/install-deps installs it)"
else
  echo "skipped - export fbx (no blender)"
fi
expect_ok "export mot" "$kinmocap" -q export "$work/fused/fused.jsonl" --format mot --out "$work/export/take.mot"
sed -n 5,7p "$work/export/take.mot" | tr '\n' '|' | grep -Pq '^inDegrees=yes\|endheader\|time\thip_flexion_left' \
  && pass "export mot header" || fail "export mot header"
expect_error "export: an unknown person" "no such person" "$kinmocap" export "$work/fused/fused.jsonl" --format bvh \
  --person 77 --out "$work/export/none.bvh"
[ ! -e "$work/export/none.bvh" ] && pass "export: nothing written on error" || fail "export: nothing written on error"
expect_error "export: bvh is Y up" "Y up" "$kinmocap" export "$work/fused/fused.jsonl" --format bvh --up z \
  --out "$work/export/z.bvh"
expect_ok "report" "$kinmocap" report "$work/fused" --out "$work/report/take.html"
grep -q "wrote $work/report/take.html: 15 plots" "$work/out.txt" && pass "report prints the plots written" \
  || fail "report prints the plots written"
[ "$(grep -c '<figure class="plot"' "$work/report/take.html")" -eq 15 ] && ! grep -q 'http' "$work/report/take.html" \
  && pass "report: 15 figures, no external reference" || fail "report: 15 figures, no external reference"
grep -q '<td class="value" id="summary-devices">3</td>' "$work/report/take.html" \
  && pass "report: the summary names 3 devices" || fail "report: the summary names 3 devices"
expect_error "report: not a fused folder" "holds no fused.jsonl" "$kinmocap" report "$work/sim" --out "$work/r2.html"
expect_error "report: the page may not replace an input" "is the input" "$kinmocap" report "$work/fused" \
  --out "$work/fused/angles.csv"
mkdir -p "$work/bad-fused" && cp "$work/fused/fused.jsonl" "$work/bad-fused/" \
  && printf 'timestamp_us,person_id,A_right_elbow\n1,0,abc\n' > "$work/bad-fused/angles.csv"
expect_error "report: a damaged angles.csv" "angles.csv:2: column A_right_elbow" "$kinmocap" report "$work/bad-fused" \
  --out "$work/r3.html"
[ ! -e "$work/r2.html" ] && [ ! -e "$work/r3.html" ] && pass "report: nothing written on error" \
  || fail "report: nothing written on error"
expect_ok "eval" "$kinmocap" -q eval --truth "$work/sim/truth" "$work/fused" --streams "${streams[@]}" \
  --calib "$work/calib.json" --out "$work/report.json"
grep -q '"calibration"' "$work/report.json" && pass "eval report" || fail "eval report"

expect_ok "info on a real recording" "$kinmocap" info "$data/pyk4a-recording/recording.mkv"
grep -q "001514394512" "$work/out.txt" && pass "recording serial" || fail "recording serial"

expect_ok "import the real k4abt CSV" "$kinmocap" import "$data/pymocapviewer-azure-vicon/azure_positions.csv" --out "$work/real.kmbs"
expect_ok "info on the import" "$kinmocap" info --json "$work/real.kmbs"
grep -q '"frames": 1105' "$work/out.txt" && pass "imported 1105 frames" || fail "imported 1105 frames"
expect_ok "import with metadata from a recording" "$kinmocap" import "$data/pymocapviewer-azure-vicon/azure_positions.csv" \
  --recording "$data/pyk4a-recording/recording.mkv" --out "$work/real2.kmbs"
expect_ok "info on it" "$kinmocap" info --json "$work/real2.kmbs"
grep -q '"serial": "001514394512"' "$work/out.txt" && grep -q '"has_factory_calibration": true' "$work/out.txt" \
  && pass "recording metadata applied" || fail "recording metadata applied"
printf 'timestamp;body_idx;PELVIS (c)\n1;2;x\n' > "$work/bad.csv"
expect_error "CSV with missing columns" "bad.csv" "$kinmocap" import "$work/bad.csv" --out "$work/bad.kmbs"
[ ! -e "$work/bad.kmbs" ] && pass "no stream written on error" || fail "no stream written on error"

# Bad input: one clear line, non-zero exit, nothing half-written.
expect_error "missing stream file" "does-not-exist" "$kinmocap" info "$work/does-not-exist.kmbs"
head -c 3000 "${streams[1]}" > "$work/truncated.kmbs"
expect_error "truncated stream" "truncated.kmbs" "$kinmocap" calibrate "${streams[0]}" "$work/truncated.kmbs" --out "$work/c2.json"
[ ! -e "$work/c2.json" ] && pass "no calibration written on error" || fail "no calibration written on error"
echo '{"format": "kinmocap-rig-calibration", "devices": [' > "$work/broken.json"
expect_error "corrupt calibration" "broken.json" "$kinmocap" fuse "${streams[@]}" --calib "$work/broken.json" --out "$work/f2"
expect_error "calibration with unknown devices" "not among the given streams\|not in the calibration" \
  "$kinmocap" fuse "${streams[0]}" "${streams[1]}" --calib "$work/calib.json" --out "$work/f3"
touch "$work/a-file"
expect_error "unwritable output folder" "a-file" "$kinmocap" simulate --duration 2 --out "$work/a-file/sub"
echo '{"rig": {"num_devices": 0}}' > "$work/zero.json"
expect_error "scenario with zero devices" "num_devices" "$kinmocap" simulate --scenario "$work/zero.json" --out "$work/s3"
echo '{"durashun_s": 5}' > "$work/unknown.json"
expect_error "scenario with an unknown key" "durashun_s" "$kinmocap" simulate --scenario "$work/unknown.json" --out "$work/s4"
expect_ok "simulate a very short take" "$kinmocap" -q simulate --duration 0.3 --out "$work/short"
expect_error "calibrate with too few joint pairs" "need" "$kinmocap" calibrate "$work"/short/device0_*.kmbs "$work"/short/device1_*.kmbs --out "$work/c3.json"
# bench-accuracy: one scenario, JSON with every figure; fuse with both rules.
expect_ok "bench-accuracy one scenario" "$kinmocap" -q bench-accuracy --small --scenario back_view --json "$work/bench.json"
grep -q '"all_goals_met": true' "$work/bench.json" && grep -q '"name": "kinmocap"' "$work/bench.json" \
  && grep -q "swaps undone per device" "$work/out.txt" && pass "bench-accuracy JSON and table" || fail "bench-accuracy JSON and table"
expect_ok "bench-accuracy --list" "$kinmocap" bench-accuracy --list
grep -q "^crossing:" "$work/out.txt" && pass "bench-accuracy lists the scenarios" || fail "bench-accuracy lists the scenarios"
expect_error "bench-accuracy unknown scenario" "unknown scenario 'nope'" "$kinmocap" bench-accuracy --small --scenario nope
expect_ok "fuse --fusion paper" "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --fusion paper --out "$work/fused_paper"
grep -q '"method": "paper"' "$work/fused_paper/options.json" && pass "paper rule recorded" || fail "paper rule recorded"
expect_ok "fuse --no-filter" "$kinmocap" -q fuse "${streams[@]}" --calib "$work/calib.json" --no-filter --out "$work/fused_raw"
grep -q "flips undone" "$work/out.txt" && pass "kinmocap fuse summary" || fail "kinmocap fuse summary"
expect_error "fuse unknown rule" "fusion" "$kinmocap" fuse "${streams[@]}" --calib "$work/calib.json" --fusion best --out "$work/f9"

# view: serves the fused take (and the device skeletons with the calibration) on loopback; bad input is one line.
expect_ok "view serves the take" "$kinmocap" -q view "$work/fused" "${streams[@]}" --calib "$work/calib.json" \
  --port 0 --stop-after-s 0.5
grep -q "^viewer: http://127.0.0.1:[0-9]*/  (for" "$work/out.txt" && grep -q "^stopped after 0 requests" "$work/out.txt" \
  && pass "view prints its loopback URL and stops" || fail "view prints its loopback URL and stops"
expect_ok "view on all interfaces makes a token" "$kinmocap" -q view "$work/fused" --bind 0.0.0.0 --port 0 \
  --stop-after-s 0.2
grep -Eq "^viewer: http://0.0.0.0:[0-9]+/\?token=[0-9a-f]{32}" "$work/out.txt" && pass "view: exposed only with a token" \
  || fail "view: exposed only with a token"
expect_error "view: streams need the calibration" "need --calib" "$kinmocap" view "$work/fused" "${streams[@]}" \
  --stop-after-s 0.1
expect_error "view: a folder without a fused stream" "has no fused.jsonl" "$kinmocap" view "$work/sim" --stop-after-s 0.1
expect_error "view: a bad bind address" "not an IP address" "$kinmocap" view "$work/fused" --bind nowhere \
  --stop-after-s 0.1

# overlay: the real k4arecorder recording (one colour frame at 800222 us, serial 001514394512) with a fused
# stream made for it from the walk's (its master renamed to the recording's device, one frame at its time).
recording="$data/pyk4a-recording/recording.mkv"
head -n 1 "$work/walk_fused/fused.jsonl" \
  | sed -E 's/"device_serials":\["[^"]*"/"device_serials":["001514394512"/; s/"frame_count":[0-9]+/"frame_count":1/' \
  > "$work/overlay_fused.jsonl"
sed -n 2p "$work/walk_fused/fused.jsonl" | sed -E 's/"timestamp_us":[0-9]+/"timestamp_us":800222/' \
  >> "$work/overlay_fused.jsonl"
expect_ok "overlay" "$kinmocap" -q overlay "$recording" "$work/overlay_fused.jsonl" --out "$work/overlay.mp4"
[ -s "$work/overlay.mp4" ] && grep -q "1 frames, 1280x720 at 5.00 fps" "$work/out.txt" \
  && grep -q "frames with a fused skeleton: 1 of 1 colour frames" "$work/out.txt" \
  && pass "overlay wrote the video, summary" || fail "overlay wrote the video, summary"
expect_ok "overlay --codec mpeg4 --no-distortion" "$kinmocap" -q overlay "$recording" "$work/overlay_fused.jsonl" \
  --codec mpeg4 --no-distortion --out "$work/overlay_mpeg4.mp4"
grep -q "MPEG-4 Part 2" "$work/out.txt" && pass "overlay --codec mpeg4" || fail "overlay --codec mpeg4"
expect_error "overlay of a subordinate without --calib" "give the rig calibration (--calib)" \
  "$kinmocap" overlay "$recording" "$work/walk_fused/fused.jsonl" --out "$work/overlay_sub.mp4"
sed -E 's/"timestamp_us":800222/"timestamp_us":90000000/' "$work/overlay_fused.jsonl" > "$work/overlay_later.jsonl"
expect_error "overlay without a frame in common" "no colour frame of" \
  "$kinmocap" overlay "$recording" "$work/overlay_later.jsonl" --out "$work/overlay_later.mp4"
[ ! -e "$work/overlay_sub.mp4" ] && [ ! -e "$work/overlay_later.mp4" ] && pass "overlay: no video on error" \
  || fail "overlay: no video on error"
echo '{"format": "kinmocap fused stream"' > "$work/overlay_broken.jsonl"
expect_error "overlay of a broken fused stream" "overlay_broken.jsonl" \
  "$kinmocap" overlay "$recording" "$work/overlay_broken.jsonl" --out "$work/overlay_broken.mp4"
expect_error "overlay onto its input" "overlay.mp4" \
  "$kinmocap" overlay "$recording" "$work/overlay_fused.jsonl" --bodies "$work/overlay.mp4" --out "$work/overlay.mp4"
expect_error "overlay --out not .mp4" "name it .mp4" \
  "$kinmocap" overlay "$recording" "$work/overlay_fused.jsonl" --out "$work/overlay.avi"

"$kinmocap" frobnicate > /dev/null 2>&1; rc=$?
[ "$rc" -ne 0 ] && [ "$rc" -lt 128 ] && pass "unknown command exits non-zero" || fail "unknown command"

finish

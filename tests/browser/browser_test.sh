#!/usr/bin/env bash
# The browser viewer and the visual report end to end, on a short two-person take (simulate, calibrate on a
# walk, fuse): the take served by `kinmocap view` and checked in Debian's chromium by web/tests/viewer_test.mjs,
# then `kinmocap report` of it opened from the file by web/tests/report_test.mjs (playwright-core, headless).
#
# Usage: browser_test.sh KINMOCAP WEB_DIR WORK_DIR
# Without chromium or web/node_modules (scripts/install-deps installs both): exits 1 when CI=true, else 77
# (ctest: skipped). Exit 1 on any failed check.
set -uo pipefail
kinmocap="$1" web="$2" work="$3"
prog="browser_test"
chromium="${KINMOCAP_CHROMIUM:-/usr/bin/chromium}"
if [ ! -x "$chromium" ] || [ ! -d "$web/node_modules/playwright-core" ] || ! command -v node > /dev/null; then
  echo "$prog: needs $chromium, node and $web/node_modules (scripts/install-deps)" >&2
  [ "${CI:-}" = "true" ] && exit 1
  exit 77
fi
rm -rf "$work" && mkdir -p "$work"
fail() { echo "not ok - $*"; [ -n "${viewer_pid:-}" ] && kill "$viewer_pid" 2> /dev/null; exit 1; }

"$kinmocap" simulate --preset two_people --duration 4 --out "$work/sim" > "$work/simulate.log" 2>&1 || fail "simulate"
"$kinmocap" simulate --preset calibration_walk --duration 20 --out "$work/walk" > "$work/walk.log" 2>&1 || fail "simulate walk"
"$kinmocap" calibrate "$work/walk" --out "$work/calibration.json" > "$work/calibrate.log" 2>&1 || fail "calibrate"
"$kinmocap" fuse "$work"/sim/*.kmbs --calib "$work/calibration.json" --out "$work/fused" > "$work/fuse.log" 2>&1 \
  || fail "fuse"

"$kinmocap" view "$work/fused" "$work"/sim/*.kmbs --calib "$work/calibration.json" --port 0 --stop-after-s 240 \
  > "$work/view.out" 2> "$work/view.err" &
viewer_pid=$!
url=""
for _ in $(seq 1 600); do
  url="$(grep -o 'http://127\.0\.0\.1:[0-9]*/' "$work/view.out" 2> /dev/null | head -1)"
  [ -n "$url" ] && break
  kill -0 "$viewer_pid" 2> /dev/null || fail "kinmocap view exited: $(cat "$work/view.err")"
  sleep 0.1
done
[ -n "$url" ] || fail "kinmocap view printed no URL"
grep -q "take: 120 frames, 2 people, 3 cameras, device skeletons in 120 frames" "$work/view.out" \
  || fail "view summary: $(cat "$work/view.out")"
echo "ok - kinmocap view serves $url"

(cd "$web" && node tests/viewer_test.mjs "$url" "$work/viewer.png") > "$work/browser.log" 2>&1
status=$?
cat "$work/browser.log"
[ "$status" -eq 0 ] || fail "viewer in chromium (screenshot: $work/viewer.png)"
echo "ok - viewer in chromium (screenshot: $work/viewer.png)"

kill -TERM "$viewer_pid"
wait "$viewer_pid"
status=$?
[ "$status" -eq 0 ] || fail "kinmocap view exit status $status after SIGTERM"
grep -q "^stopped after [0-9]* requests" "$work/view.out" || fail "no 'stopped after' line"
echo "ok - kinmocap view stops cleanly on SIGTERM"

"$kinmocap" report "$work/fused" --out "$work/report.html" > "$work/report.log" 2>&1 || fail "report: $(cat "$work/report.log")"
plots="$(grep -o '<figure class="plot"' "$work/report.html" | wc -l)"
[ "$plots" -eq 15 ] || fail "report: $plots plots, expected 15"
(cd "$web" && node tests/report_test.mjs "$work/report.html" "$work/report.png" 120 3 15) > "$work/report_browser.log" 2>&1
status=$?
cat "$work/report_browser.log"
[ "$status" -eq 0 ] || fail "report in chromium (screenshot: $work/report.png)"
echo "ok - report in chromium (screenshot: $work/report.png)"

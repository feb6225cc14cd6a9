#!/usr/bin/env bash
# `kinmocap devices` against kinmocap's stand-in libk4a (src/kinmocap/device/standin; no hardware):
# Usage: devices_test.sh KINMOCAP STANDIN_LIBK4A
kinmocap="$1"
standin="$2"
source "$(dirname "$0")/cli_lib.sh"
unset KINMOCAP_K4A_STANDIN_DEVICES KINMOCAP_K4A_STANDIN_CABLES KINMOCAP_K4A_STANDIN_OLD_FIRMWARE

expect_ok "devices: a daisy chain of 3" env KINMOCAP_K4A_LIBRARY="$standin" "$kinmocap" devices
grep -q "^3 devices:" "$work/out.txt" && grep -Eq "^  0 +SIM000000000 +MASTER +out +1\.6\.110 +1\.6\.79 " "$work/out.txt" \
  && grep -Eq "^  1 +SIM000000001 +SUBORDINATE +in \+ out " "$work/out.txt" \
  && grep -Eq "^  2 +SIM000000002 +SUBORDINATE +in " "$work/out.txt" && ! grep -q "^warning" "$work/out.txt" \
  && pass "devices: serials, roles from the jacks, firmware" || { fail "devices table"; cat "$work/out.txt"; }
grep -q "^Azure Kinect Sensor SDK: .*libk4a.so.1.4 (kinmocap's stand-in: emulated devices, no hardware)" "$work/out.txt" \
  && pass "devices names the library it loaded, and that it is the stand-in" || fail "devices names the stand-in"
expect_ok "devices --json" env KINMOCAP_K4A_LIBRARY="$standin" "$kinmocap" devices --json
python3 -c '
import json, sys
d = json.load(open(sys.argv[1]))
assert [x["role"] for x in d["devices"]] == ["MASTER", "SUBORDINATE", "SUBORDINATE"], d
assert d["devices"][1]["sync_in"] and d["devices"][1]["sync_out"] and d["warnings"] == []
' "$work/out.txt" && pass "devices --json" || fail "devices --json"
expect_ok "devices: no cables, old firmware" env KINMOCAP_K4A_LIBRARY="$standin" KINMOCAP_K4A_STANDIN_CABLES=none \
  KINMOCAP_K4A_STANDIN_OLD_FIRMWARE=2 "$kinmocap" devices
[ "$(grep -c " STANDALONE " "$work/out.txt")" -eq 3 ] && grep -q "^warning: firmware differs: .*SIM000000002 has 1.6.108" \
  "$work/out.txt" && pass "devices: standalone without cables; a firmware mismatch is a warning" \
  || { fail "devices: standalone, firmware warning"; cat "$work/out.txt"; }
expect_ok "devices: none connected" env KINMOCAP_K4A_LIBRARY="$standin" KINMOCAP_K4A_STANDIN_DEVICES=0 "$kinmocap" devices
grep -q "^no device connected" "$work/out.txt" && pass "devices: says when none is connected" \
  || fail "devices: says when none is connected"
expect_error "devices: the SDK missing" "cannot load the Azure Kinect Sensor SDK '/nonexistent/libk4a.so.1.4'.*KINMOCAP_K4A_LIBRARY" \
  env KINMOCAP_K4A_LIBRARY=/nonexistent/libk4a.so.1.4 "$kinmocap" devices
if ! ldconfig -p 2> /dev/null | grep -q "libk4a.so.1.4 "; then
  expect_error "devices: no SDK installed" "cannot load the Azure Kinect Sensor SDK 'libk4a.so.1.4'" \
    env -u KINMOCAP_K4A_LIBRARY "$kinmocap" devices
fi
finish

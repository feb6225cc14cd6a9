#!/usr/bin/env bash
# Blender as the independent reader of kinmocap's BVH files (and of their FBX round trip).
#
# Usage:
#   bvh_blender_test.sh --bvh FILE (--bvh-dump BVH_DUMP | --reference REF.csv) --max-mm MM
#                       [--max-rms-mm MM] [--mm-per-unit U] [--fbx-max-mm MM] [--work DIR]
#   --bvh FILE        the BVH to check
#   --bvh-dump BIN    kinmocap's side from the file itself: BIN (tests/blender/bvh_dump.cc, kinmocap's reader and
#                     forward kinematics) writes the reference CSV (ctest blender/cmu_bvh)
#   --reference CSV   kinmocap's side given: e.g. the positions the BVH writer wrote FILE from (layout: the top
#                     of compare_positions.py); CMake: kinmocap_add_blender_bvh_test in this folder
#   --max-mm MM       largest allowed distance, Blender's BVH import vs the reference, mm
#   --max-rms-mm MM   largest allowed RMS distance over all frames and joints, the same pair (default: no limit)
#   --mm-per-unit U   mm per BVH length unit (CMU: 56.444, sim/bvh_motion.h; a BVH in mm: 1; default 1)
#   --fbx-max-mm MM   largest allowed distance, Blender's FBX round trip vs its BVH import, mm (default 0.2)
#   --work DIR        where the CSVs and the FBX go (kept for inspection; default: a temporary folder)
#
# Steps: Blender imports FILE (bvh_positions.py: every frame and joint, End Sites included, in the file's own
# axes and units), exports it as FBX and imports that again; compare_positions.py then checks Blender's BVH
# import against the reference and the FBX round trip against the BVH import.
#
# Without `blender` on PATH (scripts/install-deps installs it): exits 1 when CI=true (CI must run this check),
# else 77, which ctest reports as skipped (SKIP_RETURN_CODE 77). Exit 1 on any failed check or error.
set -uo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
prog="bvh_blender_test"

bvh="" bvh_dump="" reference="" max_mm="" max_rms_mm=inf mm_per_unit=1 fbx_max_mm=0.2 work=""
while [ $# -gt 0 ]; do
  case "$1" in
    --bvh | --bvh-dump | --reference | --max-mm | --max-rms-mm | --mm-per-unit | --fbx-max-mm | --work)
      [ $# -ge 2 ] || { echo "$prog: error: $1 needs a value" >&2; exit 1; }
      case "$1" in
        --bvh) bvh="$2" ;;
        --bvh-dump) bvh_dump="$2" ;;
        --reference) reference="$2" ;;
        --max-mm) max_mm="$2" ;;
        --max-rms-mm) max_rms_mm="$2" ;;
        --mm-per-unit) mm_per_unit="$2" ;;
        --fbx-max-mm) fbx_max_mm="$2" ;;
        --work) work="$2" ;;
      esac
      shift 2 ;;
    *) echo "$prog: error: unknown argument '$1' (see the top of $0)" >&2; exit 1 ;;
  esac
done
[ -n "$bvh" ] && [ -n "$max_mm" ] || { echo "$prog: error: --bvh and --max-mm are required" >&2; exit 1; }
if { [ -n "$bvh_dump" ] && [ -n "$reference" ]; } || { [ -z "$bvh_dump" ] && [ -z "$reference" ]; }; then
  echo "$prog: error: give exactly one of --bvh-dump and --reference" >&2
  exit 1
fi
[ -f "$bvh" ] || { echo "$prog: error: $bvh: no such file" >&2; exit 1; }
[ -z "$reference" ] || [ -f "$reference" ] || { echo "$prog: error: $reference: no such file" >&2; exit 1; }

if ! command -v blender > /dev/null; then
  if [ "${CI:-}" = "true" ]; then
    echo "$prog: error: blender is not installed, and CI=true requires this check (run scripts/install-deps)" >&2
    exit 1
  fi
  echo "$prog: skipped: blender is not installed (scripts/install-deps installs it; under CI=true this fails)"
  exit 77
fi

if [ -z "$work" ]; then
  work="$(mktemp -d)"
  trap 'rm -rf "$work"' EXIT
else
  rm -rf "$work" && mkdir -p "$work" || { echo "$prog: error: cannot make $work" >&2; exit 1; }
fi

failures=0
pass() { echo "ok - $1"; }
fail() {
  echo "not ok - $1"
  failures=$((failures + 1))
}

if [ -n "$bvh_dump" ]; then
  reference="$work/kinmocap.csv"
  if "$bvh_dump" "$bvh" "$reference" > "$work/bvh_dump.log" 2>&1; then
    pass "kinmocap reads $(basename "$bvh")"
  else
    fail "kinmocap reads $(basename "$bvh"): $(tail -1 "$work/bvh_dump.log")"
  fi
fi

start=$(date +%s.%N)
if blender -b --factory-startup --python-exit-code 1 --python "$here/bvh_positions.py" -- "$bvh" \
  "$work/blender_bvh.csv" --fbx "$work/roundtrip.fbx" --fbx-positions "$work/blender_fbx.csv" \
  > "$work/blender.log" 2>&1; then
  pass "Blender imports $(basename "$bvh"), exports and re-imports FBX ($(awk -v s="$start" -v e="$(date +%s.%N)" \
    'BEGIN { printf "%.1f", e - s }') s)"
else
  fail "Blender: $(grep -m1 'bvh_positions: error' "$work/blender.log" || tail -1 "$work/blender.log")"
fi

compare() {  # compare NAME REF OTHER MAX_MM MAX_RMS_MM
  if python3 "$here/compare_positions.py" "$2" "$3" --mm-per-unit "$mm_per_unit" --max-mm "$4" \
    --max-rms-mm "$5" > "$work/$1.txt" 2>&1; then
    pass "$(tail -1 "$work/$1.txt")"
  else
    sed -n 1,12p "$work/$1.txt"
    fail "$(tail -1 "$work/$1.txt")"
  fi
}
if [ "$failures" -eq 0 ]; then
  compare kinmocap_vs_blender "$reference" "$work/blender_bvh.csv" "$max_mm" "$max_rms_mm"
  compare fbx_vs_bvh "$work/blender_bvh.csv" "$work/blender_fbx.csv" "$fbx_max_mm" inf
fi

if [ "$failures" -gt 0 ]; then
  echo "$prog: $failures check(s) failed (outputs in $work)"
  exit 1
fi
echo "$prog: all checks passed"

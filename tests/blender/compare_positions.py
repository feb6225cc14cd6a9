#!/usr/bin/env python3
"""Compares two joint-position CSVs frame by frame and joint by joint (Python 3 standard library only).

  python3 compare_positions.py REFERENCE.csv OTHER.csv --mm-per-unit 56.444 --max-mm 0.01 [--max-rms-mm R]
      [--ignore-end-sites] [--quiet]

CSV layout (written by tests/blender/bvh_positions.py for Blender's readers and by tests/blender/bvh_dump for
kinmocap's):
  - a header line "frame,joint,x,y,z", then one row per frame and joint;
  - frame: the 0-based BVH frame (the file's first frame row is 0), as a decimal integer;
  - joint: the BVH joint name as in the file (names with spaces joined by '_', as Blender does); the End Site
    of joint J is the row "J/EndSite";
  - x, y, z: the world position in the BVH file's own axes and length units (no axis change, no scale),
    decimal numbers.
  Rows may come in any order; a (frame, joint) pair may appear once.

Both files must hold the same frames and the same joints (--ignore-end-sites compares joints only). The error
of a (frame, joint) is the distance of the two positions, times --mm-per-unit. Prints max / RMS in mm per
joint (worst first) and overall, and exits 1 when the overall max exceeds --max-mm (or the RMS --max-rms-mm),
2 on bad input (one line on stderr).
"""

import argparse
import csv
import math
import sys

PROG = "compare_positions"


class BadInput(Exception):
    pass


def read_positions(path, ignore_end_sites):
    positions = {}
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header != ["frame", "joint", "x", "y", "z"]:
                raise BadInput(f"{path}: header is {header}, expected frame,joint,x,y,z")
            for line_no, row in enumerate(reader, start=2):
                if not row:
                    continue
                if len(row) != 5:
                    raise BadInput(f"{path}:{line_no}: {len(row)} fields, expected 5")
                try:
                    frame = int(row[0])
                    xyz = tuple(float(v) for v in row[2:])
                except ValueError as e:
                    raise BadInput(f"{path}:{line_no}: {e}") from None
                if not all(math.isfinite(v) for v in xyz):
                    raise BadInput(f"{path}:{line_no}: non-finite position")
                if ignore_end_sites and row[1].endswith("/EndSite"):
                    continue
                key = (frame, row[1])
                if key in positions:
                    raise BadInput(f"{path}:{line_no}: frame {frame} joint '{row[1]}' appears twice")
                positions[key] = xyz
    except OSError as e:
        raise BadInput(f"{path}: {e.strerror}") from None
    if not positions:
        raise BadInput(f"{path}: no positions")
    return positions


def describe_missing(keys, path):
    frames = sorted({f for f, _ in keys})
    joints = sorted({j for _, j in keys})
    return (f"{len(keys)} (frame, joint) pairs only in {path}: frames {frames[0]}..{frames[-1]}, joints "
            f"{', '.join(joints[:5])}{' ...' if len(joints) > 5 else ''}")


def main():
    parser = argparse.ArgumentParser(prog=PROG, description="Compares two joint-position CSVs.")
    parser.add_argument("reference")
    parser.add_argument("other")
    parser.add_argument("--mm-per-unit", type=float, required=True,
                        help="millimetres per CSV length unit (CMU BVH: 56.444)")
    parser.add_argument("--max-mm", type=float, required=True, help="largest allowed error, mm")
    parser.add_argument("--max-rms-mm", type=float, default=math.inf, help="largest allowed overall RMS, mm")
    parser.add_argument("--ignore-end-sites", action="store_true", help="compare joints only")
    parser.add_argument("--quiet", action="store_true", help="print the overall line only")
    args = parser.parse_args()
    if not (args.mm_per_unit > 0 and math.isfinite(args.mm_per_unit)):
        raise BadInput("--mm-per-unit must be positive")

    ref = read_positions(args.reference, args.ignore_end_sites)
    other = read_positions(args.other, args.ignore_end_sites)
    if ref.keys() != other.keys():
        only_ref, only_other = ref.keys() - other.keys(), other.keys() - ref.keys()
        parts = [describe_missing(k, p) for k, p in ((only_ref, args.reference), (only_other, args.other)) if k]
        raise BadInput("; ".join(parts))

    per_joint = {}  # joint -> [max_mm, sum of squares, count, frame of max]
    for key, a in ref.items():
        err = math.dist(a, other[key]) * args.mm_per_unit
        stats = per_joint.setdefault(key[1], [0.0, 0.0, 0, key[0]])
        if err > stats[0]:
            stats[0], stats[3] = err, key[0]
        stats[1] += err * err
        stats[2] += 1

    worst = max(per_joint.items(), key=lambda item: item[1][0])
    total_sq = sum(s[1] for s in per_joint.values())
    count = sum(s[2] for s in per_joint.values())
    overall_max, overall_rms = worst[1][0], math.sqrt(total_sq / count)
    if not args.quiet:
        print(f"{'joint':<24} {'max mm':>12} {'rms mm':>12}  frame of max")
        for joint, s in sorted(per_joint.items(), key=lambda item: -item[1][0]):
            print(f"{joint:<24} {s[0]:12.6f} {math.sqrt(s[1] / s[2]):12.6f}  {s[3]}")
    frames = len({f for f, _ in ref})
    verdict = "ok" if overall_max <= args.max_mm and overall_rms <= args.max_rms_mm else "FAIL"
    print(f"{PROG}: {verdict}: {args.other} vs {args.reference}: "
          f"{len(per_joint)} points (joints, End Sites) x {frames} frames, "
          f"max {overall_max:.6f} mm ({worst[0]}, frame {worst[1][3]}), RMS {overall_rms:.6f} mm "
          f"(limits: max {args.max_mm:g} mm, RMS {args.max_rms_mm:g} mm)")
    return 0 if verdict == "ok" else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BadInput as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        sys.exit(2)

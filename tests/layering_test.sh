#!/usr/bin/env bash
# Usage: layering_test.sh SOURCE_DIR
# The library's layering (docs/architecture.md): every #include "kinmocap/<module>/..." in src/kinmocap/<M>/
# names M itself or a module M may depend on. The algorithm modules (sync, calib, fusion, filter,
# kinematics) are peers: each depends on model/ and the layers below it, never on another peer — except
# filter, the stage after fusion, which reuses fusion's bone-length model (fusion/bone_length.h).
set -uo pipefail
src="$1/src/kinmocap"
base="util skeleton camera model"
peers="sync calib fusion filter kinematics"
declare -A allowed=(
  [util]=""
  [skeleton]="util"
  [camera]="util skeleton"
  [model]="util skeleton camera"
  [device]="$base"
  [sim]="$base"
  [sync]="$base" [calib]="$base" [fusion]="$base" [filter]="$base fusion" [kinematics]="$base"
  [eval]="$base sim $peers"
  [io]="$base sim $peers eval"
  [net]="$base device sim $peers eval io"
  [sinks]="$base sim $peers eval io net"
  [pipeline]="$base device sim $peers eval io net sinks"
)
failures=0 checked=0
for dir in "$src"/*/; do
  module=$(basename "$dir")
  if [ -z "${allowed[$module]+set}" ]; then
    echo "not ok - module '$module' is not in the layering table of $0 (add it, and to docs/architecture.md)"
    failures=$((failures + 1)); continue
  fi
  while IFS=: read -r file line used; do
    checked=$((checked + 1))
    [ "$used" = "$module" ] && continue
    case " ${allowed[$module]} " in
      *" $used "*) ;;
      *) echo "not ok - ${file#"$1"/}:$line: $module includes $used (allowed: ${allowed[$module]:-nothing})"
         failures=$((failures + 1)) ;;
    esac
  done < <(grep -Hno '#include "kinmocap/[a-z_]*/' "$dir"*.h "$dir"*.cc 2> /dev/null \
             | sed -E 's#^([^:]*):([0-9]+):\#include "kinmocap/([a-z_]*)/#\1:\2:\3#')
done
echo "$((checked - failures)) passed, $failures failed"
[ "$failures" -eq 0 ]

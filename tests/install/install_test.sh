#!/usr/bin/env bash
# Installs the built kinmocap tree into a temporary prefix, checks the layout, then builds the consumer
# (consumer/) against the installed copy only, through CMake (find_package(kinmocap), kinmocap::kinmocap)
# and through pkg-config (kinmocap.pc, --static), and runs both builds. Driven by tests/install/CMakeLists.txt,
# which passes the build's settings in the environment:
#   KINMOCAP_BUILD_DIR KINMOCAP_SOURCE_DIR KINMOCAP_WORK_DIR KINMOCAP_CMAKE KINMOCAP_GENERATOR KINMOCAP_CXX
#   KINMOCAP_CXX_LAUNCHER (may be empty) KINMOCAP_SANITIZE_FLAGS (the -fsanitize flags of the build, may be empty)
set -euo pipefail

build_dir=${KINMOCAP_BUILD_DIR:?} source_dir=${KINMOCAP_SOURCE_DIR:?} work=${KINMOCAP_WORK_DIR:?}
cmake=${KINMOCAP_CMAKE:-cmake} generator=${KINMOCAP_GENERATOR:-Ninja} cxx=${KINMOCAP_CXX:-c++}
launcher=${KINMOCAP_CXX_LAUNCHER:-} sanitize=${KINMOCAP_SANITIZE_FLAGS:-}
consumer_src="$source_dir/tests/install/consumer"
prefix="$work/prefix"

fail() { echo "install_test: FAIL: $*" >&2; exit 1; }
step() { echo "== $* ($SECONDS s)"; }
run_logged() {  # LOG COMMAND...: runs COMMAND, output to LOG; prints LOG and fails when it fails
  local log=$1; shift
  if ! "$@" >"$log" 2>&1; then cat "$log" >&2; fail "$* (log $log)"; fi
}

rm -rf "$work"
mkdir -p "$work"

step "cmake --install $build_dir --prefix $prefix"
run_logged "$work/install.log" "$cmake" --install "$build_dir" --prefix "$prefix"

step "installed layout"
for f in bin/kinmocap include/kinmocap/io/body_stream.h include/kinmocap/pipeline/session.h \
         lib/cmake/kinmocap/kinmocapConfig.cmake lib/cmake/kinmocap/kinmocapConfigVersion.cmake \
         lib/cmake/kinmocap/kinmocapTargets.cmake lib/pkgconfig/kinmocap.pc; do
  [[ -f "$prefix/$f" ]] || fail "$f not installed"
done
[[ -x "$prefix/bin/kinmocap" ]] || fail "bin/kinmocap not executable"
# Every public header of every built module, at the same path below include/ as below src/.
expected_headers=$(cd "$source_dir/src" && for m in kinmocap/*/; do
                     [[ -f "$m/CMakeLists.txt" ]] && find "$m" -name '*.h'; done | sed 's#//#/#' | sort)
installed_headers=$(cd "$prefix/include" && find kinmocap -name '*.h' | sort)
[[ "$expected_headers" == "$installed_headers" ]] ||
  fail "installed headers differ from src/kinmocap: $(diff <(echo "$expected_headers") <(echo "$installed_headers") | tr '\n' ' ')"
# The .pc lists exactly the static libraries installed.
pc="$prefix/lib/pkgconfig/kinmocap.pc"
grep -q "^prefix=$prefix\$" "$pc" || fail "kinmocap.pc: prefix is not $prefix: $(grep '^prefix=' "$pc")"
pc_libs=$(sed -n 's/^Libs: //p' "$pc" | tr ' ' '\n' | sed -n 's/^-l//p' | sort)
installed_libs=$(cd "$prefix/lib" && find . -maxdepth 1 -name 'lib*.a' | sed 's#^\./lib##; s/\.a$//' | sort)
[[ -n "$installed_libs" && "$pc_libs" == "$installed_libs" ]] ||
  fail "kinmocap.pc Libs ($(tr '\n' ' ' <<<"$pc_libs")) differ from lib/ ($(tr '\n' ' ' <<<"$installed_libs"))"
# Nothing installed may point back into the source or build tree (the prefix itself lies in the build tree).
for f in "$prefix"/lib/cmake/kinmocap/*.cmake "$pc"; do
  if sed "s#$prefix##g" "$f" | grep -F -e "$source_dir" -e "$build_dir"; then
    fail "$f names the source or build tree"
  fi
done
"$prefix/bin/kinmocap" --help >/dev/null || fail "bin/kinmocap --help"

compile_launcher=()
[[ -n "$launcher" ]] && compile_launcher=("$launcher")

step "consumer through find_package(kinmocap)"
cmake_build="$work/cmake-build"
run_logged "$work/cmake-configure.log" "$cmake" -S "$consumer_src" -B "$cmake_build" -G "$generator" \
  -DCMAKE_BUILD_TYPE= -DCMAKE_CXX_FLAGS=-O0 -DCMAKE_CXX_COMPILER="$cxx" \
  ${launcher:+-DCMAKE_CXX_COMPILER_LAUNCHER="$launcher"} -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF -DCMAKE_EXPORT_COMPILE_COMMANDS=ON
grep -q "^kinmocap_DIR:PATH=$prefix/lib/cmake/kinmocap\$" "$cmake_build/CMakeCache.txt" ||
  fail "find_package(kinmocap) did not find $prefix: $(grep '^kinmocap_DIR' "$cmake_build/CMakeCache.txt")"
run_logged "$work/cmake-build.log" "$cmake" --build "$cmake_build"
if grep -F -e "$source_dir/src" "$cmake_build/compile_commands.json"; then
  fail "the consumer was compiled with kinmocap's source tree on its include path"
fi
if [[ -n "$sanitize" ]] && ! grep -q -e "-fsanitize=address\|-fsanitize=undefined" "$cmake_build/compile_commands.json"; then
  fail "kinmocap::kinmocap did not bring the sanitizer flags ($sanitize)"
fi
"$cmake_build/consumer" "$work/run-cmake" || fail "consumer (CMake build) exited $?"

step "consumer through pkg-config --static kinmocap"
export PKG_CONFIG_PATH="$prefix/lib/pkgconfig${PKG_CONFIG_PATH:+:$PKG_CONFIG_PATH}"
pkg-config --exists --print-errors kinmocap || fail "pkg-config does not find kinmocap"
cflags=$(pkg-config --cflags --static kinmocap)
libs=$(pkg-config --libs --static kinmocap)
[[ " $cflags " == *" -I$prefix/include "* ]] || fail "pkg-config --cflags kinmocap lacks -I$prefix/include: $cflags"
echo "cflags: $cflags" >"$work/pkg-config.log"
echo "libs: $libs" >>"$work/pkg-config.log"
pc_build="$work/pkg-config-build"
mkdir -p "$pc_build"
# shellcheck disable=SC2086  # flags are word lists
run_logged "$pc_build/compile.log" "${compile_launcher[@]}" "$cxx" -std=c++20 -O0 $sanitize $cflags \
  -c "$consumer_src/consumer.cc" -o "$pc_build/consumer.o"
# shellcheck disable=SC2086
run_logged "$pc_build/link.log" "$cxx" $sanitize "$pc_build/consumer.o" $libs -o "$pc_build/consumer"
"$pc_build/consumer" "$work/run-pkg-config" || fail "consumer (pkg-config build) exited $?"

rm -rf "$prefix"  # 300 MB with debug info; kept when a step fails
step "PASS"

# Shared by the CLI test scripts (sourced): a scratch folder, counters and the checks.
# Needs $kinmocap set before sourcing. Every check prints "ok - ..." or "not ok - ...";
# finish prints the counts and returns non-zero if any check failed.
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
failures=0
passes=0

pass() { echo "ok - $1"; passes=$((passes + 1)); }
fail() { echo "not ok - $1"; failures=$((failures + 1)); }

# expect_ok NAME CMD...: exit 0
expect_ok() {
  local name="$1"; shift
  if "$@" > "$work/out.txt" 2> "$work/err.txt"; then pass "$name"; else fail "$name (exit $?)"; cat "$work/err.txt"; fi
}
# expect_error NAME PATTERN CMD...: non-zero exit, exactly one 'kinmocap: error:' line matching PATTERN, no crash
expect_error() {
  local name="$1" pattern="$2"; shift 2
  "$@" > "$work/out.txt" 2> "$work/err.txt"
  local rc=$?
  local lines
  lines=$(grep -c "^kinmocap: error:" "$work/err.txt")
  if [ "$rc" -ne 0 ] && [ "$rc" -lt 128 ] && [ "$lines" -eq 1 ] && grep -q -- "$pattern" "$work/err.txt"; then
    pass "$name"
  else
    fail "$name (exit $rc, $lines error lines)"; cat "$work/err.txt"
  fi
}

finish() {
  echo "$passes passed, $failures failed"
  [ "$failures" -eq 0 ]
}

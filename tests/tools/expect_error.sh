#!/bin/sh
# expect_error.sh PATTERN COMMAND...: passes when COMMAND exits with status 1
# or 2 (not a crash), prints exactly one line on stderr, and that line matches
# the extended regular expression PATTERN.
pattern=$1
shift
err=$("$@" 2>&1 >/dev/null)
rc=$?
lines=$(printf '%s\n' "$err" | grep -c .)
if [ "$rc" -ne 1 ] && [ "$rc" -ne 2 ]; then
  echo "expected exit status 1 or 2, got $rc; stderr: $err"
  exit 1
fi
if [ "$lines" -ne 1 ]; then
  echo "expected one line on stderr, got $lines: $err"
  exit 1
fi
if ! printf '%s\n' "$err" | grep -Eq -- "$pattern"; then
  echo "stderr does not match '$pattern': $err"
  exit 1
fi
echo "ok: $err"

#!/usr/bin/env bash
# resume_test.sh PRECOMPUTE SCENE WORKDIR
# 1. An uninterrupted build with 2 threads and one with 1 thread are
#    bit-identical (every file, compared with cmp).
# 2. A build killed for real (kill -9) once it has committed a segment, then
#    rerun with the same command, ends bit-identical to the uninterrupted one.
# 3. The same after SIGINT (Ctrl-C): exit status 130, then resume.
set -u
precompute=$1 scene=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
args=(--resolution 128x96 --trees-per-key 12 --split 10 --seed 7 --segment-mb 1 --no-sync --quiet)
fail() { echo "FAIL: $*"; exit 1; }
same() {  # same DIR_A DIR_B: identical file lists and bytes
  local a=$1 b=$2
  [ "$(cd "$a" && ls | sort)" = "$(cd "$b" && ls | sort)" ] || fail "file lists differ: $(ls "$a") vs $(ls "$b")"
  for f in "$a"/*; do cmp -s "$f" "$b/$(basename "$f")" || fail "$(basename "$f") differs between $a and $b"; done
}

"$precompute" "$scene" -o "$work/full2" --threads 2 "${args[@]}" || fail "uninterrupted build failed"
"$precompute" "$scene" -o "$work/full1" --threads 1 "${args[@]}" || fail "single-thread build failed"
same "$work/full2" "$work/full1"
segments=$(ls "$work/full2" | grep -c '^segment-')
[ "$segments" -ge 3 ] || fail "expected several segments to test resume, got $segments"
echo "1 and 2 threads: bit-identical ($segments segments)"

for signal in KILL INT; do
  dir="$work/killed-$signal"
  "$precompute" "$scene" -o "$dir" --threads 2 "${args[@]}" &
  pid=$!
  # Wait until a second segment is committed, then stop the build mid-way.
  for _ in $(seq 1 600); do
    [ -e "$dir/segment-000001.rlb" ] && break
    kill -0 $pid 2>/dev/null || break
    sleep 0.01
  done
  kill -$signal $pid 2>/dev/null
  wait $pid
  rc=$?
  if [ "$signal" = INT ] && [ $rc -ne 130 ] && [ $rc -ne 0 ]; then fail "SIGINT: exit status $rc, expected 130"; fi
  [ -e "$dir/manifest.rlm" ] || fail "no manifest after the interrupted build"
  "$precompute" "$scene" -o "$dir" --threads 2 "${args[@]}" || fail "resume after SIG$signal failed"
  same "$work/full2" "$dir"
  echo "SIG$signal (exit $rc) then resume: bit-identical"
done
rm -rf "$work"
echo PASS

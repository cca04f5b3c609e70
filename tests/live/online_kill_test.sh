#!/usr/bin/env bash
# online_kill_test.sh BIN_DIR CACHE WORK: relume-player --online --window
# killed with kill -9 while its trees are written behind the frames leaves a
# cache that relume-inspect verify passes and relume-player plays; a second
# --online run finishes an interrupted layer first and ends with a complete
# cache that holds every position's key.
set -u
bin=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
cp -r "$src" "$work/cache"
# 60 positions on a circle below the ceiling, farther apart than 1 % of the
# diagonal: one new key a frame.
awk 'BEGIN { for (i = 0; i < 60; ++i) { a = 6.2831853 * i / 60;
  printf "%.5f,1.35,%.5f\n", 1 + 0.5 * cos(a), 1 + 0.5 * sin(a) } }' > "$work/circle.csv"
keys() { "$bin/relume-inspect" "$work/cache" info | sed -n 's/^keys *\([0-9]*\).*/\1/p'; }
before=$(keys)
"$bin/relume-player" "$work/cache" --trajectory "$work/circle.csv" --online --window 16 \
  --online-trees 12 -o "$work/f/f_%04d.exr" --quiet > "$work/run1.log" 2>&1 &
pid=$!
# Once some layers are committed, kill it at an instant of its own.
for _ in $(seq 1 400); do
  [ "$(keys)" -gt "$before" ] 2>/dev/null && break
  kill -0 $pid 2>/dev/null || break
  sleep 0.01
done
sleep 0.2
kill -9 $pid 2>/dev/null
wait $pid 2>/dev/null
"$bin/relume-inspect" "$work/cache" verify > /dev/null || fail "the cache does not verify after kill -9"
"$bin/relume-player" "$work/cache" -o "$work/after.exr" --light "pos=1,1.5,1" --quiet 2> "$work/play.log" ||
  fail "relume-player cannot play the cache after kill -9: $(cat "$work/play.log")"
killed=$(keys)
[ "$killed" -gt "$before" ] || fail "no layer was committed before the kill ($killed keys)"
echo "killed: the cache verifies and plays, $((killed - before)) keys written"
# The same session again: positions already keys are played, the rest shot.
"$bin/relume-player" "$work/cache" --trajectory "$work/circle.csv" --online --window 16 \
  --online-trees 12 -o "$work/g/f_%04d.exr" > "$work/run2.log" 2>&1 || fail "the second run: $(tail -3 "$work/run2.log")"
"$bin/relume-inspect" "$work/cache" verify > /dev/null || fail "the cache does not verify after the second run"
"$bin/relume-inspect" "$work/cache" info | grep -q "^tiles .*: complete$" || fail "the cache is not complete"
[ "$(keys)" -eq $((before + 60)) ] || fail "expected every position's key: $(keys) keys, $before before"
echo "the second run completes the cache ($(keys) keys)"
echo PASS

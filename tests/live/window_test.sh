#!/usr/bin/env bash
# window_test.sh BIN_DIR CACHE WORK: relume-player --online --window.
# 1. --window 1 on the keys' own frames is the paper's no-reuse baseline: each
#    frame weights only its key's trees, balanced over that key alone, which
#    is W = I / (n pl): the frames equal --no-reuse's to float rounding
#    (relative RMSE of every layer under 1e-5).
# 2. A window of every key is the full combine (the same sums in another key
#    order): equal to plain playback to float rounding.
#    A window of 4 keys is neither.
# 3. A light between the keys gets its own key (shot once), then the window
#    moves on: the cache verifies and has one more layer.
set -u
bin=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
cp -r "$src" "$work/cache"
pl="$bin/relume-player"
worst() {  # worst relative MSE over every layer and frame of A against B
  "$bin/relume-compare" "$1" "$2" --json --epsilon 1e-6 |
    jq '[.. | objects | select(has("relativeMse")) | .relativeMse] | max'
}
"$pl" "$work/cache" --no-reuse --frames 1:4 -o "$work/noreuse_%02d.exr" --quiet || fail "--no-reuse"
"$pl" "$work/cache" --online --window 1 --frames 1:4 -o "$work/w1_%02d.exr" --quiet || fail "--window 1"
w=$(worst "$work/w1_%02d.exr" "$work/noreuse_%02d.exr")
awk -v w="$w" 'BEGIN { exit !(w < 1e-10) }' || fail "--window 1 is not the no-reuse baseline: relative MSE $w"
echo "--window 1 = --no-reuse (worst relative MSE $w)"

keys=$("$bin/relume-inspect" "$work/cache" info | sed -n 's/^keys *\([0-9]*\).*/\1/p')
"$pl" "$work/cache" -o "$work/all_%02d.exr" --quiet || fail "plain playback"
"$pl" "$work/cache" --online --window "$keys" -o "$work/wall_%02d.exr" --quiet || fail "--window $keys"
# The window grows frame by frame: only the last frame holds every key.
w=$(worst "$work/wall_$(printf %02d "$keys").exr" "$work/all_$(printf %02d "$keys").exr")
awk -v w="$w" 'BEGIN { exit !(w < 1e-10) }' || fail "a window of all $keys keys is not the full combine: relative MSE $w"
echo "--window $keys at the last frame = the full combine (relative MSE $w)"
# And a window between the two is neither: it reuses, but not every key.
"$pl" "$work/cache" --online --window 4 --frames 1:8 -o "$work/w4_%02d.exr" --quiet || fail "--window 4"
w=$(worst "$work/w4_08.exr" "$work/all_08.exr")
awk -v w="$w" 'BEGIN { exit !(w > 1e-6) }' || fail "--window 4 gives the full combine (relative MSE $w)"
echo "--window 4 differs from the full combine"

echo '{"frames": [{"pos": [1.0, 1.3, 1.0]}, {"pos": [1.0, 1.3, 1.0]}]}' > "$work/between.json"
out=$("$pl" "$work/cache" --online --window 4 --online-trees 8 --trajectory "$work/between.json" \
  -o "$work/b_%02d.exr" 2>&1) || fail "a light between the keys: $out"
"$bin/relume-inspect" "$work/cache" verify > /dev/null || fail "the cache does not verify after --window growth"
[ "$("$bin/relume-inspect" "$work/cache" info | grep -c '^layer ')" -eq 2 ] || fail "expected one new layer (the position shot once)"
echo "a light between the keys: shot once, the cache verifies"
echo PASS

#!/usr/bin/env bash
# append_test.sh BIN_DIR SCENE WORKDIR: relume-precompute --append.
# 1. A cache of keys K1 grown by --append with keys K2 plays every frame (the
#    keys' own animation and two other lights, several layers each) exactly
#    like one build of K1 + K2: maximum error 0 in every layer (relume-compare).
# 2. An append killed (kill -9) after it has committed segments leaves a cache
#    that relume-inspect verify passes; the same command then resumes it and
#    the frames are again exactly the one build's.
# 3. What --append refuses, each with one line: another resolution, split or
#    clamp than the cache's, a directory that is not a cache, an incomplete
#    append of other keys.
# 4. The append contract: a cache built with --camera and --albedo grows by an
#    append that gives neither (the cache's camera and albedo) or gives the
#    cache's own --albedo, exactly like one build of all keys; a --camera or
#    --albedo that differs from the cache's is refused, naming both values.
# 5. relume-player --online grows a cache built with --camera and --albedo.
set -u
bin=$1 scene=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
common=(--trees-per-key 12 --no-sync --quiet --segment-mb 1)
cat > "$work/k1.json" <<'EOF'
{"keys": [{"pos": [0.6, 1.5, 0.6]}, {"pos": [1.4, 1.5, 0.6]}, {"pos": [1.0, 1.5, 1.0]}]}
EOF
cat > "$work/k2.json" <<'EOF'
{"keys": [{"pos": [0.6, 1.5, 1.4]}, {"pos": [1.4, 1.45, 1.4]}]}
EOF
cat > "$work/k12.json" <<'EOF'
{"keys": [{"pos": [0.6, 1.5, 0.6]}, {"pos": [1.4, 1.5, 0.6]}, {"pos": [1.0, 1.5, 1.0]},
          {"pos": [0.6, 1.5, 1.4]}, {"pos": [1.4, 1.45, 1.4]}]}
EOF
pre="$bin/relume-precompute"
"$pre" "$scene" -o "$work/one" --keys-json "$work/k12.json" --resolution 256x160 --seed 5 "${common[@]}" \
  || fail "the one build failed"

# shellcheck source=frames_equal.sh
. "$(dirname "$0")/frames_equal.sh"

# 1. Grown by one append.
"$pre" "$scene" -o "$work/grown" --keys-json "$work/k1.json" --resolution 256x160 --seed 5 "${common[@]}" \
  || fail "the first layer failed"
"$pre" "$scene" -o "$work/grown" --keys-json "$work/k2.json" --append "${common[@]}" || fail "--append failed"
"$bin/relume-inspect" "$work/grown" verify > /dev/null || fail "the grown cache does not verify"
"$bin/relume-inspect" "$work/grown" info | grep -q "^layer 1 .*keys 3..4, trees 36..59, tiles 40 of 40" \
  || fail "layer 1 is not keys 3..4 / trees 36..59: $("$bin/relume-inspect" "$work/grown" info | grep '^layer')"
frames_equal "$work/grown" "$work/one" append

# 2. An append killed once it has committed segments, then resumed.
dir="$work/killed"
"$pre" "$scene" -o "$dir" --keys-json "$work/k1.json" --resolution 256x160 --seed 5 "${common[@]}" \
  || fail "the first layer failed (kill)"
before=$(ls "$dir" | grep -c '^segment-.*\.rlb$')
"$pre" "$scene" -o "$dir" --keys-json "$work/k2.json" --append --threads 1 "${common[@]}" &
pid=$!
for _ in $(seq 1 1000); do
  [ "$(ls "$dir" | grep -c '^segment-.*\.rlb$')" -ge $((before + 1)) ] && break
  kill -0 $pid 2>/dev/null || break
  sleep 0.005
done
kill -KILL $pid 2>/dev/null
wait $pid
killed=$?
"$bin/relume-inspect" "$dir" verify > /dev/null || fail "the cache does not verify after kill -9 of the append"
state=$("$bin/relume-inspect" "$dir" info)
if printf '%s\n' "$state" | grep -q "^tiles .*incomplete"; then
  printf '%s\n' "$state" | grep -q "^layer 1 " || fail "an incomplete cache without the appended layer"
  echo "append killed (exit $killed): the cache verifies, layer 1 incomplete"
  err=$("$pre" "$scene" -o "$dir" --keys-json "$work/k1.json" --append "${common[@]}" 2>&1 >/dev/null) \
    && fail "an append of other keys over an incomplete one was accepted"
  printf '%s' "$err" | grep -q "layer 1: is incomplete and is not an append of these keys" \
    || fail "other keys over an incomplete append: '$err'"
  echo "other keys over the incomplete append: refused"
  "$pre" "$scene" -o "$dir" --keys-json "$work/k2.json" --append "${common[@]}" || fail "resuming the append failed"
elif printf '%s\n' "$state" | grep -q "^layer 1 "; then
  echo "the append had committed its last tile when it was killed: nothing to resume"
else
  echo "the append was killed before its first commit: the cache is as it was; appending again"
  "$pre" "$scene" -o "$dir" --keys-json "$work/k2.json" --append "${common[@]}" || fail "the append again failed"
fi
frames_equal "$dir" "$work/one" resumed

# 3. Refusals: one line each, exit status 1 or 2.
refuse() {  # refuse PATTERN ARGS...
  local pattern=$1 err rc
  shift
  err=$("$pre" "$@" 2>&1 >/dev/null)
  rc=$?
  [ $rc -eq 1 ] || [ $rc -eq 2 ] || fail "exit $rc (expected 1 or 2): $*"
  [ "$(printf '%s\n' "$err" | grep -c .)" -eq 1 ] || fail "not one line: $err"
  printf '%s' "$err" | grep -q -- "$pattern" || fail "'$err' does not say '$pattern'"
}
refuse "--resolution: the cache .* was built with 256x160" "$scene" -o "$work/grown" --keys-json "$work/k2.json" --append --resolution 64x64
refuse "--split: the cache .* was built with 10" "$scene" -o "$work/grown" --keys-json "$work/k2.json" --append --split 5
refuse "--clamp: the cache .* was built with" "$scene" -o "$work/grown" --keys-json "$work/k2.json" --append --clamp 0.5
refuse "is not a relume cache to append to" "$scene" -o "$work/nothing" --keys-json "$work/k2.json" --append
refuse "--append: cannot be combined with --force" "$scene" -o "$work/grown" --keys-json "$work/k2.json" --append --force
refuse "--camera: the cache .* was built with eye=" "$scene" -o "$work/grown" --keys-json "$work/k2.json" --append --camera "eye=1,1,4 target=1,1,0 fov=40"

# 4. The cache's camera and albedo, not the command line's.
cam="eye=1.1,1.0,3.6 target=1.0,0.9,1.0 fov=45"
look=(--camera "$cam" --albedo 0.6,0.5,0.4)
"$pre" "$scene" -o "$work/cam-one" --keys-json "$work/k12.json" --resolution 96x64 --seed 3 "${look[@]}" "${common[@]}" \
  || fail "the one build with --camera and --albedo failed"
"$pre" "$scene" -o "$work/cam-grown" --keys-json "$work/k1.json" --resolution 96x64 --seed 3 "${look[@]}" "${common[@]}" \
  || fail "the first layer with --camera and --albedo failed"
cp -r "$work/cam-grown" "$work/cam-grown-albedo"
"$pre" "$scene" -o "$work/cam-grown" --keys-json "$work/k2.json" --append "${common[@]}" \
  || fail "--append to a cache built with --camera and --albedo failed"
"$pre" "$scene" -o "$work/cam-grown-albedo" --keys-json "$work/k2.json" --append --albedo 0.6,0.5,0.4 "${common[@]}" \
  || fail "--append with the cache's own --albedo failed"
frames_equal "$work/cam-grown" "$work/cam-one" camera-append
frames_equal "$work/cam-grown-albedo" "$work/cam-one" camera-append-albedo
refuse "--albedo: the cache .* was built with --albedo 0.6,0.5,0.4, not --albedo 0.5,0.5,0.5; --append keeps a cache's settings" \
  "$scene" -o "$work/cam-grown" --keys-json "$work/k2.json" --append --albedo 0.5,0.5,0.5
refuse "--albedo: the cache .* was built with no --albedo, not --albedo 0.5,0.5,0.5" \
  "$scene" -o "$work/grown" --keys-json "$work/k2.json" --append --albedo 0.5,0.5,0.5
refuse "--camera: the cache .* was built with eye=1.1,1,3.6 .*, not 'eye=1,1,4 target=1,1,0 fov=40'" \
  "$scene" -o "$work/cam-grown" --keys-json "$work/k2.json" --append --camera "eye=1,1,4 target=1,1,0 fov=40"
"$pre" "$scene" -o "$work/cam-grown" --keys-json "$work/k2.json" --append --camera "$cam" --dry-run > /dev/null 2>&1 \
  && fail "--append --dry-run was accepted"

# 5. relume-player --online grows such a cache too: a light away from every key
#    gets its trees through the same append (the cache's camera and albedo).
cp -r "$work/cam-one" "$work/cam-online"
printf '1.0,1.45,1.0\n' > "$work/between.csv"
"$bin/relume-player" "$work/cam-online" --trajectory "$work/between.csv" --online --window 6 \
  --online-trees 2 -o "$work/cam-online.exr" --quiet || fail "--online on a cache built with --camera failed"
[ "$("$bin/relume-inspect" "$work/cam-online" info | grep -c '^layer ')" -eq 2 ] \
  || fail "--online did not grow the cache built with --camera by one layer"
"$bin/relume-inspect" "$work/cam-online" verify > /dev/null || fail "the cache --online grew does not verify"
echo PASS

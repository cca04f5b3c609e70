#!/usr/bin/env bash
# shard_test.sh BIN_DIR SCENE WORKDIR: relume-precompute --shard I/N and relume-merge.
# 1. Three shards, merged (in any order), play every frame (the keys' own
#    animation and two other lights, every layer) exactly like one build with
#    the same settings and seed: maximum error 0 (relume-compare). The merge
#    hard-links the segment files (same inodes) and verifies.
# 2. A shard killed with kill -9 once it has committed a segment is refused by
#    the merge (unfinished), then resumed by its own command: exact again.
#    A finished shard run again is kept (exit 0), as a resubmitted job needs.
# 3. The merged cache grows by --append (segment numbers stay distinct) and
#    verifies; --copy gives the same frames from copies.
# 5. (below) A distributed append merged into the cache it grows.
# 4. Refusals, one line each: a missing shard, a shard twice, another build's
#    shard, a cache that is not a shard, an existing output, bad --shard values,
#    a shard with a flipped bit in a chunk (nothing merged);
#    a shard being written (its lock held); a merge over an interrupted merge's
#    leftovers succeeds.
set -u
bin=$1 scene=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
# shellcheck source=frames_equal.sh
. "$(dirname "$0")/frames_equal.sh"
pre="$bin/relume-precompute" merge="$bin/relume-merge"
build=(--resolution 256x160 --trees-per-key 7 --spp 2 --discontinuity 2 --seed 9 --no-sync --quiet --segment-mb 1)

"$pre" "$scene" -o "$work/one" "${build[@]}" || fail "the one build failed"
for i in 0 1 2; do
  "$pre" "$scene" -o "$work/shard$i" "${build[@]}" --shard $i/3 || fail "shard $i/3 failed"
done
"$merge" "$work/shard2" "$work/shard0" "$work/shard1" -o "$work/merged" --no-sync || fail "the merge failed"
"$bin/relume-inspect" "$work/merged" verify > /dev/null || fail "the merged cache does not verify"
"$bin/relume-inspect" "$work/merged" info | grep -q "^layer 2 " || fail "the merged cache has no layer 2"
seg=$(ls "$work/shard1" | grep '^segment-.*\.rlb$' | head -1)
[ "$(stat -c %i "$work/shard1/$seg")" = "$(stat -c %i "$work/merged/$seg")" ] \
  || fail "$seg was copied, not hard-linked"
frames_equal "$work/merged" "$work/one" merged

# 2. A shard killed with kill -9 after its first commit.
dir="$work/killed1"
"$pre" "$scene" -o "$dir" "${build[@]}" --shard 1/3 --threads 1 &
pid=$!
for _ in $(seq 1 2000); do
  [ "$(ls "$dir" 2>/dev/null | grep -c '^segment-.*\.rlb$')" -ge 1 ] && break
  kill -0 $pid 2>/dev/null || break
  sleep 0.005
done
kill -KILL $pid 2>/dev/null
wait $pid
"$bin/relume-inspect" "$dir" verify > /dev/null || fail "the killed shard does not verify"
if "$bin/relume-inspect" "$dir" info | grep -q "^tiles .*incomplete" &&
   [ "$(ls "$dir" | grep -c '^segment-.*\.rlb$')" -ge 1 ]; then
  err=$("$merge" "$work/shard0" "$dir" "$work/shard2" -o "$work/early" --no-sync 2>&1) \
    && fail "an unfinished shard was merged"
  # A segment file is created before its first tile commits: a kill in
  # between leaves a shard with none built, which the merge refuses too.
  printf '%s' "$err" | grep -qE "the shard is unfinished|the shard has no tile built yet" \
    || fail "unfinished shard: '$err'"
  [ -e "$work/early" ] && fail "a refused merge left $work/early"
  echo "killed shard: verifies, the merge refuses it"
else
  echo "the shard was killed before its first commit or after its last: resuming anyway"
fi
"$pre" "$scene" -o "$dir" "${build[@]}" --shard 1/3 || fail "resuming the killed shard failed"
out=$("$pre" "$scene" -o "$dir" "${build[@]}" --shard 1/3 2>&1) || fail "a finished shard run again failed"
printf '%s' "$out" | grep -q "already complete" || fail "a finished shard run again: '$out'"
"$merge" "$work/shard0" "$dir" "$work/shard2" -o "$work/resumed" --no-sync --quiet || fail "merge after resume"
frames_equal "$work/resumed" "$work/one" resumed

# A shard still being written: its writer holds the shard's lock (flock, as
# relume-precompute does), and the merge refuses it.
flock -o "$work/shard1/.lock" sleep 5 > /dev/null 2>&1 &
holder=$!
for _ in $(seq 1 200); do [ -e "$work/shard1/.lock" ] && break; sleep 0.01; done
sleep 0.2
err=$("$merge" "$work/shard0" "$work/shard1" "$work/shard2" -o "$work/early2" --no-sync 2>&1) \
  && fail "a shard being written was merged"
printf '%s' "$err" | grep -q "in use" || fail "a shard being written: '$err'"
kill $holder 2>/dev/null
wait $holder 2>/dev/null
[ -e "$work/early2" ] && fail "a refused merge left $work/early2"
echo "a shard being written: refused"
# A merge killed before its manifest leaves only its own files (here: a linked
# segment and the lock): the next merge into the same directory clears them.
mkdir -p "$work/interrupted"
ln "$work/shard0/$(ls "$work/shard0" | grep -m1 '^segment-.*\.rlb$')" "$work/interrupted/"
"$merge" "$work/shard0" "$work/shard1" "$work/shard2" -o "$work/interrupted" --no-sync --quiet \
  || fail "a merge over an interrupted merge's leftovers failed"
"$bin/relume-inspect" "$work/interrupted" verify > /dev/null || fail "the merge over leftovers does not verify"

# 3. Growing the merged cache, and --copy.
cat > "$work/more.json" <<'JSON'
{"keys": [{"pos": [0.7, 1.5, 1.3]}, {"pos": [1.3, 1.45, 0.7]}]}
JSON
"$pre" "$scene" -o "$work/resumed" --keys-json "$work/more.json" --append --no-sync --quiet --segment-mb 1 \
  || fail "--append to the merged cache failed"
"$bin/relume-inspect" "$work/resumed" verify > /dev/null || fail "the grown merged cache does not verify"
"$merge" "$work/shard0" "$work/shard1" "$work/shard2" -o "$work/copied" --copy --no-sync --quiet || fail "--copy"
[ "$(stat -c %i "$work/shard1/$seg")" != "$(stat -c %i "$work/copied/$seg")" ] || fail "--copy linked"
frames_equal "$work/copied" "$work/one" copied

# 5. A distributed append: keys K2 added to a cache of K1 as 3 shards
#    (--shard I/3 --append-to CACHE), merged into that cache as 3 new layers:
#    exactly one build of K1 + K2. Merged into another cache: refused.
cat > "$work/k1.json" <<'JSON'
{"keys": [{"pos": [0.6, 1.5, 0.6]}, {"pos": [1.4, 1.5, 0.6]}, {"pos": [1.0, 1.5, 1.0]}]}
JSON
cat > "$work/k2.json" <<'JSON'
{"keys": [{"pos": [0.6, 1.5, 1.4]}, {"pos": [1.4, 1.45, 1.4]}]}
JSON
cat > "$work/k12.json" <<'JSON'
{"keys": [{"pos": [0.6, 1.5, 0.6]}, {"pos": [1.4, 1.5, 0.6]}, {"pos": [1.0, 1.5, 1.0]},
          {"pos": [0.6, 1.5, 1.4]}, {"pos": [1.4, 1.45, 1.4]}]}
JSON
"$pre" "$scene" -o "$work/one12" --keys-json "$work/k12.json" "${build[@]}" || fail "the one build of K1 + K2"
for i in 0 1; do
  "$pre" "$scene" -o "$work/k1-shard$i" --keys-json "$work/k1.json" "${build[@]}" --shard $i/2 || fail "K1 shard $i"
done
"$merge" "$work/k1-shard0" "$work/k1-shard1" -o "$work/grown" --no-sync --quiet || fail "merging K1"
for i in 0 1 2; do
  "$pre" "$scene" -o "$work/k2-shard$i" --keys-json "$work/k2.json" --append-to "$work/grown" \
    --trees-per-key 7 --no-sync --quiet --segment-mb 1 --shard $i/3 || fail "K2 shard $i/3"
done
err=$("$merge" "$work/k2-shard0" "$work/k2-shard1" "$work/k2-shard2" -o "$work/merged" --no-sync 2>&1) \
  && fail "append shards merged into another cache"
printf '%s' "$err" | grep -q "the shards append to another cache" || fail "append into another cache: '$err'"
"$merge" "$work/k2-shard1" "$work/k2-shard0" "$work/k2-shard2" -o "$work/grown" --no-sync --quiet \
  || fail "merging the append into the cache"
"$bin/relume-inspect" "$work/grown" verify > /dev/null || fail "the grown cache does not verify"
"$bin/relume-inspect" "$work/grown" info | grep -q "^layer 4 " || fail "the grown cache has no layer 4"
frames_equal "$work/grown" "$work/one12" appended

# 4. Refusals: one line each, exit status 1 or 2.
refuse() {  # refuse PATTERN PROGRAM ARGS...
  local pattern=$1 err rc
  shift
  err=$("$@" 2>&1 >/dev/null)
  rc=$?
  [ $rc -eq 1 ] || [ $rc -eq 2 ] || fail "exit $rc (expected 1 or 2): $*"
  [ "$(printf '%s\n' "$err" | grep -c .)" -eq 1 ] || fail "not one line: $err"
  printf '%s' "$err" | grep -q -- "$pattern" || fail "'$err' does not say '$pattern'"
}
"$pre" "$scene" -o "$work/other0" "${build[@]}" --split 9 --shard 0/3 || fail "another build's shard"
refuse "shard 1/3 is missing" "$merge" "$work/shard0" "$work/shard2" -o "$work/x1"
refuse "a shard given twice" "$merge" "$work/shard0" "$work/shard1" "$work/shard1" -o "$work/x2"
refuse "another build's shard" "$merge" "$work/other0" "$work/shard1" "$work/shard2" -o "$work/x3"
refuse "is not a shard" "$merge" "$work/one" -o "$work/x4"
refuse "exists and is not empty" "$merge" "$work/shard0" "$work/shard1" "$work/shard2" -o "$work/merged"
refuse "nothing: no such file or directory" "$merge" "$work/nothing" -o "$work/x5"
refuse "--shard: expected I/N" "$pre" "$scene" -o "$work/x6" --shard 3/3
refuse "--shard: expected I/N" "$pre" "$scene" -o "$work/x6" --shard 1/0
refuse "--shard: expected I/N" "$pre" "$scene" -o "$work/x6" --shard one/2
refuse "--shard: cannot be combined with --append" "$pre" "$scene" -o "$work/one" --shard 0/2 --append
# A shard damaged on disk (one bit of a chunk flipped): refused before anything
# is linked, naming the shard, its segment and the chunk.
cp -r "$work/shard1" "$work/damaged1"
byte=$(od -An -tu1 -j 4200 -N1 "$work/damaged1/$seg" | tr -d ' ')
printf "\\$(printf '%03o' $((byte ^ 1)))" | dd of="$work/damaged1/$seg" bs=1 seek=4200 conv=notrunc status=none
refuse "damaged1/$seg: tile [0-9]* tree [0-9]* (byte 4096): chunk checksum mismatch: .*: shard 1 (.*damaged1) is damaged, nothing merged" \
  "$merge" "$work/shard0" "$work/damaged1" "$work/shard2" -o "$work/x7"
refuse "chunk checksum mismatch" "$merge" "$work/shard0" "$work/damaged1" "$work/shard2" -o "$work/x8" --copy
for x in 1 2 3 4 5 7 8; do [ -e "$work/x$x" ] && fail "a refused merge left $work/x$x"; done
echo PASS

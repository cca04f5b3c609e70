#!/usr/bin/env bash
# slurm_bake_test.sh BIN_DIR SCENE WORKDIR: tools/slurm/relume-bake on a
# one-node Slurm cluster of this machine (scripts/slurm-local.sh, started and
# stopped here).
# 1. The bundled scene baked as a 4-task array (--wait) plays every frame
#    exactly like a single-machine build of the same arguments (max error 0).
# 2. One array task cancelled (scancel) before it ran: the merge never runs,
#    --resubmit submits that shard alone and the merge; exact again.
# 2a. A shard that fails (its directory holds someone else's file): --wait
#     returns non-zero and says so; with the file gone, --resubmit finishes.
mkdir -p "$work/failing.shards/shard-0001" && echo mine > "$work/failing.shards/shard-0001/notes.txt"
err=$("$bake" --shards 2 --wait --bin "$bin" -- "${build[@]}" -o "$work/failing" 2>&1) &&
  fail "a bake with a failing shard returned 0: $err"
printf '%s' "$err" | grep -q "ended CANCELLED\|did not succeed" || fail "a failing shard: '$err'"
[ -e "$work/failing/manifest.rlm" ] && fail "the merge ran although shard 1 failed"
rm "$work/failing.shards/shard-0001/notes.txt"
"$bake" --shards 2 --wait --resubmit --bin "$bin" -- "${build[@]}" -o "$work/failing" > /dev/null ||
  fail "--resubmit after the failure"
"$bin/relume-inspect" "$work/failing" verify > /dev/null || fail "the resubmitted bake does not verify"
echo "a failing shard: --wait exits non-zero; --resubmit finishes the bake"

# 2a. A shard that fails: --wait exits non-zero; --resubmit finishes.
# 2b. A distributed append (relume-bake ... --append): exactly one machine's --append.
# 3. A cluster that is not there, and bad flags: one line, non-zero exit.
# Skipped (77) without root or without the Slurm packages.
set -u
bin=$1 scene=$2 work=$3
root=$(cd "$(dirname "$0")/../.." && pwd)
fail() { echo "FAIL: $*"; exit 1; }
[ "$(id -u)" -eq 0 ] || { echo "SKIP: needs root (slurmd)"; exit 77; }
command -v slurmctld > /dev/null && command -v munged > /dev/null ||
  { echo "SKIP: no slurmctld/munge (scripts/install-deps.sh installs them)"; exit 77; }
rm -rf "$work" && mkdir -p "$work"
# shellcheck source=../precompute/frames_equal.sh
. "$root/tests/precompute/frames_equal.sh"
export RELUME_SLURM_DIR=$work/slurm RELUME_SLURM_PORT=$((7000 + $$ % 2000 * 2))
trap '"$root/scripts/slurm-local.sh" stop > /dev/null 2>&1' EXIT
"$root/scripts/slurm-local.sh" start || fail "the cluster did not start"
export SLURM_CONF=$RELUME_SLURM_DIR/slurm.conf
bake="$root/tools/slurm/relume-bake"
build=("$scene" --resolution 96x80 --trees-per-key 3 --spp 2 --seed 4 --no-sync --quiet)

"$bin/relume-precompute" "${build[@]}" -o "$work/one" || fail "the single-machine build failed"
start=$(date +%s)
"$bake" --shards 4 --wait --bin "$bin" -- "${build[@]}" -o "$work/baked" || fail "relume-bake --wait failed"
echo "baked 4 shards and merged in $(( $(date +%s) - start )) s"
"$bin/relume-inspect" "$work/baked" verify > /dev/null || fail "the baked cache does not verify"
frames_equal "$work/baked" "$work/one" baked

# 2. A task cancelled, then resubmitted.
out=$("$bake" --shards 4 --max-running 1 --bin "$bin" -- "${build[@]}" -o "$work/again") ||
  fail "relume-bake (no wait) failed: $out"
array=$(printf '%s\n' "$out" | sed -n 's/^relume-bake: shards: job \([0-9]*\) .*/\1/p')
merge=$(printf '%s\n' "$out" | sed -n 's/^relume-bake: merge: job \([0-9]*\) .*/\1/p')
[ -n "$array" ] && [ -n "$merge" ] || fail "no job ids in: $out"
scancel "${array}_2" || fail "scancel ${array}_2"
for _ in $(seq 1 240); do
  [ -z "$(squeue -h -j "$array,$merge" 2>/dev/null)" ] && break
  sleep 0.5
done
[ -z "$(squeue -h -j "$array,$merge" 2>/dev/null)" ] || fail "jobs still queued after 120 s: $(squeue)"
[ -e "$work/again/manifest.rlm" ] && fail "the merge ran although shard 2 was cancelled"
out=$("$bake" --shards 4 --resubmit --wait --bin "$bin" -- "${build[@]}" -o "$work/again") ||
  fail "relume-bake --resubmit failed: $out"
printf '%s\n' "$out" | grep -q "array 2, 1 of 4 shards" || fail "--resubmit did not submit shard 2 alone: $out"
frames_equal "$work/again" "$work/one" resubmitted

# 2b. A distributed append (--append among the precompute's arguments): two
#     new keys as 2 shards merged into the baked cache, exactly what one
#     machine's --append of the same keys to the single build gives.
cat > "$work/more.json" <<'JSON'
{"keys": [{"pos": [0.7, 1.5, 1.3]}, {"pos": [1.3, 1.45, 0.7]}]}
JSON
"$bake" --shards 2 --wait --bin "$bin" -- "$scene" --keys-json "$work/more.json" --trees-per-key 3 \
  --no-sync --quiet --append -o "$work/baked" || fail "relume-bake --append failed"
"$bin/relume-precompute" "$scene" --keys-json "$work/more.json" --trees-per-key 3 --no-sync --quiet \
  --append -o "$work/one" || fail "the single-machine --append failed"
"$bin/relume-inspect" "$work/baked" verify > /dev/null || fail "the appended cache does not verify"
frames_equal "$work/baked" "$work/one" appended

# 3. Refusals.
err=$(SLURM_CONF=$work/no-such.conf "$bake" --shards 2 --bin "$bin" -- "${build[@]}" -o "$work/x" 2>&1) &&
  fail "a bake without a cluster succeeded"
printf '%s' "$err" | grep -q "^relume-bake: no Slurm cluster answers" || fail "no cluster: '$err'"
err=$("$bake" --shards 0 -- "${build[@]}" -o "$work/x" 2>&1) && fail "--shards 0 accepted"
printf '%s' "$err" | grep -q "^relume-bake: --shards: expected a whole number" || fail "--shards 0: '$err'"
err=$("$bake" --shards 2 --bin "$bin" -- "${build[@]}" 2>&1) && fail "no -o accepted"
printf '%s' "$err" | grep -q "^relume-bake: -o CACHE: required" || fail "no -o: '$err'"
err=$("$bake" --shards 2 --bin "$bin" -- "${build[@]}" --split 0 -o "$work/x" 2>&1) && fail "--split 0 accepted"
printf '%s' "$err" | grep -q "^relume-bake: relume-precompute refuses the arguments: .*--split" ||
  fail "--split 0: '$err'"
echo PASS

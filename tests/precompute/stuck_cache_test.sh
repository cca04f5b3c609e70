#!/usr/bin/env bash
# stuck_cache_test.sh PRECOMPUTE INSPECT SCENE WORKDIR CASE
# Caches never get stuck (docs/cache-format.md §8.1). CASE is one of:
#   first-commit  the leftovers of a build killed during its first commit
#                 (manifest.rlm.tmp, a segment, a segment temporary, a stale
#                 .lock: what kill -9 there leaves) are recognised; a rerun,
#                 with --resume too, starts afresh and ends bit-identical to an
#                 uninterrupted build; a directory with a foreign file is
#                 refused and left as it was.
#   first-commit-kill  a real build is killed with SIGKILL (a) while its
#                 first manifest is being written (manifest.rlm.tmp there, no
#                 manifest.rlm) and (b) at its first segment commit; a plain
#                 rerun and a --resume rerun then end bit-identical to an
#                 uninterrupted build. The large G-buffer (512x512 at 8 spp, split 1, depth 1:
#                 84 MB in the manifest, written with fsync) keeps the window
#                 open long enough to hit; each kill is retried up to 5 times
#                 and the test fails if the window is never hit.
#   two-writers   a second relume-precompute on a cache being written fails at
#                 once, exit 1, with "in use by PID N"; --force does too and
#                 deletes nothing; the first build completes intact.
#   enospc        on a 3 MiB tmpfs (needs mount; exit 77 = skipped where it is
#                 not permitted) the build fails with one line naming the file
#                 and "No space left on device", and leaves no temporary file
#                 and no orphan segment: `relume-inspect verify` finds the
#                 cache intact with no leftover note.
set -u
precompute=$1 inspect=$2 scene=$3 work=$4 case=$5
loud=(--resolution 128x96 --trees-per-key 12 --split 10 --seed 7 --segment-mb 1 --no-sync)
args=("${loud[@]}" --quiet)
fail() { echo "FAIL: $*"; exit 1; }
same() {  # same DIR_A DIR_B: identical file lists (hidden files too) and bytes
  local a=$1 b=$2
  [ "$(ls -A "$a" | sort)" = "$(ls -A "$b" | sort)" ] || fail "file lists differ: $(ls -A "$a") vs $(ls -A "$b")"
  for f in "$a"/*; do cmp -s "$f" "$b/$(basename "$f")" || fail "$(basename "$f") differs between $a and $b"; done
}
rm -rf "$work" && mkdir -p "$work"

case $case in
first-commit)
  "$precompute" "$scene" -o "$work/full" "${args[@]}" || fail "uninterrupted build failed"
  for flag in "" --resume; do
    dir="$work/killed$flag"
    mkdir -p "$dir"
    head -c 5000 "$work/full/manifest.rlm" > "$dir/manifest.rlm.tmp"
    head -c 8192 "$work/full/segment-000000.rlb" > "$dir/segment-000000.rlb.tmp"
    cp "$work/full/segment-000001.rlb" "$dir/segment-000001.rlb"
    echo 999999 > "$dir/.lock"
    out=$("$precompute" "$scene" -o "$dir" $flag "${loud[@]}" 2>&1) || fail "rerun ${flag:-plain} failed: $out"
    grep -q "leftovers of an interrupted first build; starting it afresh" <<<"$out" || fail "no info line: $out"
    same "$work/full" "$dir"
    echo "leftovers of a killed first commit, rerun ${flag:-plain}: started afresh, bit-identical"
  done
  dir="$work/foreign"
  mkdir -p "$dir" && touch "$dir/manifest.rlm.tmp" "$dir/thesis.tex"
  for flag in "" --resume --force; do
    "$precompute" "$scene" -o "$dir" $flag "${args[@]}" 2>"$work/err" && fail "a foreign directory was written (${flag:-plain})"
    grep -q "is not a relume cache" "$work/err" || fail "unexpected error: $(cat "$work/err")"
  done
  [ "$(ls -A "$dir" | sort | tr '\n' ' ')" = "manifest.rlm.tmp thesis.tex " ] || fail "foreign directory changed: $(ls -A "$dir")"
  echo "a directory with a foreign file: refused, untouched"
  ;;
first-commit-kill)
  big=(--resolution 512x512 --spp 8 --split 1 --max-depth 1 --seed 7 --segment-mb 1 --quiet)
  "$precompute" "$scene" -o "$work/full" "${big[@]}" --no-sync || fail "uninterrupted build failed"
  # kill_when DIR TEST: starts a build into DIR and kills it with SIGKILL as
  # soon as `test` holds; returns 0 when the kill landed in that state.
  kill_when() {
    local dir=$1 cond=$2
    rm -rf "$dir"
    "$precompute" "$scene" -o "$dir" "${big[@]}" &
    local pid=$!
    local deadline=$((SECONDS + 120))
    while [ $SECONDS -lt $deadline ]; do
      eval "$cond" && break
      kill -0 $pid 2>/dev/null || break
    done
    kill -9 $pid 2>/dev/null
    wait $pid 2>/dev/null
    eval "$cond"
  }
  for when in manifest segment; do
    if [ $when = manifest ]; then
      cond='[ -e "$dir/manifest.rlm.tmp" ] && [ ! -e "$dir/manifest.rlm" ]'
    else
      cond='[ -e "$dir/segment-000000.rlb" ]'
    fi
    for flag in "" --resume; do
      dir="$work/killed-$when$flag"
      hit=0
      for _ in 1 2 3 4 5; do kill_when "$dir" "$cond" && { hit=1; break; }; done
      [ $hit = 1 ] || fail "never killed during the first $when commit in 5 tries"
      left=$(ls -A "$dir" | tr '\n' ' ')
      out=$("$precompute" "$scene" -o "$dir" $flag "${big[@]/--quiet/--no-sync}" 2>&1) || fail "rerun ${flag:-plain} after a kill during the first $when commit failed: $out"
      same "$work/full" "$dir"
      echo "killed during the first $when commit (left: $left), rerun ${flag:-plain}: bit-identical"
    done
  done
  ;;
two-writers)
  dir="$work/shared"
  "$precompute" "$scene" -o "$dir" --threads 1 "${args[@]/128x96/256x192}" &
  pid=$!
  # The writer's own lock: held from the first manifest on (the program's early check takes
  # and drops the lock before the scene work, so .lock alone may be that brief one).
  for _ in $(seq 1 3000); do [ -s "$dir/.lock" ] && [ -e "$dir/manifest.rlm" ] && break; sleep 0.01; done
  [ -s "$dir/.lock" ] && [ -e "$dir/manifest.rlm" ] || fail "the first writer never took its lock"
  for flag in "" --resume --force; do
    start=$(date +%s)
    err=$("$precompute" "$scene" -o "$dir" $flag --threads 1 "${args[@]/128x96/256x192}" 2>&1 >/dev/null)
    rc=$?
    [ $rc -eq 1 ] || fail "second writer (${flag:-plain}): exit $rc, expected 1: $err"
    [ "$(grep -c . <<<"$err")" -eq 1 ] || fail "expected one line: $err"
    grep -Eq "^relume-precompute: error: .*shared: in use by PID $pid \(another relume-precompute is writing it\)$" <<<"$err" || fail "unexpected message: $err"
    [ $(( $(date +%s) - start )) -le 10 ] || fail "the second writer did not fail at once"
    kill -0 $pid 2>/dev/null || fail "the first writer ended before the second was tried"
  done
  echo "second writer refused at once: $err"
  wait $pid || fail "the first writer failed"
  [ -e "$dir/.lock" ] && fail "the lock file outlived the writer"
  "$inspect" "$dir" verify >/dev/null || fail "the first writer's cache is not intact"
  echo "first writer completed; cache intact"
  ;;
enospc)
  mnt="$work/small"
  mkdir -p "$mnt"
  mount -t tmpfs -o size=3m tmpfs "$mnt" 2>/dev/null || { echo "SKIP: cannot mount a tmpfs here"; exit 77; }
  trap 'umount "$mnt"' EXIT
  dir="$mnt/cache"
  err=$("$precompute" "$scene" -o "$dir" "${args[@]}" 2>&1 >/dev/null)
  rc=$?
  [ $rc -eq 1 ] || fail "exit $rc on a full disk, expected 1: $err"
  [ "$(grep -c . <<<"$err")" -eq 1 ] || fail "expected one line: $err"
  grep -Eq "^relume-precompute: error: $dir/(segment-[0-9]{6}\.rlb|manifest\.rlm)\.tmp: write failed: No space left on device$" <<<"$err" || fail "unexpected message: $err"
  echo "on a full disk: $err"
  ls -A "$dir" | grep -Eq '\.tmp$|^\.lock$' && fail "left behind: $(ls -A "$dir")"
  notes=$("$inspect" "$dir" verify) || fail "the committed state is not intact: $notes"
  grep -q "not part of the cache" <<<"$notes" && fail "leftovers: $notes"
  echo "committed state intact, nothing left over: $(ls "$dir" | tr '\n' ' '); $(df -h "$mnt" | tail -1)"
  umount "$mnt" && trap - EXIT
  ;;
*) fail "unknown case $case" ;;
esac
rm -rf "$work"
echo PASS

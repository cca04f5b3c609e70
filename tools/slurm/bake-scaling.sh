#!/usr/bin/env bash
# bake-scaling.sh BIN_DIR WORK_DIR [N...] -- PRECOMPUTE_ARGS...: the cost of
# sharding one build on this machine (docs/distributed.md, "Scaling").
# For each N (default 1 2 4 8) it builds the N shards one after another, each
# with every core (as N nodes would, one at a time), then merges them, and
# prints a table: the shards' total and per-shard times (mean, longest), the
# part of a shard that every shard repeats (loading the scene, shooting every
# tree, D, the G-buffer: relume-precompute's own phase times), the merge, and
# the cache's bytes. N = 1 is the whole build with --shard 0/1.
set -euo pipefail
bin=$1 work=$2
shift 2
counts=()
while [ $# -gt 0 ] && [ "$1" != -- ]; do counts+=("$1"); shift; done
[ $# -gt 0 ] && shift
[ ${#counts[@]} -gt 0 ] || counts=(1 2 4 8)
[ $# -gt 0 ] || { echo "usage: bake-scaling.sh BIN_DIR WORK_DIR [N...] -- PRECOMPUTE_ARGS (no -o)" >&2; exit 2; }
rm -rf "$work" && mkdir -p "$work"
now() { date +%s.%N; }
echo "| shards | all shards (s) | per shard: mean, longest (s) | repeated per shard (s) | gathering per shard (s) | merge (s) | cache |"
echo "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
for n in "${counts[@]}"; do
  total=0 longest=0 fixed=0 gather=0 inputs=()
  for ((i = 0; i < n; i++)); do
    dir=$work/n$n/shard-$i
    start=$(now)
    "$bin/relume-precompute" "$@" -o "$dir" --shard "$i/$n" --no-sync 2> "$work/log" ||
      { cat "$work/log" >&2; exit 1; }
    seconds=$(echo "$(now) - $start" | bc)
    total=$(echo "$total + $seconds" | bc)
    longest=$(echo "if ($seconds > $longest) $seconds else $longest" | bc)
    # "time: load L s, shoot S s, D D s, G-buffer G s, gather T s, total"
    line=$(grep "time: load" "$work/log")
    fixed=$(echo "$fixed + $(echo "$line" | sed -E 's/.*load ([0-9.]+) s, shoot ([0-9.]+) s, D ([0-9.]+) s, G-buffer ([0-9.]+) s.*/\1 + \2 + \3 + \4/')" | bc)
    gather=$(echo "$gather + $(echo "$line" | sed -E 's/.*gather ([0-9.]+) s.*/\1/')" | bc)
    inputs+=("$dir")
  done
  start=$(now)
  "$bin/relume-merge" "${inputs[@]}" -o "$work/n$n/merged" --quiet
  merge=$(echo "$(now) - $start" | bc)
  bytes=$(du -sb --apparent-size "$work/n$n/merged" | cut -f1)
  printf "| %d | %.1f | %.2f, %.2f | %.2f | %.2f | %.3f | %.0f MiB |\n" "$n" "$total" \
    "$(echo "$total / $n" | bc -l)" "$longest" "$(echo "$fixed / $n" | bc -l)" \
    "$(echo "$gather / $n" | bc -l)" "$merge" "$(echo "$bytes / 1048576" | bc -l)"
done

#!/bin/bash
# converge.sh BIN_DIR CACHE WORK X,Y,Z [SECONDS] [REFERENCE.exr]
# relume-view --grow's online (paper) mode at a still light: serves CACHE
# (it grows: give a copy), asks for the online frame of a light placed at
# X,Y,Z (intensity 1 W/sr) as the page does (again 150 ms after each answer)
# for SECONDS (default 8.5), and prints per frame the seconds since the
# light was placed, the window's trees and the estimated relative error.
# At 0.5, 1, 2, 4, 8, 16, 32 and 64 s (those within SECONDS) it exports the
# frame (WORK/t_S.exr); with a REFERENCE (relume-reference of the same
# light), relume-compare's indirect RMSE of each export against it.
set -eu
bin=$1 cache=$2 work=$3 pos=$4 seconds=${5:-8.5} reference=${6:-}
mkdir -p "$work"
# The URL file goes first: the background job truncates it only when it starts,
# and until then the wait below would read an earlier run's URL.
rm -f "$work/url"
"$bin/relume-view" "$cache" --port 0 --grow --converge-trees 4096 --export-dir "$work" --quiet \
  > "$work/url" 2> "$work/view.log" &
server=$!
trap 'kill $server 2> /dev/null || true' EXIT
for _ in $(seq 300); do [ -s "$work/url" ] && break; sleep 0.1; done
url=$(head -n 1 "$work/url")
body="{\"lights\": [{\"pos\": [$pos], \"intensity\": 1}], \"mode\": \"online\""
now() { date +%s.%N; }
t0=$(now)
since() { awk -v a="$t0" -v b="$(now)" 'BEGIN { printf "%.3f", b - a }'; }
all="0.5 1 2 4 8 16 32 64"
marks=$all
header() { tr -d '\r' < "$work/h" | awk -F': ' -v k="$1" '$1 == k { print $2 }'; }
echo "seconds trees error"
while :; do
  t=$(since)
  awk -v t="$t" -v s="$seconds" 'BEGIN { exit !(t > s) }' && break
  curl -s -D "$work/h" -o /dev/null -X POST "${url}api/frame" -d "$body}"
  echo "$t $(header X-Relume-Trees) $(header X-Relume-Error)"
  for m in $marks; do
    if awk -v t="$(since)" -v m="$m" 'BEGIN { exit !(t >= m) }'; then
      at=$(since)
      curl -s -D "$work/h" -o /dev/null -X POST "${url}api/export" -d "$body, \"name\": \"t_$m\"}"
      echo "export at $at s (mark $m s): $(header X-Relume-Trees) trees, estimated error $(header X-Relume-Error)"
      marks=$(echo "$marks" | sed "s/^$m *//")
    fi
  done
  sleep 0.15
done
if [ -n "$reference" ]; then
  for m in $all; do
    [ -f "$work/t_$m.exr" ] || continue
    echo "t = $m s: $("$bin/relume-compare" "$work/t_$m.exr" "$reference" --layers indirect | grep -i indirect)"
  done
fi

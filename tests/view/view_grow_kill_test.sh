#!/usr/bin/env bash
# view_grow_kill_test.sh BIN_DIR CACHE WORK: relume-view --grow killed with
# kill -9 in the middle of a growth (its trees shot and gathered in the
# server, written behind) leaves a cache that relume-inspect verify passes and
# relume-player plays; a new relume-view --grow then grows it to a complete
# cache of two layers, and finishes an append killed mid-layer first.
set -u
bin=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; echo "relume-view said:"; tail -5 "$work/view.log" 2>/dev/null; kill -9 ${view:-} 2>/dev/null; exit 1; }
cp -r "$src" "$work/cache"
start_view() {
  # The file goes first: the background job truncates it only when it starts,
  # and until then the wait below would read the previous server's URL.
  rm -f "$work/url"
  "$bin/relume-view" "$work/cache" --port 0 --grow --grow-trees "$1" --grow-threads 1 --quiet \
    > "$work/url" 2> "$work/view.log" &
  view=$!
  for _ in $(seq 1 300); do [ -n "$(head -1 "$work/url" 2>/dev/null)" ] && break; sleep 0.05; done
  url=$(head -1 "$work/url" 2>/dev/null)
  [ -n "$url" ] || fail "relume-view printed no URL: $(cat "$work/view.log")"
}
# growing: waits (4 s at most) until the server reports a growth running or done; 1 if not.
growing() {
  for _ in $(seq 1 400); do
    curl -s "${url}api/info" | grep -Eq '"running":true|"grown":[1-9]' && return 0
    sleep 0.01
  done
  return 1
}
grow() { curl -s -X POST "${url}api/grow" -d '{"lights": [{"pos": [1.32, 1.1, 1.35]}]}'; }
layers() { "$bin/relume-inspect" "$work/cache" info | grep -c '^layer '; }

# 1. A long growth (4000 trees), killed with its server while it runs.
start_view 4000
grow | grep -q '"queued":1' || fail "POST /api/grow did not queue the position"
growing || fail "the growth did not start"
sleep 0.3
kill -9 "$view" 2>/dev/null
wait "$view" 2>/dev/null
"$bin/relume-inspect" "$work/cache" verify > /dev/null || fail "the cache does not verify after kill -9 during growth"
"$bin/relume-player" "$work/cache" -o "$work/after-kill.exr" --light "pos=1,1.5,1" --quiet 2> "$work/play.log" \
  || fail "relume-player cannot play the cache after kill -9: $(cat "$work/play.log")"
echo "killed during growth: the cache verifies and plays ($(layers) layer(s) recorded)"

# 2. A new server grows it again, to the end.
start_view 64
grow > /dev/null
for _ in $(seq 1 600); do
  curl -s "${url}api/info" | grep -q '"grown":1' && break
  sleep 0.1
done
curl -s "${url}api/info" | grep -q '"grown":1' || fail "the second growth did not finish: $(curl -s "${url}api/info" | head -c 600)"
kill "$view"
wait "$view" 2>/dev/null
"$bin/relume-inspect" "$work/cache" verify > /dev/null || fail "the grown cache does not verify"
"$bin/relume-inspect" "$work/cache" info | grep -q "^tiles .*: complete$" || fail "the grown cache is not complete"
[ "$(layers)" -eq 2 ] || fail "expected 2 layers, got $(layers)"

# 3. An append killed after it committed part of its layer (segments of 1 MiB):
#    relume-view --grow finishes that layer at once, then grows where asked.
"$bin/relume-inspect" "$work/cache" info > /dev/null
echo '{"keys": [{"pos": [0.7, 1.1, 0.65]}]}' > "$work/k.json"
scene=$("$bin/relume-inspect" "$work/cache" info | sed -n 's/.*"scene":"\([^"]*\)".*/\1/p' | head -1)
before=$(ls "$work/cache" | grep -c '^segment-.*\.rlb$')
"$bin/relume-precompute" "$scene" -o "$work/cache" --keys-json "$work/k.json" --trees-per-key 800 \
  --append --segment-mb 1 --threads 1 --quiet &
pre=$!
for _ in $(seq 1 1000); do
  [ "$(ls "$work/cache" | grep -c '^segment-.*\.rlb$')" -ge $((before + 1)) ] && break
  kill -0 $pre 2>/dev/null || break
  sleep 0.005
done
kill -9 $pre 2>/dev/null
wait $pre 2>/dev/null
if ! "$bin/relume-inspect" "$work/cache" info | grep -q "^tiles .*incomplete"; then
  echo "the append finished before the kill (a fast machine): nothing to finish"
else
  "$bin/relume-inspect" "$work/cache" verify > /dev/null || fail "a killed append left a cache that does not verify"
  start_view 32
  curl -s -X POST "${url}api/grow" -d '{"lights": [{"pos": [0.7, 1.1, 1.3]}]}' > /dev/null
  for _ in $(seq 1 900); do
    curl -s "${url}api/info" | grep -q '"grown":1' && break
    sleep 0.1
  done
  curl -s "${url}api/info" | grep -q '"grown":1' || fail "growth over an interrupted layer did not finish: $(curl -s "${url}api/info" | head -c 600)"
  kill "$view"
  wait "$view" 2>/dev/null
  "$bin/relume-inspect" "$work/cache" verify > /dev/null || fail "the cache does not verify after finishing the layer"
  "$bin/relume-inspect" "$work/cache" info | grep -q "^tiles .*: complete$" || fail "not complete after finishing the layer"
  [ "$(layers)" -eq 4 ] || fail "expected 4 layers (the finished one and the new one), got $(layers)"
  echo "an interrupted layer is finished first, then the growth asked for"
fi
# 4. SIGINT during a long growth: relume-view stops (the shoot stops at its
#    next tile), and the cache verifies.
start_view 4000
# A position no earlier step grew at (a known one is not grown again).
curl -s -X POST "${url}api/grow" -d '{"lights": [{"pos": [1.2, 1.4, 0.6]}]}' | grep -q '"queued":1' ||
  fail "POST /api/grow did not queue the position (step 4)"
growing || fail "the growth did not start (step 4)"
kill -INT "$view"
for _ in $(seq 1 300); do kill -0 "$view" 2>/dev/null || break; sleep 0.1; done
if kill -0 "$view" 2>/dev/null; then
  kill -9 "$view"
  fail "relume-view did not stop on SIGINT within 30 s during a growth"
fi
wait "$view" 2>/dev/null
"$bin/relume-inspect" "$work/cache" verify > /dev/null || fail "the cache does not verify after SIGINT during growth"
echo "SIGINT during a growth: relume-view stops, the cache verifies"
echo PASS

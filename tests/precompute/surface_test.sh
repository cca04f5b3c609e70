#!/usr/bin/env bash
# surface_test.sh BIN_DIR SCENE WORKDIR: surface caches (relume-precompute
# --surface, with bias compensation and the discontinuity buffer) grow and
# shard like screen caches.
# 1. A surface cache of keys K1 grown by --append with keys K2 plays every
#    frame (the keys' own and two other lights, from the cache's camera) exactly
#    like one build of K1 + K2: maximum error 0 in every layer.
# 2. Two shards (--shard I/2) merged by relume-merge play exactly like it too,
#    and the merged cache verifies and says it is a surface cache.
# 3. What --surface refuses, each in one line: --texel-size without --surface,
#    --spp above 1, a texel size of 0, an append with another
#    texel size or to a screen cache; relume-player --camera on a screen cache.
# 4. An append to a cache whose atlas is not the one this relume makes of the
#    scene (here: the file's lightmap UVs moved since the bake, the scene and
#    the atlas' size the same) is refused in one line, exit 1, and the cache
#    keeps every byte.
set -u
bin=$1 scene=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
common=(--surface --texel-size 0.05 --trees-per-key 6 --compensation 4 --discontinuity 2 --no-sync --quiet --segment-mb 1)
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
pre="$bin/relume-precompute"
"$pre" "$scene" -o "$work/one" --keys-json "$work/k12.json" --seed 5 "${common[@]}" \
  || fail "the one build failed"
"$bin/relume-inspect" "$work/one" info | grep -q "^surface      irradiance on a " \
  || fail "relume-inspect does not name the atlas: $("$bin/relume-inspect" "$work/one" info | head -5)"

# shellcheck source=frames_equal.sh
. "$(dirname "$0")/frames_equal.sh"

# 1. Grown by one append.
"$pre" "$scene" -o "$work/grown" --keys-json "$work/k1.json" --seed 5 "${common[@]}" \
  || fail "the first layer failed"
"$pre" "$scene" -o "$work/grown" --keys-json "$work/k2.json" --append "${common[@]}" \
  || fail "--append failed"
"$bin/relume-inspect" "$work/grown" verify > /dev/null || fail "the grown cache does not verify"
frames_equal "$work/grown" "$work/one" surface-append

# 2. Two shards, merged.
for i in 0 1; do
  "$pre" "$scene" -o "$work/shard$i" --keys-json "$work/k12.json" --seed 5 "${common[@]}" \
    --shard $i/2 || fail "shard $i/2 failed"
done
"$bin/relume-merge" "$work/shard0" "$work/shard1" -o "$work/merged" --quiet || fail "the merge failed"
"$bin/relume-inspect" "$work/merged" verify > /dev/null || fail "the merged cache does not verify"
"$bin/relume-inspect" "$work/merged" info | grep -q "^surface " || fail "the merged cache lost its atlas"
frames_equal "$work/merged" "$work/one" surface-shards

# 3. Refusals, one line each, exit status 2.
refused() {
  local pattern=$1; shift
  local out status
  out=$("$@" 2>&1); status=$?
  [ $status -eq 2 ] || fail "exit $status, not 2, for: $* ($out)"
  [ "$(printf '%s\n' "$out" | wc -l)" -eq 1 ] || fail "more than one line for: $*: $out"
  printf '%s\n' "$out" | grep -q -- "$pattern" || fail "'$pattern' not in: $out"
}
refused "--texel-size: only applies with --surface" \
  "$pre" "$scene" -o "$work/x" --texel-size 0.05 --quiet
refused "--spp: a surface cache gathers one sample per texel" \
  "$pre" "$scene" -o "$work/x" --surface --spp 4 --quiet
refused "--texel-size: must be above 0" "$pre" "$scene" -o "$work/x" --surface --texel-size 0 --quiet
refused "--texel-size: the cache's atlas has 0.05 (texel budget 0): an append keeps it" \
  "$pre" "$scene" -o "$work/grown" --keys-json "$work/k2.json" --append --texel-size 0.1 --quiet
"$pre" "$scene" -o "$work/screen" --resolution 32x32 --no-sync --quiet || fail "the screen build failed"
refused "--surface: the cache is a screen cache: an append keeps its kind" \
  "$pre" "$scene" -o "$work/screen" --keys-json "$work/k2.json" --append --surface --quiet
refused "--camera: $work/screen is a screen cache" \
  "$bin/relume-player" "$work/screen" -o "$work/x.exr" --frames 1:1 --camera "eye=1,1,-2 target=1,1,1 fov=50"
# 4. Another atlas.
uvs="$(dirname "$0")/with_lightmap_uvs.py"
python3 "$uvs" "$scene" "$work/uv.gltf" 0.8 0.05 || fail "with_lightmap_uvs.py failed"
"$pre" "$work/uv.gltf" -o "$work/uv" --keys-json "$work/k1.json" "${common[@]}" \
  || fail "the build on the file's UVs failed"
before=$(cd "$work/uv" && md5sum ./*)
python3 "$uvs" "$scene" "$work/uv.gltf" 0.8 0.1 || fail "with_lightmap_uvs.py failed"
out=$("$pre" "$work/uv.gltf" -o "$work/uv" --keys-json "$work/k2.json" --append "${common[@]}" 2>&1)
status=$?
[ $status -eq 1 ] || fail "exit $status, not 1, for an append onto another atlas ($out)"
[ "$(printf '%s\n' "$out" | wc -l)" -eq 1 ] || fail "more than one line: $out"
printf '%s\n' "$out" | grep -q "ATLS: the cache's atlas is not the one this relume makes of the scene (its charts or UVs differ" \
  || fail "the refusal does not name the atlas: $out"
[ "$(cd "$work/uv" && md5sum ./*)" = "$before" ] || fail "the refused append changed the cache"
"$bin/relume-inspect" "$work/uv" verify > /dev/null || fail "the refused cache does not verify"

echo "surface caches: append and shards equal one build; refusals in one line"

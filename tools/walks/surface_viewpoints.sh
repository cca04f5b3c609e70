#!/usr/bin/env bash
# surface_viewpoints.sh BIN_DIR SCENE WORK [TEXEL_SIZE] [REFERENCE_SPP]:
# a surface cache against screen caches, from viewpoints no screen bake saw.
#
# The same trees (the scene light's keyframes, 8 trees per key, seed 1,
# one G-buffer sample) baked once on the surfaces (--surface --texel-size
# TEXEL_SIZE, default 0.035) and once per viewpoint on the screen (300x300,
# that viewpoint's camera); key frame 34 played from each viewpoint by both
# and by relume-reference at REFERENCE_SPP (default 4096). Prints each bake's
# time and, per viewpoint, the indirect layer's RMSE against the reference:
# the surface cache's, the screen cache's and their ratio. Written for
# cornell-moving-light (../shared/scenes); the viewpoints are inside its room.
set -eu
bin=$1 scene=$2 work=$3 texel=${4:-0.035} refspp=${5:-4096}
mkdir -p "$work"
views=("eye=1.0,2.5,1.2 target=4.5,1.5,4.5 fov=60"
       "eye=4.6,4.2,0.8 target=1.5,0.8,4.2 fov=55"
       "eye=2.78,1.2,5.2 target=2.5,2.2,0.0 fov=65")
frame=34
common=(--trees-per-key 8 --seed 1 --no-sync --quiet --force)
seconds() { local t0 t1; t0=$(date +%s.%N); "$@"; t1=$(date +%s.%N); echo "$t1 - $t0" | bc; }
surfaceTime=$(seconds "$bin/relume-precompute" "$scene" -o "$work/surface" --surface --texel-size "$texel" "${common[@]}")
echo "surface bake (texel $texel): $surfaceTime s ($("$bin/relume-inspect" "$work/surface" info | grep '^surface' | cut -c14-90))"
printf '| viewpoint | screen bake s | surface / screen bake | RMSE surface | RMSE screen | ratio |\n| --- | ---: | ---: | ---: | ---: | ---: |\n' > "$work/table.md"
for i in 0 1 2; do
  v=${views[$i]}
  screenTime=$(seconds "$bin/relume-precompute" "$scene" -o "$work/screen$i" --camera "$v" --resolution 300x300 "${common[@]}")
  [ -f "$work/ref$i.exr" ] || "$bin/relume-reference" "$scene" -o "$work/ref$i.exr" --camera "$v" --frame $frame \
      --spp "$refspp" --resolution 300x300 --quiet
  "$bin/relume-player" "$work/screen$i" -o "$work/screen$i.exr" --frames $frame:$frame --quiet
  "$bin/relume-player" "$work/surface" -o "$work/surface$i.exr" --frames $frame:$frame --camera "$v" \
      --resolution 300x300 --quiet
  rmse() { "$bin/relume-compare" "$1" "$2" --layers indirect --json | jq '.layers.indirect.rmse'; }
  a=$(rmse "$work/surface$i.exr" "$work/ref$i.exr") b=$(rmse "$work/screen$i.exr" "$work/ref$i.exr")
  printf '| %s | %.2f | %.2f | %.4g | %.4g | %.3f |\n' "$v" "$screenTime" "$(echo "$surfaceTime / $screenTime" | bc -l)" \
      "$a" "$b" "$(echo "$a / $b" | bc -l)" >> "$work/table.md"
done
cat "$work/table.md"

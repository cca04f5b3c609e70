# Sourced by the precompute tests (needs $bin, $work and fail()):
# frames_equal CACHE_A CACHE_B TAG: the keys' frames and two lights, every layer exact.
frames_equal() {
  local a=$1 b=$2 tag=$3 light i
  "$bin/relume-player" "$a" -o "$work/$tag-a_%02d.exr" --quiet || fail "$tag: playing $a"
  "$bin/relume-player" "$b" -o "$work/$tag-b_%02d.exr" --quiet || fail "$tag: playing $b"
  i=0
  for light in "pos=1,1.5,1" "pos=0.7,1.4,1.3 color=1,0.5,0.2 intensity=3 spot=0,-1,0,30,60"; do
    i=$((i + 1))
    "$bin/relume-player" "$a" -o "$work/$tag-la$i.exr" --light "$light" --quiet || fail "$tag: light $i on $a"
    "$bin/relume-player" "$b" -o "$work/$tag-lb$i.exr" --light "$light" --quiet || fail "$tag: light $i on $b"
  done
  local worst
  worst=$("$bin/relume-compare" "$work/$tag-a_%02d.exr" "$work/$tag-b_%02d.exr" --json |
          jq '[.. | objects | select(has("maxError")) | .maxError] | max') || fail "$tag: compare"
  [ "$worst" = 0 ] || fail "$tag: key frames differ (max error $worst)"
  for i in 1 2; do
    worst=$("$bin/relume-compare" "$work/$tag-la$i.exr" "$work/$tag-lb$i.exr" --json |
            jq '[.. | objects | select(has("maxError")) | .maxError] | max') || fail "$tag: compare $i"
    [ "$worst" = 0 ] || fail "$tag: light $i differs (max error $worst)"
  done
  echo "$tag: the key frames and two lights are exactly the one build's"
}

#!/usr/bin/env bash
# exr_finite_test.sh WORK: exr_finite.sh, which the flag sweeps and the hostile
# run trust to find silent wrong outputs, tells finite EXRs from ones with a
# NaN or an infinity, and a missing file from a present one, alone and in a list.
set -u
work=$1
here=$(dirname "$0")
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
# 4x4 RGB float images: ones, then 1e60 (infinite in float), then 1e60 · 0 (NaN).
oiiotool --pattern constant:color=1,1,1 4x4 3 -d float -o "$work/one.exr" || fail "oiiotool cannot write"
oiiotool "$work/one.exr" --mulc 1e30 --mulc 1e30 -o "$work/inf.exr"
oiiotool "$work/inf.exr" --mulc 0 -o "$work/nan.exr"
"$here/exr_finite.sh" "$work/one.exr" || fail "a finite image is refused"
"$here/exr_finite.sh" "$work/inf.exr" && fail "an image with infinities passes"
"$here/exr_finite.sh" "$work/one.exr" "$work/nan.exr" && fail "an image with NaNs passes"
"$here/exr_finite.sh" "$work/missing.exr" && fail "a missing file passes"
listed=$("$here/exr_finite.sh" --list "$work/one.exr" "$work/nan.exr" "$work/missing.exr" \
  "$work/one.exr" "$work/inf.exr")
expected=$(printf '%s\n' "$work/nan.exr" "$work/missing.exr" "$work/inf.exr")
[ "$listed" = "$expected" ] || fail "--list printed '$listed', expected '$expected'"
echo PASS

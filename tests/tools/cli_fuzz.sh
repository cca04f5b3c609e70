#!/usr/bin/env bash
# cli_fuzz.sh PROGRAM BIN_DIR SCENE WORK: every numeric flag of PROGRAM
# (precompute, reference, player, inspect or compact), given boundary and absurd values
# (0, negative, 2^31, 1e19, 1e39, -1e39, NaN, inf, a 500-digit number), must
# end in exit status 0, 1 or 2 — never a crash or a signal (>= 128) — and when
# it is an error, in exactly one stderr line of at most 400 characters. Valid
# values run at toy sizes (8x8 pixels). Prints one line per failure and a
# summary; exits 1 on any failure. A run that exits 0 must leave a valid
# output: the cache passes `relume-inspect verify`, an EXR has no NaN or Inf
# (oiiotool --printstats); otherwise it counts as silent wrong.
# CLI_FUZZ_EXTRA_VALUES (space-separated) adds values (the hostile run's).
set -u
program=$1 bin=$2 scene=$3 work=$4
mkdir -p "$work"
long=$(printf '9%.0s' $(seq 1 500))
values=(0 -1 2147483648 1e19 1e39 -1e39 nan inf "$long" ${CLI_FUZZ_EXTRA_VALUES:-})
cache=$work/cache
if [ "$program" = player ] || [ "$program" = inspect ] || [ "$program" = compact ]; then
    "$bin/relume-precompute" "$scene" -o "$cache" --resolution 16x16 --quiet --no-sync --force \
        || { echo "cli_fuzz: cannot build the test cache"; exit 1; }
fi
runs=0 failures=0 clear=0 accepted=0 crashes=0 unclear=0 silent=0

# EXRs of runs that exited 0, checked for NaN and Inf all at once at the end
# (exr_finite.sh --list: one OpenImageIO start instead of one per run);
# deferred.list maps each kept file to its run.
rm -rf "$work/deferred" && mkdir -p "$work/deferred"
: > "$work/deferred.list"

# valid_output: the outputs of a run that exited 0 are sound (its EXRs kept
# for the check at the end).
valid_output() {
    if [ -e "$work/pre/manifest.rlm" ]; then
        "$bin/relume-inspect" "$work/pre" verify >/dev/null 2>&1 || return 1
    fi
    if [ "$program" = compact ]; then  # the compact part it wrote: every byte checked
        "$bin/relume-inspect" "$cache" verify >/dev/null 2>&1 || return 1
    fi
    local exr kept
    for exr in "$work"/ref.exr "$work"/play_*.exr; do
        [ -e "$exr" ] || continue
        kept="$work/deferred/$runs-$(basename "$exr")"
        mv "$exr" "$kept" || return 1
        printf '%s\t%s\n' "$kept" "$what" >> "$work/deferred.list"
    done
    return 0
}

check() {  # check DESCRIPTION COMMAND...
    local what=$1
    shift
    local err rc lines
    rm -rf "$work/pre" "$work"/ref.exr "$work"/play_*.exr
    err=$(timeout 120 "$@" 2>&1 >/dev/null)
    rc=$?
    runs=$((runs + 1))
    lines=$(printf '%s\n' "$err" | grep -c .)
    if [ "$rc" -ge 3 ]; then
        echo "FAIL (exit $rc): $what: $(printf '%s' "$err" | tail -c 300)"
        failures=$((failures + 1)) crashes=$((crashes + 1))
    elif [ "$rc" -ne 0 ] && [ "$lines" -ne 1 ]; then
        echo "FAIL ($lines error lines): $what: $(printf '%s' "$err" | head -c 300)"
        failures=$((failures + 1)) unclear=$((unclear + 1))
    elif [ "$rc" -ne 0 ] && [ "${#err}" -gt 400 ]; then
        echo "FAIL (error line of ${#err} characters): $what"
        failures=$((failures + 1)) unclear=$((unclear + 1))
    elif [ "$rc" -ne 0 ]; then
        clear=$((clear + 1))
    elif valid_output; then
        accepted=$((accepted + 1))
    else
        echo "FAIL (exit 0, invalid output): $what"
        failures=$((failures + 1)) silent=$((silent + 1))
    fi
}

pre=("$bin/relume-precompute" "$scene" -o "$work/pre" --resolution 8x8 --quiet --no-sync --force)
ref=("$bin/relume-reference" "$scene" -o "$work/ref.exr" --resolution 8x8 --spp 1 --quiet)
play=("$bin/relume-player" "$cache" -o "$work/play_%04d.exr" --frames 1:1 --quiet)
inspect=("$bin/relume-inspect" "$cache")
compact=("$bin/relume-compact" "$cache" --quiet)

for v in "${values[@]}"; do
    short=${v:0:12}
    if [ "$program" = precompute ]; then
    for flag in --spp --trees-per-key --split --max-depth --clamp --discontinuity --seed \
        --threads --frames --segment-mb; do
        check "precompute $flag $short" "${pre[@]}" "$flag" "$v"
    done
    check "precompute --resolution ${short}x8" "${pre[@]}" --resolution "${v}x8"
    check "precompute --keys $short" "${pre[@]}" --keys-box 0.5,0.5,0.5,1.5,1.5,1.5 --keys "$v"
    check "precompute --keys-box $short" "${pre[@]}" --keys-box "0,0,0,$v,1,1" --keys 2
    check "precompute --light pos" "${pre[@]}" --light "pos=$v,1,1"
    check "precompute --light intensity" "${pre[@]}" --light "pos=1,1,1 intensity=$v"
    check "precompute --light spot" "${pre[@]}" --light "pos=1,1,1 spot=0,-1,0,10,$v"
    check "precompute --camera eye" "${pre[@]}" --camera "eye=$v,1,-3 target=1,1,1 fov=40"
    check "precompute --camera fov" "${pre[@]}" --camera "eye=1,1,-3 target=1,1,1 fov=$v"
    check "precompute --albedo" "${pre[@]}" --albedo "$v,0.5,0.5"
    elif [ "$program" = reference ]; then
    for flag in --spp --seed --threads --fps --frame --exposure; do
        check "reference $flag $short" "${ref[@]}" "$flag" "$v"
    done
    check "reference --resolution" "${ref[@]}" --resolution "8x$v"
    check "reference --light pos" "${ref[@]}" --light "pos=1,$v,1"
    check "reference --camera eye" "${ref[@]}" --camera "eye=1,1,$v target=1,1,1 fov=40"
    elif [ "$program" = player ]; then
    for flag in --threads --exposure --coverage-probes --budget-ms --exr-threads --write-queue --fps; do
        check "player $flag $short" "${play[@]}" "$flag" "$v"
        check "player --half $flag $short" "${play[@]}" --half "$flag" "$v"
    done
    check "player --exr-compression $short" "${play[@]}" --exr-compression "$v"
    check "player --half --light intensity" "${play[@]}" --half --light "pos=1,1,1 intensity=$v"
    check "player --frames" "${play[@]}" --frames "1:$v"
    check "player --light pos" "${play[@]}" --light "pos=1,1,$v"
    check "player --light intensity" "${play[@]}" --light "pos=1,1,1 intensity=$v"
    check "player --light color" "${play[@]}" --light "pos=1,1,1 color=$v,1,1"
    elif [ "$program" = compact ]; then
    for flag in --tolerance --max-rank --check-frames --threads --seed; do
        check "compact $flag $short" "${compact[@]}" "$flag" "$v"
    done
    else
    check "inspect coverage --at" "${inspect[@]}" coverage --at "$v,1,1" --probes 8
    check "inspect coverage --probes" "${inspect[@]}" coverage --at 1,1,1 --probes "$v"
    check "inspect thumbs --size" "${inspect[@]}" thumbs -o "$work/sheet.png" --size "$v"
    check "inspect thumbs --columns" "${inspect[@]}" thumbs -o "$work/sheet.png" --columns "$v"
    check "inspect thumbs --exposure" "${inspect[@]}" thumbs -o "$work/sheet.png" --exposure "$v"
    check "inspect trees --limit" "${inspect[@]}" trees --limit "$v"
    fi
done
# The deferred EXRs: a NaN or an infinity makes its run silent wrong.
mapfile -t kept < <(cut -f1 "$work/deferred.list")
if [ "${#kept[@]}" -gt 0 ]; then
    declare -A failed_run=()
    while IFS= read -r exr; do
        what=$(awk -F '\t' -v f="$exr" '$1 == f { print $2; exit }' "$work/deferred.list")
        echo "FAIL (exit 0, NaN or Inf in $(basename "$exr")): $what"
        run=$(basename "$exr") && run=${run%%-*}
        [ -n "${failed_run[$run]:-}" ] && continue
        failed_run[$run]=1
        failures=$((failures + 1)) silent=$((silent + 1)) accepted=$((accepted - 1))
    done < <("$(dirname "$0")/exr_finite.sh" --list "${kept[@]}")
fi
echo "cli_fuzz $program: $runs runs: $clear clear errors, $accepted accepted with valid output, $crashes crashes, $unclear unclear errors, $silent silent wrong ($failures failures)"
[ "$failures" -eq 0 ]

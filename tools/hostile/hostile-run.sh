#!/usr/bin/env bash
# hostile-run.sh BUILD_DIR WORK: relume tried as a hostile user would, against
# the built programs (a Release build: BUILD_DIR/bin), with a table of what
# happened per class of input (docs/robustness.md):
#   tried          runs
#   clear error    exit 1 or 2 with one stderr line of at most 400 characters
#   accepted       exit 0 and a sound result: the cache verifies, no EXR has a
#                  NaN or Inf pixel, a corrupted cache that plays gives the
#                  clean cache's frame bit for bit
#   unclear        exit 1 or 2 but several lines or an over-long line
#   crash          a signal (exit >= 128) or a timeout
#   silent wrong   exit 0 with an unsound result, or verify and the player
#                  disagree on a cache to the player's harm
# Classes: malformed scenes (tests/data/bad-scenes and field-by-field
# mutations of tests/data/valid-triangle.gltf), flag values (cli_fuzz.sh with
# more values), random bit flips of a cache, field edits of a cache with every
# checksum resealed (the semantic fuzz test with 300 edits), kill -9 during a
# build then a rerun, two writers at once, a full disk, a read-only file
# system, absurd memory requests; relume-view under hostile clients (bytes
# that are not UTF-8, slow and idle connections), links planted at writers'
# names, outputs checked before they are committed (merge of a damaged shard,
# compact of extreme pixels), trajectory and key files. Needs jq, curl and
# oiiotool (install-deps); the tmpfs classes need mount permission and are
# reported as skipped otherwise. Takes about 7 minutes on 2 cores.
# HOSTILE_CLASSES (default: all of "scenes flags flips edits kills writers
# disks memory server links outputs files") picks classes. Exit 1
# when any crash, unclear error or silent wrong result was seen.
set -u
build=$(cd "$1" && pwd) work=$2
bin=$build/bin
root=$(cd "$(dirname "$0")/../.." && pwd)
mkdir -p "$work" && work=$(cd "$work" && pwd)
valid=$root/tests/data/valid-triangle.gltf
box=$work/box.gltf
"$bin/relume-make-scene" "$box" >/dev/null 2>&1 ||
    cp "$build/scenes/cornell-box.gltf" "$box" || { echo "hostile-run: no test scene"; exit 1; }
log=$work/hostile.log
: > "$log"
table=()  # rows of the summary
classes=" ${HOSTILE_CLASSES:-scenes flags flips edits kills writers disks memory server links outputs files} "
wanted() { [[ $classes == *" $1 "* ]]; }

# classify RC STDERR: sets `outcome` to clear, unclear, crash or ok (exit 0).
classify() {
    local rc=$1 err=$2
    if [ "$rc" -ge 3 ]; then outcome=crash
    elif [ "$rc" -eq 0 ]; then outcome=ok
    elif [ "$(printf '%s\n' "$err" | grep -c .)" -ne 1 ] || [ "${#err}" -gt 400 ]; then outcome=unclear
    else outcome=clear
    fi
}
# finite EXR...: no NaN or Inf in any channel of any file.
finite() { "$root/tests/tools/exr_finite.sh" "$@"; }
# same_pixels A.exr B.exr: identical pixels in every channel (the headers
# differ: they name the cache).
same_pixels() { oiiotool "$1" "$2" --fail 0 --diff >/dev/null 2>&1; }
# row NAME TRIED CLEAR ACCEPTED UNCLEAR CRASH SILENT
row() { table+=("| $1 | $2 | $3 | $4 | $5 | $6 | $7 |"); echo "hostile-run: $1: $2 tried, $3 clear, $4 accepted, $5 unclear, $6 crashes, $7 silent wrong"; }
note() { echo "$*" >> "$log"; }
# tally_lines FILE...: "tried clear accepted unclear crash silent" from outcome lines.
tally_lines() {
    local all c
    all=$(cat "$@" | wc -l)
    printf '%s' "$all"
    for c in clear accepted unclear crash silent; do printf ' %s' "$(cat "$@" | grep -c ": $c: ")"; done
    echo
}

if wanted scenes; then
# --- malformed scenes ------------------------------------------------------
scenes=$work/scenes
rm -rf "$scenes" && mkdir -p "$scenes"
cp "$root"/tests/data/bad-scenes/*.gltf "$scenes/"
paths=(.accessors[0].count .accessors[0].byteOffset .accessors[0].componentType
    .accessors[0].type .accessors[0].bufferView .accessors[0].max .bufferViews[0].byteLength
    .bufferViews[0].byteOffset .bufferViews[0].byteStride .bufferViews[0].buffer
    .buffers[0].byteLength .buffers[0].uri .nodes[1].translation .nodes[2].translation
    .nodes[2].scale .nodes[2].rotation .nodes[0].matrix .nodes[0].mesh .nodes[0].children
    .cameras[0].perspective.yfov .cameras[0].perspective.znear .cameras[0].type
    .extensions.KHR_lights_punctual.lights[0].intensity
    .extensions.KHR_lights_punctual.lights[0].type
    .extensions.KHR_lights_punctual.lights[0].color
    .extensions.KHR_lights_punctual.lights[0].spot
    .materials[0].pbrMetallicRoughness.baseColorFactor .meshes[0].primitives[0].mode
    .meshes[0].primitives[0].indices .meshes[0].primitives[0].attributes.POSITION
    .meshes[0].primitives[0].material .scene .scenes[0].nodes)
values=(-1 0 4294967296 18446744073709551615 1e39 '"x"' null '[]' '{}'
    '[1e39,0,0]' '[0,0,0]' '[-1,-1,-1,-1]')
n=0
for p in "${paths[@]}"; do
    for v in "${values[@]}"; do
        n=$((n + 1))
        jq "$p = $v" "$valid" > "$scenes/mutation-$(printf %03d $n).gltf" 2>/dev/null ||
            rm -f "$scenes/mutation-$(printf %03d $n).gltf"
    done
done
# scene_case SCENE PROGRAM DIR: one run, one outcome line on stdout.
scene_case() {
    local scene=$1 program=$2 dir=$3 err e2 rc2 sound
    rm -rf "$dir" && mkdir -p "$dir"
    if [ "$program" = precompute ]; then
        err=$(timeout 120 "$bin/relume-precompute" "$scene" -o "$dir/cache" --resolution 8x8 \
            --quiet --no-sync --force 2>&1 >/dev/null)
    else
        err=$(timeout 120 "$bin/relume-reference" "$scene" -o "$dir/ref.exr" --resolution 8x8 \
            --spp 4 --quiet 2>&1 >/dev/null)
    fi
    classify $? "$err"
    if [ $outcome = ok ]; then
        sound=1
        if [ "$program" = precompute ]; then
            "$bin/relume-inspect" "$dir/cache" verify >/dev/null 2>&1 || sound=0
            e2=$(timeout 120 "$bin/relume-player" "$dir/cache" -o "$dir/play_%04d.exr" \
                --frames 1:1 --quiet 2>&1 >/dev/null)
            rc2=$?
            if [ $rc2 -eq 0 ]; then finite "$dir"/play_0001.exr || sound=0
            else classify $rc2 "$e2"; [ $outcome = clear ] || sound=0
            fi
        else
            finite "$dir/ref.exr" || sound=0
        fi
        [ $sound = 1 ] && outcome=accepted || outcome=silent
    fi
    echo "scene $(basename "$scene") $program: $outcome: $(printf '%s' "$err" | head -c 200 | tr '\n' ' ')"
}
# Two workers (the programs start in about 0.4 s each, mostly loading libraries).
list=("$scenes"/*.gltf)
for k in 0 1; do
    (for i in "${!list[@]}"; do
        [ $((i % 2)) = $k ] || continue
        for program in precompute reference; do scene_case "${list[$i]}" $program "$work/sc-$k"; done
    done > "$work/scenes-$k.log") &
done
wait
cat "$work"/scenes-0.log "$work"/scenes-1.log >> "$log"
read -r tried clear accepted unclear crash silent <<<"$(tally_lines "$work"/scenes-0.log "$work"/scenes-1.log)"
row "malformed scenes ($(ls "$scenes" | wc -l) files × precompute, reference)" $tried $clear $accepted $unclear $crash $silent

fi

if wanted flags; then
# --- flag values -------------------------------------------------------------
tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
for program in precompute reference player inspect compact; do
    out=$(CLI_FUZZ_EXTRA_VALUES="0.5 1e-30 -0 1e308 4294967297 1,2 0x10 +5" \
        "$root/tests/tools/cli_fuzz.sh" $program "$bin" "$box" "$work/flags-$program" 2>&1)
    note "$out"
    line=$(grep "^cli_fuzz $program:" <<<"$out")
    read -r r c a x u s <<<"$(sed -E 's/.*: ([0-9]+) runs: ([0-9]+) clear errors, ([0-9]+) accepted with valid output, ([0-9]+) crashes, ([0-9]+) unclear errors, ([0-9]+) silent wrong.*/\1 \2 \3 \4 \5 \6/' <<<"$line")"
    tried=$((tried + r)) clear=$((clear + c)) accepted=$((accepted + a))
    crash=$((crash + x)) unclear=$((unclear + u)) silent=$((silent + s))
done
row "flag values (every numeric flag of 5 programs × 17 values)" $tried $clear $accepted $unclear $crash $silent

fi

# --- a small cache, its clean frame ------------------------------------------
cache=$work/cache
"$bin/relume-precompute" "$box" -o "$cache" --resolution 48x40 --trees-per-key 3 --segment-mb 1 \
    --quiet --no-sync --force >/dev/null 2>&1 || { echo "hostile-run: cannot build the cache"; exit 1; }
"$bin/relume-player" "$cache" -o "$work/clean_%04d.exr" --frames 2:2 --quiet >/dev/null 2>&1 ||
    { echo "hostile-run: cannot play the cache"; exit 1; }

if wanted flips; then
# --- random bit flips ----------------------------------------------------------
files=("$cache"/manifest.rlm "$cache"/segment-*.rlb)
# flip_worker K COUNT: COUNT flips from the seed 11 + K in WORK/flip-K, one outcome line each.
flip_worker() {
    local k=$1 count=$2 dir=$work/flip-$k i f name size offset bit byte e1 e2 e3 r1 r2 r3 what rc pair err
    RANDOM=$((11 + k))
    for i in $(seq 1 "$count"); do
        # Half the flips hit the manifest, half a segment.
        if [ $((RANDOM % 2)) = 0 ]; then f=${files[0]}; else f=${files[$((1 + RANDOM % (${#files[@]} - 1)))]}; fi
        name=$(basename "$f")
        size=$(stat -c %s "$f")
        offset=$(( (RANDOM * 32768 + RANDOM) % size ))
        bit=$((RANDOM % 8))
        rm -rf "$dir" "$dir"-frame_*.exr
        cp -r "$cache" "$dir"
        byte=$(od -An -tu1 -j "$offset" -N1 "$dir/$name" | tr -d ' ')
        printf "\\$(printf '%03o' $((byte ^ (1 << bit))))" |
            dd of="$dir/$name" bs=1 seek="$offset" conv=notrunc status=none
        e1=$(timeout 60 "$bin/relume-inspect" "$dir" verify 2>&1 >/dev/null); r1=$?
        e2=$(timeout 60 "$bin/relume-player" "$dir" -o "$dir-frame_%04d.exr" --frames 2:2 --quiet 2>&1 >/dev/null); r2=$?
        e3=$(timeout 60 "$bin/relume-inspect" "$dir" info 2>&1 >/dev/null); r3=$?
        what="flip $name byte $offset bit $bit: verify $r1, player $r2, info $r3"
        outcome=
        for rc in $r1 $r2 $r3; do [ "$rc" -ge 3 ] && outcome=crash; done
        if [ -z "$outcome" ]; then
            for pair in "$r1:$e1" "$r2:$e2" "$r3:$e3"; do
                rc=${pair%%:*} err=${pair#*:}
                [ "$rc" -ne 0 ] && { classify "$rc" "$err"; [ $outcome = unclear ] && break; }
                outcome=
            done
        fi
        if [ -z "$outcome" ]; then
            if [ $r2 -eq 0 ] && ! same_pixels "$dir-frame_0002.exr" "$work/clean_0002.exr"; then
                outcome=silent  # the player played the damage
            elif [ $r1 -ne 0 ]; then
                outcome=clear  # verify names it; the player refuses it or its frame is unharmed
            elif [ $r2 -ne 0 ]; then
                outcome=silent  # verify called it intact, the player refuses it: they disagree
            else
                outcome=accepted  # an unused byte (padding): intact, same frame
            fi
        fi
        echo "$what: $outcome: $(printf '%s' "${e1:0:160} | ${e2:0:160}" | tr '\n' ' ')"
    done
}
for k in 0 1; do flip_worker $k 210 > "$work/flips-$k.log" & done
wait
cat "$work"/flips-0.log "$work"/flips-1.log >> "$log"
read -r tried clear accepted unclear crash silent <<<"$(tally_lines "$work"/flips-0.log "$work"/flips-1.log)"
row "random bit flips of a cache (manifest and segments)" $tried $clear $accepted $unclear $crash $silent

fi

if wanted edits; then
# --- field edits with resealed checksums ------------------------------------------
out=$(RELUME_SEMANTIC_FUZZ_EDITS=300 RELUME_SEMANTIC_FUZZ_SEED=11 \
    "$bin/relume_tools_tests" --gtest_filter='SemanticFuzz.*' 2>&1)
rc=$?
note "$out"
line=$(grep "^semantic fuzz:" <<<"$out")
read -r r v p o <<<"$(sed -E 's/semantic fuzz: ([0-9]+) edits; verify refused ([0-9]+), played with finite pixels ([0-9]+), .* ([0-9]+)$/\1 \2 \3 \4/' <<<"$line")"
fails=$(grep -c "Failure" <<<"$out")
if [ $rc -ge 128 ] || [ -z "$line" ]; then row "field edits, checksums resealed" 300 0 0 0 300 0
else row "field edits, checksums resealed (verify and player must agree)" "$r" $((v + o)) "$p" 0 0 "$fails"
fi

fi

if wanted kills; then
# --- kill -9 during a build, then a rerun --------------------------------------------
args=(--resolution 128x96 --trees-per-key 12 --split 10 --seed 7 --segment-mb 1 --no-sync --quiet)
"$bin/relume-precompute" "$box" -o "$work/full" "${args[@]}" >/dev/null 2>&1
tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
for i in $(seq 1 10); do
    tried=$((tried + 1))
    rm -rf "$work/killed"
    "$bin/relume-precompute" "$box" -o "$work/killed" "${args[@]}" >/dev/null 2>&1 &
    pid=$!
    # A moment within the build (about 1.5 s here); one that lands after it
    # has finished must leave the complete cache, which a rerun refuses to
    # overwrite.
    sleep "$((RANDOM % 2)).$((RANDOM % 10))$((RANDOM % 10))"
    kill -9 $pid 2>/dev/null
    wait $pid 2>/dev/null
    left=$(ls -A "$work/killed" 2>/dev/null | tr '\n' ' ')
    err=$("$bin/relume-precompute" "$box" -o "$work/killed" "${args[@]}" 2>&1 >/dev/null)
    classify $? "$err"
    if [ $outcome = clear ] && grep -q "a complete cache already exists" <<<"$err"; then
        outcome=ok  # the kill came after the end: the cache must be the complete one
        left="complete: $left"
    fi
    if [ $outcome = ok ]; then
        outcome=accepted
        for f in "$work/full"/*; do cmp -s "$f" "$work/killed/$(basename "$f")" || outcome=silent; done
        [ "$(ls "$work/full")" = "$(ls "$work/killed")" ] || outcome=silent
    fi
    eval "$outcome=\$(( $outcome + 1 ))"
    note "kill -9 $i (left: $left): rerun $outcome ${err:0:200}"
done
row "kill -9 during a build, then a rerun (bit-identical = accepted)" $tried $clear $accepted $unclear $crash $silent

fi

if wanted writers; then
# --- two writers at once ---------------------------------------------------------------
tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
for i in 1 2 3 4 5; do
    rm -rf "$work/two"
    "$bin/relume-precompute" "$box" -o "$work/two" --threads 1 "${args[@]/128x96/256x192}" >/dev/null 2>&1 &
    pid=$!
    for _ in $(seq 1 3000); do [ -s "$work/two/.lock" ] && [ -e "$work/two/manifest.rlm" ] && break; sleep 0.01; done
    tried=$((tried + 1))
    err=$("$bin/relume-precompute" "$box" -o "$work/two" "${args[@]}" 2>&1 >/dev/null)
    classify $? "$err"
    grep -q "in use by PID $pid" <<<"$err" || { [ $outcome = clear ] && outcome=unclear; }
    [ $outcome = ok ] && outcome=silent
    eval "$outcome=\$(( $outcome + 1 ))"
    note "second writer $i: $outcome: $err"
    tried=$((tried + 1))
    wait $pid
    rc=$?
    if [ $rc -ge 128 ]; then outcome=crash
    elif [ $rc -ne 0 ]; then outcome=silent  # the first writer must not be disturbed
    elif "$bin/relume-inspect" "$work/two" verify >/dev/null 2>&1; then outcome=accepted
    else outcome=silent
    fi
    eval "$outcome=\$(( $outcome + 1 ))"
    note "first writer $i: $outcome"
done
row "two writers at once (the second refused, the first intact)" $tried $clear $accepted $unclear $crash $silent

fi

if wanted disks; then
# --- a full disk and a read-only file system ---------------------------------------------
mnt=$work/mnt
mkdir -p "$mnt"
if mount -t tmpfs -o size=3m tmpfs "$mnt" 2>/dev/null; then
    tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
    for res in 128x96 160x120 200x150; do
        tried=$((tried + 1))
        rm -rf "$mnt/c"
        err=$("$bin/relume-precompute" "$box" -o "$mnt/c" "${args[@]/128x96/$res}" 2>&1 >/dev/null)
        classify $? "$err"
        if [ $outcome = clear ]; then
            ls -A "$mnt/c" 2>/dev/null | grep -Eq '\.tmp$|^\.lock$' && outcome=silent
            [ -e "$mnt/c/manifest.rlm" ] && ! "$bin/relume-inspect" "$mnt/c" verify >/dev/null 2>&1 && outcome=silent
        elif [ $outcome = ok ]; then
            "$bin/relume-inspect" "$mnt/c" verify >/dev/null 2>&1 && outcome=accepted || outcome=silent
        fi
        eval "$outcome=\$(( $outcome + 1 ))"
        note "full disk $res: $outcome: $err; left: $(ls -A "$mnt/c" 2>/dev/null | tr '\n' ' ')"
    done
    row "full disk (3 MiB tmpfs; nothing left behind)" $tried $clear $accepted $unclear $crash $silent
    rm -rf "$mnt/c"
    cp -r "$cache" "$mnt/ro-cache"
    mount -o remount,ro "$mnt"
    tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
    for cmd in "precompute-new" "precompute-resume" "precompute-force" "player-out" "player-read"; do
        tried=$((tried + 1))
        case $cmd in
        precompute-new) err=$("$bin/relume-precompute" "$box" -o "$mnt/new" "${args[@]}" 2>&1 >/dev/null) ;;
        precompute-resume) err=$("$bin/relume-precompute" "$box" -o "$mnt/ro-cache" --resume "${args[@]}" 2>&1 >/dev/null) ;;
        precompute-force) err=$("$bin/relume-precompute" "$box" -o "$mnt/ro-cache" --force "${args[@]}" 2>&1 >/dev/null) ;;
        player-out) err=$("$bin/relume-player" "$cache" -o "$mnt/out_%04d.exr" --frames 1:1 --quiet 2>&1 >/dev/null) ;;
        player-read) err=$("$bin/relume-player" "$mnt/ro-cache" -o "$work/ro_%04d.exr" --frames 2:2 --quiet 2>&1 >/dev/null) ;;
        esac
        classify $? "$err"
        if [ $cmd = player-read ]; then  # reading a cache on a read-only disk must work
            if [ $outcome = ok ] && same_pixels "$work/ro_0002.exr" "$work/clean_0002.exr"; then outcome=accepted
            elif [ $outcome != crash ]; then outcome=silent
            fi
        else
            [ $outcome = ok ] && outcome=silent
        fi
        "$bin/relume-inspect" "$mnt/ro-cache" verify >/dev/null 2>&1 || outcome=silent
        eval "$outcome=\$(( $outcome + 1 ))"
        note "read-only $cmd: $outcome: $err"
    done
    umount "$mnt"
    row "read-only file system (writes refused, reads work, cache untouched)" $tried $clear $accepted $unclear $crash $silent
else
    row "full disk, read-only file system: skipped (no mount permission)" 0 0 0 0 0 0
fi

fi

if wanted memory; then
# --- absurd memory requests ------------------------------------------------------------------
tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
memory_case() {
    tried=$((tried + 1))
    local err
    err=$(timeout 120 "$@" 2>&1 >/dev/null)
    classify $? "$err"
    [ $outcome = ok ] && outcome=silent  # each of these must be refused up front
    eval "$outcome=\$(( $outcome + 1 ))"
    note "memory: $outcome: ${err:0:300}"
}
memory_case "$bin/relume-precompute" "$box" -o "$work/m" --resolution 65536x65536 --quiet
memory_case "$bin/relume-precompute" "$box" -o "$work/m" --resolution 1024x1024 --spp 1024 --quiet
memory_case "$bin/relume-precompute" "$box" -o "$work/m" --keys-box 0,0,0,1,1,1 --keys 1000 --trees-per-key 100000 --quiet
memory_case "$bin/relume-precompute" "$box" -o "$work/m" --keys-box 0,0,0,1,1,1 --keys 1000000 --threads 64 --quiet
memory_case "$bin/relume-precompute" "$box" -o "$work/m" --trees-per-key 1000000 --quiet
memory_case "$bin/relume-reference" "$box" -o "$work/m.exr" --resolution 65536x65536 --quiet
memory_case "$bin/relume-reference" "$box" -o "$work/m.exr" --resolution 40000x40000 --quiet
memory_case "$bin/relume-reference" "$box" -o "$work/m_%99999999d.exr" --resolution 8x8 --quiet
memory_case "$bin/relume-player" "$cache" -o "$work/m_%99999999d.exr" --quiet
memory_case "$bin/relume-player" "$cache" -o "$work/m_%-99999999d.exr" --quiet
memory_case "$bin/relume-inspect" "$cache" thumbs -o "$work/m.png" --size 1000000
memory_case "$bin/relume-inspect" "$cache" thumbs -o "$work/m.png" --columns 1000000000
row "absurd memory requests (each must be refused up front)" $tried $clear $accepted $unclear $crash $silent

fi

if wanted server; then
# --- relume-view under hostile clients -------------------------------------------------------
# Every byte 0x80-0xFF in the path (raw and %-escaped), the query and a JSON
# string, field name and body of every POST endpoint: each answered (4xx with
# a JSON error: clear; 2xx: accepted), the server alive after each (else a
# crash). Then 64 clients dribbling header bytes and 1000 idle sockets while
# 10 frames are asked for: each within 2 s (else a crash: starved).
tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
ulimit -n "$(ulimit -Hn)" 2>/dev/null
mkdir -p "$work/exports"
rm -f "$work/view.url"  # else the wait below could read an earlier run's URL
"$bin/relume-view" "$cache" --port 0 --quiet --export-dir "$work/exports" > "$work/view.url" 2> "$work/view.log" &
view=$!
for _ in $(seq 1 300); do [ -s "$work/view.url" ] && break; sleep 0.05; done
port=$(sed -n 's|http://127.0.0.1:\([0-9]*\)/|\1|p' "$work/view.url")
# raw REQUEST (printf %b escapes): the answer's status code, 0 for none.
raw() {
    local fd code
    exec {fd}<>"/dev/tcp/127.0.0.1/$port" 2>/dev/null || { echo 0; return; }
    printf '%b' "$1" >&"$fd"
    code=$(timeout 10 head -c 12 <&"$fd" 2>/dev/null | cut -c10-12)
    exec {fd}>&-
    echo "${code:-0}"
}
server_case() {
    tried=$((tried + 1))
    local code
    code=$(raw "$1")
    if ! kill -0 $view 2>/dev/null; then outcome=crash
    elif [ "$code" -ge 400 ] 2>/dev/null && [ "$code" -lt 500 ]; then outcome=clear
    elif [ "$code" -ge 200 ] 2>/dev/null && [ "$code" -lt 300 ]; then outcome=accepted
    else outcome=crash
    fi
    eval "$outcome=\$(( $outcome + 1 ))"
    note "server: $outcome: $code: ${1:0:120}"
    [ $outcome = crash ] && ! kill -0 $view 2>/dev/null && {
        "$bin/relume-view" "$cache" --port "$port" --quiet --export-dir "$work/exports" > /dev/null 2>> "$work/view.log" &
        view=$!; sleep 1; }
}
h='Host: x\r\nConnection: close'
if [ -n "$port" ]; then
    for b in $(seq 128 255); do
        x=$(printf '%02X' "$b") e="\\x$(printf '%02x' "$b")"
        server_case "GET /$e HTTP/1.1\r\n$h\r\n\r\n"
        server_case "GET /%$x HTTP/1.1\r\n$h\r\n\r\n"
        server_case "GET /api/info%$x?q=$e HTTP/1.1\r\n$h\r\n\r\n"
        for api in frame passes pick export grow; do
            for body in "{\"lights\":[{\"pos\":[0.8,1.6,0.9]}],\"session\":\"$e\"}" "{\"$e\":1}" "{\"lights\":$e}"; do
                len=$(printf '%b' "$body" | wc -c)
                server_case "POST /api/$api HTTP/1.1\r\n$h\r\nContent-Length: $len\r\n\r\n$body"
            done
        done
    done
    row "relume-view: bytes 0x80-0xFF in paths, queries, JSON strings, field names, bodies" $tried $clear $accepted $unclear $crash $silent
    tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
    idle=() slow=()
    for _ in $(seq 1 1000); do exec {fd}<>"/dev/tcp/127.0.0.1/$port" 2>/dev/null && idle+=($fd); done
    for _ in $(seq 1 64); do
        exec {fd}<>"/dev/tcp/127.0.0.1/$port" 2>/dev/null && { printf 'GET / HTTP/1.1\r\n' >&"$fd"; slow+=($fd); }
    done
    ( while :; do for fd in "${slow[@]}"; do printf 'X' >&"$fd" 2>/dev/null; done; sleep 0.5; done ) &
    dribble=$!
    for i in $(seq 1 10); do
        tried=$((tried + 1))
        t=$(curl -s -o "$work/siege.png" -w '%{http_code} %{time_total}' --max-time 30 -X POST \
            "http://127.0.0.1:$port/api/frame" -d '{"lights": [{"pos": [0.8, 1.6, 0.9]}]}')
        if [ "${t%% *}" = 200 ] && awk -v s="${t#* }" 'BEGIN { exit !(s < 2) }'; then outcome=accepted
        else outcome=crash
        fi
        eval "$outcome=\$(( $outcome + 1 ))"
        note "siege: frame $i: $outcome: $t (${#idle[@]} idle, ${#slow[@]} slow sockets)"
    done
    kill $dribble 2>/dev/null; wait $dribble 2>/dev/null
    for fd in "${idle[@]}" "${slow[@]}"; do exec {fd}>&-; done
    row "relume-view: a frame each beside 64 slow and 1000 idle clients (within 2 s)" $tried $clear $accepted $unclear $crash $silent
else
    row "relume-view: did not start ($(head -c 200 "$work/view.log"))" 1 0 0 0 1 0
fi
kill $view 2>/dev/null; wait $view 2>/dev/null

fi

if wanted links; then
# --- links planted at the names writers use ---------------------------------------------------
# A symbolic link to a victim file at every temporary and final name each
# writer may use: the victim must keep its bytes (else silent wrong); the
# writer either writes its file (accepted) or refuses in one line (clear).
tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
victim=$work/victim.txt
plant() {  # plant DIR NAME...: links to the victim at DIR/NAME, DIR/NAME.tmp, DIR/NAME.*.tmp
    local dir=$1 name; shift
    for name in "$@"; do
        ln -sf "$victim" "$dir/$name"; ln -sf "$victim" "$dir/$name.tmp"
        for n in 0 1 2 3; do ln -sf "$victim" "$dir/$name.$$.$n.tmp"; done
    done
}
link_case() {  # link_case WHAT COMMAND...: one writer run among planted links
    local what=$1 err rc; shift
    tried=$((tried + 1))
    echo precious > "$victim"
    err=$(timeout 300 "$@" 2>&1 >/dev/null)
    rc=$?
    classify $rc "$err"
    [ $outcome = ok ] && outcome=accepted
    [ "$(cat "$victim")" = precious ] || outcome=silent
    eval "$outcome=\$(( $outcome + 1 ))"
    note "links: $what: $outcome: ${err:0:200}"
}
out=$work/links-frames && rm -rf "$out" && mkdir -p "$out"
plant "$out" f_0001.exr f_0002.exr f_0001.png
link_case "player frames" "$bin/relume-player" "$cache" -o "$out/f_%04d.exr" --frames 1:2 --png --quiet
lc=$work/links-cache && rm -rf "$lc" && cp -r "$cache" "$lc"
plant "$lc" compact.rlc
link_case "compact part" "$bin/relume-compact" "$lc" --quiet
lc2=$work/links-cache2 && rm -rf "$lc2" && mkdir -p "$lc2"
# Links at a first build's temporaries only (a link at manifest.rlm makes the
# directory "not a cache": refused before anything is written).
for name in manifest.rlm.tmp segment-000000.rlb.tmp; do ln -sf "$victim" "$lc2/$name"; done
link_case "a new cache" "$bin/relume-precompute" "$box" -o "$lc2" --resolution 16x16 --trees-per-key 2 --quiet --no-sync
sh=$work/links-shards && rm -rf "$sh" && mkdir -p "$sh"
for k in 0 1; do
    "$bin/relume-precompute" "$box" -o "$sh/shard-$k" --resolution 16x16 --trees-per-key 2 \
        --shard "$k/2" --quiet --no-sync >/dev/null 2>&1
done
mkdir -p "$sh/merged"; plant "$sh/merged" manifest.rlm
link_case "merge" "$bin/relume-merge" "$sh/shard-0" "$sh/shard-1" -o "$sh/merged" --quiet
ex=$work/links-exports && rm -rf "$ex" && mkdir -p "$ex"
plant "$ex" x.exr view_export.exr view_0001.exr
"$bin/relume-view" "$cache" --port 0 --quiet --export-dir "$ex" > "$work/view2.url" 2>/dev/null &
view=$!
for _ in $(seq 1 300); do [ -s "$work/view2.url" ] && break; sleep 0.05; done
url=$(head -1 "$work/view2.url")
for name in '' '"name": "x", '; do
    tried=$((tried + 1))
    echo precious > "$victim"
    code=$(curl -s -o "$work/export.json" -w '%{http_code}' -X POST "${url}api/export" \
        -d "{$name\"lights\": [{\"pos\": [0.8, 1.6, 0.9]}]}")
    if [ "$(cat "$victim")" != precious ]; then outcome=silent
    elif [ "$code" = 200 ]; then outcome=accepted
    elif [ "${code:0:1}" = 4 ] || [ "${code:0:1}" = 5 ]; then outcome=clear
    else outcome=crash
    fi
    eval "$outcome=\$(( $outcome + 1 ))"
    note "links: view export ${name:-default name}: $outcome: $code $(head -c 200 "$work/export.json")"
done
kill $view 2>/dev/null; wait $view 2>/dev/null
row "links planted at writers' temporary and final names (the victim must keep its bytes)" $tried $clear $accepted $unclear $crash $silent

fi

if wanted outputs; then
# --- outputs checked before they are committed -----------------------------------------------
# relume-merge over a shard with one flipped byte: refused in one line (clear),
# or merged into a cache that verifies (accepted: the byte was outside every
# chunk); exit 0 with a merged cache verify refuses is silent wrong.
tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
om=$work/outputs-merge && rm -rf "$om" && mkdir -p "$om"
for k in 0 1; do
    "$bin/relume-precompute" "$box" -o "$om/shard-$k" --resolution 24x24 --trees-per-key 2 \
        --shard "$k/2" --quiet --no-sync >/dev/null 2>&1
done
for i in $(seq 1 12); do
    tried=$((tried + 1))
    rm -rf "$om/bad" "$om/merged" && cp -r "$om/shard-1" "$om/bad"
    seg=$(ls "$om/bad"/segment-*.rlb | head -1)
    size=$(stat -c %s "$seg")
    offset=$(( (size * i) / 13 ))
    byte=$(od -An -tu1 -j "$offset" -N1 "$seg" | tr -d ' ')
    printf "$(printf '\\%03o' $(( byte ^ 16 )))" | dd of="$seg" bs=1 seek="$offset" conv=notrunc 2>/dev/null
    err=$(timeout 120 "$bin/relume-merge" "$om/shard-0" "$om/bad" -o "$om/merged" --quiet 2>&1 >/dev/null)
    classify $? "$err"
    if [ $outcome = ok ]; then
        "$bin/relume-inspect" "$om/merged" verify >/dev/null 2>&1 && outcome=accepted || outcome=silent
    fi
    eval "$outcome=\$(( $outcome + 1 ))"
    note "outputs: merge, byte $offset of $(basename "$seg") flipped: $outcome: ${err:0:200}"
done
row "relume-merge over a shard with a flipped byte (refused, or a merged cache that verifies)" $tried $clear $accepted $unclear $crash $silent
# relume-compact over pixels of RGBE exponent 190, 200, 230, 255 (checksums
# resealed) and a writer fed values the reader refuses: the test cases, each
# a part that verifies and plays within tolerance, or a clear refusal.
out=$("$bin/relume_compact_tests" --gtest_filter='CompactExtreme.*' 2>&1)
rc=$?
out+=$'\n'$("$bin/relume_cache_format_tests" --gtest_filter='Compact.TheWriterRefusesWhatTheReaderWouldRefuse' 2>&1)
rc=$(( rc > $? ? rc : $? ))
note "$out"
passed=$(grep -c '^\[       OK \]' <<<"$out")
failed=$(grep -c '^\[  FAILED  \] .*(' <<<"$out")
if [ $rc -ge 128 ]; then row "relume-compact over extreme pixels (test cases)" 1 0 0 0 1 0
else row "relume-compact over pixels of RGBE exponent 190-255, a writer fed out-of-range factors (2 test cases)" $((passed + failed)) 0 "$passed" 0 0 "$failed"
fi

fi

if wanted files; then
# --- trajectory and key files ----------------------------------------------------------------
# Each must be refused up front in one line (exit 0 is silent wrong).
tried=0 clear=0 accepted=0 unclear=0 crash=0 silent=0
tf=$work/files && rm -rf "$tf" && mkdir -p "$tf"
file_case() {
    local what=$1 err; shift
    tried=$((tried + 1))
    err=$(timeout 120 "$@" 2>&1 >/dev/null)
    classify $? "$err"
    [ $outcome = ok ] && outcome=silent
    eval "$outcome=\$(( $outcome + 1 ))"
    note "files: $what: $outcome: ${err:0:300}"
}
truncate -s 1G "$tf/big.json" "$tf/big.csv"
printf '0x10,1,1\n' > "$tf/hex.csv"
printf '1e400,1,1\n' > "$tf/huge.csv"
printf '1,1,1,1,1\n' > "$tf/fields.csv"
echo '{"frames": [{"pos": [1, 1.5, 1], "colour": [1, 0, 0]}]}' > "$tf/colour.json"
echo '{"frames": [{"pos": [1, 1.5, 1], "intensity": "x"}]}' > "$tf/type.json"
echo '{"frames": [{"pos": [1, 1.5, 1]}], "fps": 24}' > "$tf/top.json"
head -c 200000 /dev/zero | tr '\0' '[' > "$tf/deep.json"
echo '{"keys": [{"pos": [1, 1.5, 1], "colour": [1, 0, 0]}]}' > "$tf/keys-colour.json"
echo '{"keys": [{"pos": [0x10, 1.5, 1]}]}' > "$tf/keys-hex.json"
awk 'BEGIN { for (i = 0; i < 6000000; ++i) print "1.25,1.5,1.125" }' > "$tf/long.csv"
for f in big.json big.csv hex.csv huge.csv fields.csv colour.json type.json top.json deep.json; do
    file_case "trajectory $f" "$bin/relume-player" "$cache" --trajectory "$tf/$f" -o "$tf/t_%04d.exr" --quiet
done
file_case "trajectory long.csv under ulimit -v 1000000" \
    bash -c "ulimit -v 1000000; exec \"$bin/relume-player\" \"$cache\" --trajectory \"$tf/long.csv\" -o \"$tf/t_%04d.exr\" --quiet"
for f in keys-colour.json keys-hex.json big.json deep.json; do
    file_case "keys $f" "$bin/relume-precompute" "$box" -o "$tf/k" --keys-json "$tf/$f" --resolution 8x8 --quiet --no-sync --force
done
rm -f "$tf/big.json" "$tf/big.csv" "$tf/long.csv"
row "trajectory and key files: huge, deep, hexadecimal, out of range, unknown fields (each refused)" $tried $clear $accepted $unclear $crash $silent

fi

echo
echo "| class | tried | clear error | accepted, sound | unclear error | crash | silent wrong |"
echo "| --- | --- | --- | --- | --- | --- | --- |"
printf '%s\n' "${table[@]}"
echo
echo "hostile-run: details in $log"
bad=$(printf '%s\n' "${table[@]}" | awk -F'|' '{ s += $6 + $7 + $8 } END { print s + 0 }')
[ "$bad" -eq 0 ]

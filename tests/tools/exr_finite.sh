#!/bin/sh
# exr_finite.sh EXR...: exit 0 when every file exists and no channel of any
# holds a NaN or an infinity, 1 otherwise.
# exr_finite.sh --list EXR...: prints the files that are missing, unreadable or
# hold a NaN or an infinity, one per line, and exits 0.
# Both read every file in one `iinfo --stats` (its NanCount and InfCount per
# channel): each start of OpenImageIO's tools costs 0.75 s, 0.4 s of it loading
# its ~250 libraries. Used by cli_fuzz.sh and tools/hostile/hostile-run.sh.
list=0
if [ "${1:-}" = --list ]; then list=1; shift; fi
[ "$#" -gt 0 ] || exit 0
# The files iinfo read whose every NaN and Inf count is 0, one per line.
good=$(iinfo --stats "$@" 2>/dev/null | awk '
    function done_file() { if (file != "" && counts > 0 && !broken) print file }
    / +: +[0-9]+ x +[0-9]+/ { done_file(); file = $0; sub(/ +: +[0-9]+ x +[0-9]+.*$/, "", file)
                             counts = 0; broken = 0; next }
    /(Nan|Inf)Count:/ { ++counts; for (i = 3; i <= NF; ++i) if ($i != "0") broken = 1 }
    END { done_file() }')
status=0
for f in "$@"; do
    if ! printf '%s\n' "$good" | grep -qxF -- "$f"; then
        status=1
        [ "$list" = 1 ] && printf '%s\n' "$f"
    fi
done
[ "$list" = 1 ] && exit 0
exit $status

#!/bin/sh
# exr_finite.sh EXR...: exit 0 when every file exists and no channel of any
# holds a NaN or an infinity (oiiotool --printstats counts them), 1 otherwise.
# Used by cli_fuzz.sh and tools/hostile/hostile-run.sh.
for f in "$@"; do
    [ -e "$f" ] || exit 1
    oiiotool "$f" --printstats 2>/dev/null | grep -E "(Nan|Inf)Count:" |
        grep -qvE "Count:( 0)+ *$" && exit 1
done
exit 0

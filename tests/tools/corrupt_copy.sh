#!/bin/sh
# corrupt_copy.sh SRC DST FILE OFFSET: copies the cache directory SRC to DST,
# then flips bit 6 of the byte at OFFSET of DST/FILE.
set -e
rm -rf "$2"
cp -r "$1" "$2"
byte=$(od -An -tu1 -j "$4" -N1 "$2/$3" | tr -d ' ')
printf "\\$(printf '%03o' $((byte ^ 64)))" | dd of="$2/$3" bs=1 seek="$4" conv=notrunc status=none

#!/bin/sh
# The library's device claim for the emulated firmware image: no heap and no floating-point
# symbol linked in (the same patterns as c/arm/check_device_build.sh, read from that file so
# there is one list), and its size. Usage: check_image.sh IMAGE.elf
# Prints: check_image: text=T data=D bss=B bytes (motion table M, code T-M); no heap, no floating point
set -eu

HERE=$(cd "$(dirname "$0")" && pwd)
ELF=$1
CHECK="$HERE/../c/arm/check_device_build.sh"
pattern() { sed -n "s/^$1='\(.*\)'\$/\1/p" "$CHECK"; }
HEAP=$(pattern HEAP)
FLOAT=$(pattern FLOAT)
if [ -z "$HEAP" ] || [ -z "$FLOAT" ]; then
    echo "check_image: cannot read the HEAP/FLOAT patterns from $CHECK" >&2
    exit 1
fi
bad=$(arm-none-eabi-nm "$ELF" | awk '{print $NF}' | grep -E "$HEAP|$FLOAT" || true)
if [ -n "$bad" ]; then
    echo "check_image: FAIL: heap/float symbols linked into $ELF: $(echo "$bad" | tr '\n' ' ')" >&2
    exit 1
fi
sizes=$(arm-none-eabi-size "$ELF" | tail -1)
text=$(echo "$sizes" | awk '{print $1}')
data=$(echo "$sizes" | awk '{print $2}')
bss=$(echo "$sizes" | awk '{print $3}')
table=$(arm-none-eabi-size -A "$ELF" | awk '$1 == ".motion_table" {print $2}')
table=${table:-0}
echo "check_image: text=$text data=$data bss=$bss bytes (motion table $table, code $((text - table)));" \
     "no heap, no floating point"

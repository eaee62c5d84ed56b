#!/bin/sh
# Proves the device claim: cross-compile the library for Cortex-M4 (nRF52, and as the common
# denominator of ESP32-class MCUs) and Cortex-M0+ (RP2040) with -ffreestanding -Os, link it into a
# minimal firmware, fail if any heap or floating-point symbol is linked in, print the code size.
# Usage: check_device_build.sh [OUT_DIR]. Gets gcc-arm-none-eabi first (ensure_toolchain.sh: apt-get
# install as root; as another user it stops with one line saying what to install).
set -eu

HERE=$(cd "$(dirname "$0")" && pwd)
C_DIR=$(dirname "$HERE")
OUT=${1:-$C_DIR/build/arm}
CC=arm-none-eabi-gcc
sh "$HERE/ensure_toolchain.sh"
mkdir -p "$OUT"

# -mfloat-abi=soft: any float or double arithmetic becomes a call to a libgcc helper
# (__aeabi_fadd, __aeabi_d2iz, ...), which the symbol check below can see.
COMMON="-mthumb -mfloat-abi=soft -std=c99 -ffreestanding -Os -ffunction-sections -fdata-sections
        -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Werror -I$C_DIR/include"
LINK="-nostartfiles --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections -Wl,-e,device_main"
HEAP='^(malloc|free|calloc|realloc|_malloc_r|_free_r|_calloc_r|_realloc_r|_sbrk|_sbrk_r|sbrk|__malloc_lock)$'
FLOAT='^(__aeabi_([fd][a-z0-9]*|[ul]?[il]2[fd])|__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|un)[sdt]f[23]|__float[a-z]*|__fix[a-z]*|__extendsfdf2|__truncdfsf2)$'

# Exit 1 and list the offenders if ELF contains heap or float symbols.
check_elf() {
    bad=$(arm-none-eabi-nm "$1" | awk '{print $NF}' | grep -E "$HEAP|$FLOAT" || true)
    if [ -n "$bad" ]; then
        echo "$bad" | tr '\n' ' '
        return 1
    fi
    return 0
}

build() { # cpu
    cpu=$1
    d="$OUT/$cpu"
    mkdir -p "$d"
    for src in poseaug_proto poseaug_proto_gen; do
        $CC -mcpu="$cpu" $COMMON -c "$C_DIR/src/$src.c" -o "$d/$src.o"
    done
    $CC -mcpu="$cpu" $COMMON -c "$HERE/device_smoke.c" -o "$d/device_smoke.o"
    $CC -mcpu="$cpu" $COMMON $LINK -o "$d/device_smoke.elf" "$d/device_smoke.o" "$d/poseaug_proto.o" "$d/poseaug_proto_gen.o"
    # The library (both objects, partially linked) may only need memcpy/memset (compilers emit
    # them for struct copies even in freestanding mode) and integer libgcc helpers (Thumb-1
    # switch tables and division on the M0+).
    arm-none-eabi-ld -r -o "$d/libposeaug_proto.o" "$d/poseaug_proto.o" "$d/poseaug_proto_gen.o"
    undef=$(arm-none-eabi-nm -u "$d/libposeaug_proto.o" | awk '{print $NF}' | sort -u \
            | grep -vE '^(memcpy|memset|__gnu_thumb1_case_[a-z]+|__aeabi_u?idiv(mod)?)$' || true)
    if [ -n "$undef" ]; then
        echo "check_device_build: FAIL ($cpu): library needs external symbols: $undef"
        exit 1
    fi
    if ! offenders=$(check_elf "$d/device_smoke.elf"); then
        echo "check_device_build: FAIL ($cpu): heap/float symbols linked in: $offenders"
        exit 1
    fi
    lib=$(arm-none-eabi-size "$d/libposeaug_proto.o" | tail -1)
    text=$(echo "$lib" | awk '{print $1}')
    data=$(echo "$lib" | awk '{print $2}')
    bss=$(echo "$lib" | awk '{print $3}')
    image=$(arm-none-eabi-size "$d/device_smoke.elf" | tail -1 | awk '{print $1 + $2}')
    echo "check_device_build: $cpu -Os: library text=$text data=$data bss=$bss bytes (flash $((text + data)));" \
         "linked firmware image $image bytes; no heap, no floating point"
}

build cortex-m4
build cortex-m0plus

# Self-test: a firmware that does use malloc and float must be rejected.
d="$OUT/selftest"
mkdir -p "$d"
$CC -mcpu=cortex-m4 $COMMON -Wno-pedantic $LINK -o "$d/bad.elf" "$HERE/bad_smoke.c"
if offenders=$(check_elf "$d/bad.elf"); then
    echo "check_device_build: FAIL: the checker did not flag heap/float use in bad_smoke.c"
    exit 1
fi
echo "check_device_build: self-test ok (bad_smoke.c flagged: $offenders)"

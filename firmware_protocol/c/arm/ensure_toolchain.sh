#!/bin/sh
# Makes sure the Arm cross compiler that check_device_build.sh needs is on PATH:
#   installed                     -> nothing
#   missing, root, apt-get there  -> apt-get install -y gcc-arm-none-eabi (Debian/Ubuntu package)
#   missing, not root             -> one line naming the package and the command, exit 1
#                                    (no sudo: a prompt would hang `make test` in CI and scripts)
#   missing, no apt-get           -> one line naming the toolchain, exit 1
# Needs only the shell, `id` and `apt-get`.
set -eu

CC=arm-none-eabi-gcc
PKG=gcc-arm-none-eabi
AGAIN="then run make test again"

if command -v "$CC" >/dev/null 2>&1; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "check_device_build: $CC is missing and apt-get is unavailable: install the Arm GNU toolchain ($CC)," \
         "$AGAIN, or run make test-python for the Python tests only" >&2
    exit 1
fi
if [ "$(id -u)" -ne 0 ]; then
    echo "check_device_build: $CC is missing: install the Debian package $PKG as root" \
         "(sudo apt-get install -y $PKG), $AGAIN" >&2
    exit 1
fi
echo "check_device_build: $CC missing, installing $PKG with apt-get"
if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq -o DPkg::Lock::Timeout=600 "$PKG" \
        >/dev/null; } || ! command -v "$CC" >/dev/null 2>&1; then
    echo "check_device_build: apt-get install -y $PKG failed (see above); install it by hand, $AGAIN" >&2
    exit 1
fi

#!/bin/sh
# Makes sure the tools the device checks need are on PATH. Usage: ensure_toolchain.sh [TOOL...]
# (default: arm-none-eabi-gcc, what check_device_build.sh needs; make test-firmware also asks for
# qemu-system-arm, which boots the firmware of firmware_protocol/qemu). For each tool:
#   installed                     -> nothing
#   missing, root, apt-get there  -> apt-get install of its Debian package (one call for all missing)
#   missing, not root             -> one line naming the package and the command, exit 1
#                                    (no sudo: a prompt would hang `make test` in CI and scripts)
#   missing, no apt-get           -> one line naming the tool, exit 1
# Debian packages: arm-none-eabi-gcc -> gcc-arm-none-eabi (with its recommended newlib);
# qemu-system-arm -> qemu-system-arm without recommends (28 packages, 15 MB to download, 78 MB
# installed; its recommends, the GTK display and firmware for other boards, would add 140
# packages and 750 MB that a headless emulated board does not use).
# Needs only the shell, `id` and `apt-get`.
set -eu

AGAIN="then run make test again"
[ "$#" -gt 0 ] || set -- arm-none-eabi-gcc

package() {
    case "$1" in
    arm-none-eabi-gcc) echo gcc-arm-none-eabi ;;
    qemu-system-arm) echo qemu-system-arm ;;
    *) echo "check_device_build: no Debian package known for $1" >&2; exit 2 ;;
    esac
}
# apt-get options per package (see above)
apt_options() {
    case "$1" in
    qemu-system-arm) echo "--no-install-recommends " ;;
    *) echo "" ;;
    esac
}
what() {
    case "$1" in
    arm-none-eabi-gcc) echo "the Arm GNU toolchain ($1)" ;;
    *) echo "$1" ;;
    esac
}

missing=""
for tool in "$@"; do
    command -v "$tool" >/dev/null 2>&1 || missing="$missing $tool"
done
[ -n "$missing" ] || exit 0
# shellcheck disable=SC2086  # word splitting of the tool list is the point
set -- $missing

if ! command -v apt-get >/dev/null 2>&1; then
    echo "check_device_build: $1 is missing and apt-get is unavailable: install $(what "$1")," \
         "$AGAIN, or run make test-python for the Python tests only" >&2
    exit 1
fi
if [ "$(id -u)" -ne 0 ]; then
    names="" pkgs="" cmds=""
    for tool in "$@"; do
        pkg=$(package "$tool")
        names="${names:+$names and }$tool"
        pkgs="${pkgs:+$pkgs }$pkg"
        cmds="${cmds:+$cmds && }sudo apt-get install -y $(apt_options "$pkg")$pkg"
    done
    if [ "$#" -eq 1 ]; then
        echo "check_device_build: $names is missing: install the Debian package $pkgs as root ($cmds), $AGAIN" >&2
    else
        echo "check_device_build: $names are missing: install the Debian packages $pkgs as root ($cmds), $AGAIN" >&2
    fi
    exit 1
fi
for tool in "$@"; do
    pkg=$(package "$tool")
    echo "check_device_build: $tool missing, installing $pkg with apt-get"
    # shellcheck disable=SC2046  # the options are zero or one word
    if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq -o DPkg::Lock::Timeout=600 \
            $(apt_options "$pkg") "$pkg" >/dev/null; } || ! command -v "$tool" >/dev/null 2>&1; then
        echo "check_device_build: apt-get install -y $pkg failed (see above); install it by hand, $AGAIN" >&2
        exit 1
    fi
done

"""Session fixture: the compiled C tools (built once; skipped only when no C compiler exists)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.firmware.c_build import build_c_tools, c_compiler


@pytest.fixture(scope="session")
def c_tools() -> dict[str, Path]:
    if c_compiler() is None:
        pytest.skip("no C compiler (cc, gcc or clang) on PATH: the C library and tools cannot be built")
    return build_c_tools()


@pytest.fixture(scope="session")
def qemu_image() -> Path:
    """The emulated firmware image (firmware_protocol/qemu), built when missing or stale;
    skipped when the emulator or the cross compiler is not installed (make test installs both)."""
    import shutil

    from poseaug_stream.stream.mock.qemu import QEMU, build_image

    for tool, package in ((QEMU, "qemu-system-arm"), ("arm-none-eabi-gcc", "gcc-arm-none-eabi"), ("cmake", "cmake")):
        if shutil.which(tool) is None:
            pytest.skip(f"package missing: {package} (make test-firmware installs the emulator and the cross "
                        f"compiler): the firmware cannot be built and booted")
    return build_image()

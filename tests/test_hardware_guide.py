"""docs/hardware.md stays true: its figures exist, the messages it quotes are the ones the code
prints, and its wrong-baud tool reads back what was sent when the speeds match."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from poseaug_stream.stream.sensor_flags import FLAGS

DOCS = Path(__file__).resolve().parents[1] / "docs"
GUIDE = (DOCS / "hardware.md").read_text()


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, DOCS / "hardware" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_figures_exist_and_are_pngs():
    for name in ("hardware_wiring.png", "sensor_placement.png"):
        assert f"images/{name}" in GUIDE
        assert (DOCS / "images" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("flag", ["not_valid", "acc_clipped"])
def test_quoted_sensor_warnings_are_the_code_s(flag):
    assert FLAGS[flag][1] in GUIDE


def test_quoted_baud_hint_is_the_code_s():
    from poseaug_stream.commands.stream import _DEVICE_BAUDS

    assert f"Devices send at {_DEVICE_BAUDS}" in GUIDE


def test_uart_misread_is_exact_at_matching_speeds_and_garbles_otherwise():
    misread = _tool("uart_misread").misread
    data = bytes(range(256))
    assert misread([data, data[::-1]], 921600, 921600) == data + data[::-1]
    assert misread([data], 115200, 115200, period_s=0.05) == data
    wrong = misread([data], 921600, 115200)
    assert len(wrong) < len(data) // 4 and wrong != data[:len(wrong)]  # 8x slower: fewer, different bytes

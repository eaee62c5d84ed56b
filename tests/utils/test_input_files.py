"""The input-path gate: what a path is, said in words, without opening (or blocking on) it."""

from __future__ import annotations

import os
import socket

import pytest

from poseaug_stream.errors import InputError
from poseaug_stream.utils.input_files import check_input_file, read_input_bytes, read_input_text


def _reason(fn, *args, **kwargs) -> str:
    with pytest.raises(InputError) as info:
        fn(*args, **kwargs)
    return str(info.value)


def test_regular_files_pass_and_symlinks_are_followed(tmp_path):
    f = tmp_path / "a.json"
    f.write_text("{}")
    (tmp_path / "link.json").symlink_to(f)
    assert check_input_file(f) == f
    assert read_input_text(tmp_path / "link.json") == "{}"


def test_each_kind_of_non_file_is_named(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(tmp_path / "sock"))
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    try:
        assert _reason(check_input_file, tmp_path / "missing", "model file") == f"{tmp_path / 'missing'}: no such model file"
        assert _reason(check_input_file, tmp_path) == f"{tmp_path}: is a directory"
        assert _reason(check_input_file, tmp_path / "fifo") == f"{tmp_path / 'fifo'}: is not a regular file (FIFO)"
        assert _reason(check_input_file, "/dev/zero") == "/dev/zero: is a device"
        assert _reason(check_input_file, tmp_path / "sock") == f"{tmp_path / 'sock'}: is not a regular file (socket)"
        assert _reason(check_input_file, tmp_path / "dangling").endswith("no such file")
        assert "parent is not a directory" in _reason(check_input_file, tmp_path / "file" / "x")
    finally:
        sock.close()


def test_reads_are_capped_and_never_touch_fifos_or_devices(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    assert _reason(read_input_bytes, tmp_path / "fifo").endswith("(FIFO)")  # returns at once, no writer needed
    assert _reason(read_input_bytes, "/dev/zero").endswith("is a device")
    big = tmp_path / "big.bvh"
    big.write_bytes(b"x" * 1001)
    assert "larger than 1000 bytes" in _reason(read_input_bytes, big, max_bytes=1000)
    assert read_input_bytes(big, max_bytes=1001) == b"x" * 1001


def test_text_must_be_utf8_unless_replaced(tmp_path):
    f = tmp_path / "t.toml"
    f.write_bytes(b"a = 1\n\xff\xfe")
    assert "is not UTF-8 text (byte 6" in _reason(read_input_text, f)
    assert read_input_text(f, errors="replace").startswith("a = 1\n\ufffd")


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_unreadable_file_says_permission_denied(tmp_path):
    f = tmp_path / "secret.json"
    f.write_text("{}")
    f.chmod(0)
    assert _reason(read_input_bytes, f).endswith("permission denied")

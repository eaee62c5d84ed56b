"""The schema is the single source: generated C and Python are up to date and agree with each other."""

from __future__ import annotations

import importlib.util
import re
import sys

import pytest

from poseaug_stream.stream.protocol import framing, layout
from poseaug_stream.stream.protocol import messages as m
from tests.firmware.c_build import FW_DIR


def load_generator():
    spec = importlib.util.spec_from_file_location("gen_protocol", FW_DIR / "tools" / "gen_protocol.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses resolve string annotations through sys.modules
    spec.loader.exec_module(mod)
    return mod


GEN = load_generator()


def c_macros() -> dict[str, int]:
    text = (FW_DIR / "c" / "include" / "poseaug_proto_gen.h").read_text()
    out = {k: int(v, 0) for k, v in re.findall(r"#define (PA_\w+) (0x[0-9A-F]+|\d+)u?\b", text)}
    out.update({k: int(v, 0) for k, v in re.findall(r"^\s+(PA_\w+) = (0x[0-9A-F]+|\d+),", text, re.M)})
    shifted = re.findall(r"#define (PA_\w+) \((0x[0-9A-F]+|\d+)u << (\d+)\)", text)
    out.update({k: int(v, 0) << int(b) for k, v, b in shifted})
    out.update({k: int(v) for k, v in re.findall(r"#define (PA_\w+) \((-\d+)\)", text)})
    return out


STATUS_MACRO = re.compile(r"#define (PA_(?:OK|FRAME_READY|ERR_\w+))\b")


def test_c_status_codes_and_the_python_enum_come_from_the_schema():
    c = c_macros()
    generated = STATUS_MACRO.findall((FW_DIR / "c" / "include" / "poseaug_proto_gen.h").read_text())
    assert generated == [f"PA_{s.name}" for s in m.CStatus]  # one define per enum member, schema order
    assert {f"PA_{s.name}": int(s) for s in m.CStatus} == {k: c[k] for k in generated}
    # the values device code and the golden vectors were built with
    assert (c["PA_OK"], c["PA_FRAME_READY"], c["PA_ERR_ARG"], c["PA_ERR_CRC"], c["PA_ERR_MALFORMED"]) == (0, 1, -1, -3, -8)
    assert m.CStatus is layout.CStatus and m.CStatus.ERR_TYPE == -7
    # no hand-made second copy in the library's own header
    assert STATUS_MACRO.findall((FW_DIR / "c" / "include" / "poseaug_proto.h").read_text()) == []


def test_generated_files_are_up_to_date():
    assert GEN.stale_outputs() == [], "run: python firmware_protocol/tools/gen_protocol.py"


def test_c_header_and_python_layout_agree():
    c = c_macros()
    assert c["PA_CRC_CHECK"] == layout.CRC_CHECK == 0x29B1
    assert c["PA_MAX_FRAME_LEN"] == framing.MAX_FRAME_LEN == 254
    assert c["PA_HEADER_LEN"] == framing.HEADER_LEN == 8
    assert c["PA_PROTO_VERSION_BYTE"] == framing.VERSION_BYTE == 0x10
    assert c["PA_QUAT_LSB_PER_UNIT"] == m.QUAT_LSB_PER_UNIT
    assert c["PA_ACC_LSB_PER_M_S2"] == m.ACC_LSB_PER_M_S2
    assert c["PA_GYRO_LSB_PER_RAD_S"] == m.GYRO_LSB_PER_RAD_S
    assert c["PA_IMU_SAMPLE_SENSORS_LEN"] == m.IMU_RECORD_LEN == 16
    assert c["PA_IMU_SAMPLE_SENSORS_LEN"] + c["PA_IMU_SAMPLE_SENSORS_OPT_LEN"] == m.IMU_RECORD_GYRO_LEN == 22
    for t in m.MsgType:
        assert c[f"PA_MSG_{t.name}"] == int(t)
    for name, site_id in m.SITE_IDS.items():
        assert c[f"PA_SITE_{name.upper()}"] == site_id
    for r in m.AckResult:
        assert c[f"PA_ACK_{r.name}"] == int(r)
    assert c["PA_SENSOR_VALID"] == m.STATUS_VALID and c["PA_SENSOR_ACCURACY_MASK"] == m.STATUS_ACCURACY_MASK
    assert c["PA_STATUS_FIXED_LEN"] == 18 and c["PA_DEVICE_INFO_FIXED_LEN"] == 16 and c["PA_ACK_FIXED_LEN"] == 4


def test_schema_validation_rejects_inconsistent_schemas(tmp_path):
    text = (FW_DIR / "schema.toml").read_text()
    broken = {
        "variable array not last": text.replace(
            '{ name = "site_ids", type = "u8", count = "sensor_count", doc = "site of each sensor, in sample order" },',
            '{ name = "site_ids", type = "u8", count = "sensor_count" },\n  { name = "extra", type = "u8" },'),
        "unknown type": text.replace('{ name = "rate_hz", type = "u16" }', '{ name = "rate_hz", type = "f32" }'),
        "frame too long": text.replace("max_sensors = 8", "max_sensors = 12"),
        "duplicate id": text.replace("id = 0x14", "id = 0x13"),
        "duplicate status code": text.replace("err_cobs = { value = -4,", "err_cobs = { value = -3,"),
        "error code not negative": text.replace("err_type = { value = -7,", "err_type = { value = 7,"),
        "status code not an integer": text.replace("err_crc = { value = -3,", 'err_crc = { value = "-3",'),
        "no status codes": text.replace("[status_codes]", "[status_codes_unused]"),
    }
    for what, variant in broken.items():
        assert variant != text, what
        path = tmp_path / "schema.toml"
        path.write_text(variant)
        with pytest.raises(GEN.SchemaError):
            GEN.load_schema(path)

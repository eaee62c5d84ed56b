"""The wearable <-> host wire protocol (firmware_protocol/PROTOCOL.md), host side.

Layouts come from ``firmware_protocol/schema.toml`` through the generated :mod:`.layout`, the
same source as the C device library. Quaternions are wxyz at every boundary; accelerations are
sensor-frame specific force in m/s^2; angular rates rad/s; device times microseconds.
"""

from poseaug_stream.stream.protocol.capture import (ImuCapture, decode_capture, encode_imu_arrays, encode_imu_raw,
                                                    encode_imu_sequence, encode_imu_sequence_frame,
                                                    imu_sample_from_sequence)
from poseaug_stream.stream.protocol.base import Decoder
from poseaug_stream.stream.protocol.decoder import StreamDecoder
from poseaug_stream.stream.protocol.framing import (CRC_CHECK, MAX_FRAME_LEN, MAX_WIRE_LEN, cobs_decode, cobs_encode,
                                                    crc16_ccitt_false, encode_frame)
from poseaug_stream.stream.protocol.hid import HidReassembler, hid_reports
from poseaug_stream.stream.protocol.messages import (SENSOR_SITES, SITE_IDS, SITE_NAMES, STATUS_ACC_CLIPPED,
                                                     STATUS_GYRO_CLIPPED, STATUS_STALE, STATUS_VALID, Ack, AckResult,
                                                     Command, CStatus, DeviceInfo, Frame, FrameError, ImuSample,
                                                     MsgType, Status, UnknownFrame, encode_message, encode_payload,
                                                     parse_frame)
from poseaug_stream.stream.protocol.sequence import SequenceTracker
from poseaug_stream.stream.protocol.stats import DecoderStats

__all__ = [
    "Ack", "AckResult", "CRC_CHECK", "CStatus", "Command", "Decoder", "DecoderStats", "DeviceInfo", "Frame",
    "FrameError", "HidReassembler", "ImuCapture", "ImuSample", "MAX_FRAME_LEN", "MAX_WIRE_LEN", "MsgType",
    "SENSOR_SITES", "SITE_IDS", "SITE_NAMES", "STATUS_ACC_CLIPPED", "STATUS_GYRO_CLIPPED", "STATUS_STALE",
    "STATUS_VALID", "SequenceTracker", "Status", "StreamDecoder", "UnknownFrame", "cobs_decode", "cobs_encode",
    "crc16_ccitt_false", "decode_capture", "encode_frame", "encode_imu_arrays", "encode_imu_raw",
    "encode_imu_sequence", "encode_imu_sequence_frame", "encode_message", "encode_payload", "hid_reports",
    "imu_sample_from_sequence", "parse_frame",
]

"""Adapters for off-the-shelf IMUs: each turns its vendor stream into :class:`ImuSample` records.

Decoders of the protocol's interface (:class:`~poseaug_stream.stream.protocol.base.Decoder`:
``feed(bytes) -> list[ImuSample]``, ``reset()``, ``stats``; no port, no clock), one sensor per
decoder; quaternions wxyz sensor-to-world, acceleration sensor-frame specific force.
"""

from poseaug_stream.stream.adapters.bno08x_rvc import Bno08xRvcDecoder
from poseaug_stream.stream.adapters.common import euler_zyx_deg_to_quat_wxyz
from poseaug_stream.stream.adapters.witmotion import WitMotionDecoder

__all__ = ["Bno08xRvcDecoder", "WitMotionDecoder", "euler_zyx_deg_to_quat_wxyz"]

"""Per-sensor status bits: counted per site, warned once, summarised in one line."""

from __future__ import annotations

import numpy as np

from poseaug_stream.stream.protocol.messages import STATUS_ACC_CLIPPED, STATUS_GYRO_CLIPPED, STATUS_STALE, STATUS_VALID
from poseaug_stream.stream.sensor_flags import SensorFlags

SITES = ("left_forearm", "right_forearm", "head")
V = STATUS_VALID


def test_each_flag_is_warned_once_and_counted_per_site():
    flags = SensorFlags(SITES)
    assert flags.observe(np.array([V, V, V], np.uint8)) == [] and flags.summary() is None
    first = flags.observe(np.array([V, V | STATUS_ACC_CLIPPED, 0], np.uint8))
    assert first == ["sensor 3 (head) not valid (the sensor did not answer: missing, unplugged or not started; "
                     "check its wiring)",
                     "sensor 2 (right_forearm) accelerometer clipped (an axis saturated: impacts beyond its range, "
                     "e.g. 8 g on a BNO085)"]
    assert flags.observe(np.array([V, V | STATUS_ACC_CLIPPED, 0], np.uint8)) == []  # said once
    new = flags.observe(np.array([V | STATUS_STALE | STATUS_GYRO_CLIPPED, V, 0], np.uint8))
    assert [w.split(")")[0] for w in new] == ["sensor 1 (left_forearm", "sensor 1 (left_forearm"]
    assert flags.observe(None) == []  # a source without status bits: all valid
    assert flags.as_json() == {"head": {"not_valid": 3}, "right_forearm": {"acc_clipped": 2},
                               "left_forearm": {"stale": 1, "gyro_clipped": 1}}
    assert flags.summary() == ("sensor status: head not valid in 3 of 5 samples; right_forearm acc clipped in 2 of 5 "
                               "samples; left_forearm stale in 1 of 5 samples; left_forearm gyro clipped in 1 of 5 "
                               "samples")

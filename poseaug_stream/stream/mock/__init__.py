"""The mock device: IMU files played through the protocol on a real pty, with fault injection.

Entry points: ``poseaug mock-device ...`` and ``python -m poseaug_stream.stream.mock ...``.

The names below are imported on first use (PEP 562): building the command line parser imports
``mock.cli`` for its options, and must not pay for the device and its scipy-based rotations.
"""

from __future__ import annotations

import importlib

_HOME = {"MockDevice": "device", "MockDeviceConfig": "device", "MockDeviceStats": "device",
         "FaultConfig": "faults", "FaultInjector": "faults", "load_replay": "files",
         "VirtualDeviceProcess": "virtual_device", "find_virtual_device": "virtual_device"}

__all__ = sorted(_HOME)


def __getattr__(name: str):
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)
    globals()[name] = value
    return value

"""A fake HID device: queued 64-byte input reports, recorded output reports, unplug on demand."""

from __future__ import annotations

from collections import deque

from poseaug_stream.stream.protocol.hid import hid_reports


class FakeHidDevice:
    """The device side shared by every transport the factory makes (a replug opens it again)."""

    def __init__(self) -> None:
        self.reports: deque[bytes] = deque()
        self.written: list[bytes] = []
        self.plugged = True
        self.opens = 0

    def send(self, wire: bytes) -> None:
        """Queue the stream bytes ``wire`` as input reports."""
        self.reports.extend(hid_reports(wire))

    def transport(self, config=None) -> "FakeHidTransport":
        return FakeHidTransport(self)


class FakeHidTransport:
    """:class:`poseaug_stream.stream.sources.hid.HidTransport` over a :class:`FakeHidDevice`."""

    def __init__(self, device: FakeHidDevice):
        self.device = device
        self.is_open = False

    def open(self) -> None:
        if not self.device.plugged:
            raise OSError("no such HID device")
        self.device.opens += 1
        self.is_open = True

    def read(self, timeout_ms: int) -> bytes:
        if not self.device.plugged:
            raise OSError("HID read error: device unplugged")
        if self.device.reports:
            return self.device.reports.popleft()
        return b""

    def write(self, report: bytes) -> None:
        if not self.device.plugged:
            raise OSError("HID write error: device unplugged")
        if len(report) != 64:
            raise ValueError(f"output reports are 64 bytes, got {len(report)}")
        self.device.written.append(bytes(report))

    def close(self) -> None:
        self.is_open = False


def hid_info(vendor_id: int, product_id: int, path: str = "/dev/hidraw0", manufacturer: str = "",
             product: str = "", interface: int = 0) -> dict:
    """One entry as ``hid.enumerate`` returns it (the keys the package reads)."""
    return {"vendor_id": vendor_id, "product_id": product_id, "path": path.encode(), "manufacturer_string": manufacturer,
            "product_string": product, "interface_number": interface}


class FakeHidBus:
    """``hid.enumerate`` over a list of :func:`hid_info` entries; plug/unplug by editing ``devices``."""

    def __init__(self, *devices: dict) -> None:
        self.devices = list(devices)
        self.calls = 0

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict]:
        self.calls += 1
        return [dict(d) for d in self.devices
                if vendor_id in (0, d["vendor_id"]) and product_id in (0, d["product_id"])]

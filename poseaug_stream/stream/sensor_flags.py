"""Per-sensor status bits of the samples a run received, counted and said once.

Each sensor of an ``imu_sample`` carries status bits (PROTOCOL.md, section 4): ``valid`` (the
sensor answered), ``stale`` (no new data: values repeated), ``acc_clipped`` / ``gyro_clipped`` (an
axis saturated, in the sensor or on the wire). The values are used as sent either way (a
missing sensor's slot cannot be filled from anywhere), but a user must hear about it: the
reference firmware sends a sensor that did not answer at boot as not valid in every sample,
and a clipped accelerometer corrupts the acceleration the model reads. :class:`SensorFlags`
counts them per site and returns a warning the first time each (site, flag) appears;
:meth:`SensorFlags.summary` is the end-of-run line. Pure: no logging, no clock.
"""

from __future__ import annotations

import numpy as np

from poseaug_stream.stream.protocol.messages import STATUS_ACC_CLIPPED, STATUS_GYRO_CLIPPED, STATUS_STALE, STATUS_VALID

#: flag name -> (test on the status bits, what it means for the user)
FLAGS = {
    "not_valid": (lambda st: (st & STATUS_VALID) == 0,
                  "not valid (the sensor did not answer: missing, unplugged or not started; check its wiring)"),
    "stale": (lambda st: (st & STATUS_STALE) != 0, "stale (no new data, values repeated: its report rate is "
                                                   "below the stream's)"),
    "acc_clipped": (lambda st: (st & STATUS_ACC_CLIPPED) != 0,
                    "accelerometer clipped (an axis saturated: impacts beyond its range, e.g. 8 g on a BNO085)"),
    "gyro_clipped": (lambda st: (st & STATUS_GYRO_CLIPPED) != 0,
                     "gyroscope clipped (an axis saturated: a turn faster than its range)"),
}


class SensorFlags:
    """Counts of :data:`FLAGS` per site over the samples seen."""

    def __init__(self, sites: tuple[str, ...]):
        self.sites = tuple(sites)
        self.samples = 0
        self.counts: dict[str, dict[str, int]] = {}

    def observe(self, status: np.ndarray | None) -> list[str]:
        """(S,) status bits of one sample in site order (None: all valid) -> warnings for the
        (site, flag) pairs seen for the first time."""
        self.samples += 1
        if status is None:
            return []
        st = np.asarray(status, np.uint8)
        if (st == STATUS_VALID).all():  # the common case on the per-frame path: one test, not one per flag
            return []
        new = []
        for flag, (test, meaning) in FLAGS.items():
            hit = test(st)
            if not hit.any():
                continue
            for i in np.flatnonzero(hit):
                per_site = self.counts.setdefault(self.sites[i], {})
                if flag not in per_site:
                    new.append(f"sensor {i + 1} ({self.sites[i]}) {meaning}")
                per_site[flag] = per_site.get(flag, 0) + 1
        return new

    def as_json(self) -> dict[str, dict[str, int]]:
        return {site: dict(flags) for site, flags in self.counts.items()}

    def summary(self) -> str | None:
        """One line for the end of the run, None when every sample was clean."""
        if not self.counts:
            return None
        parts = [f"{site} {flag.replace('_', ' ')} in {n} of {self.samples} samples"
                 for site, flags in self.counts.items() for flag, n in flags.items()]
        return "sensor status: " + "; ".join(parts)

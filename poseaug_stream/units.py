"""Physical constants of the project, in one place (SI units).

Two gravity numbers, because they are two different things:

- ``GRAVITY_M_S2`` is the world model's gravity: the synthesized IMUs, calibration, the physics
  stage and the pose pipeline all assume ``g = (0, -9.81, 0)`` (Y up). Standard gravity differs by
  0.03 %, far below an accelerometer's bias spread, so the choice matters for tests, not learning.
- ``STANDARD_GRAVITY_M_S2`` is the *unit* g as defined (9.80665 m/s^2): datasheets quote noise in
  mg or ug and devices report acceleration in g, so converting those to m/s^2 uses it.
"""

from __future__ import annotations

GRAVITY_M_S2 = 9.81
STANDARD_GRAVITY_M_S2 = 9.80665

"""The hardware guide's figures: the reference build's wiring and where the six sensors go.

``python docs/hardware/figures.py`` (re)writes ``docs/images/hardware_wiring.png`` and
``docs/images/sensor_placement.png``. The placement is computed, not drawn by hand: the SMPL mean
body in its rest T-pose (``poseaug_stream.body``) and the sensor points of
``poseaug_stream/imu/data/sites.json`` on it, the same points the virtual IMUs are made at.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

from poseaug_stream.body.kinematics import forward_kinematics  # noqa: E402
from poseaug_stream.body.skeleton import PARENTS, load_skeleton  # noqa: E402
from poseaug_stream.imu.sites import load_sites  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "images"
SDA, SCL, PWR, GND = "#1f77b4", "#ff7f0e", "#d62728", "#333333"


def _box(ax, x, y, w, h, title, pins, side, color="#f4f4f4"):
    """A board at (x, y) with ``pins`` [(name, colour)] along its ``side`` ('left'/'right');
    returns {pin name: (x, y)} of the pin ends."""
    ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.02", fc=color, ec="#555555", lw=1.2))
    ax.text(x + w / 2, y + h + 0.12, title, ha="center", va="bottom", fontsize=8.5, weight="bold")
    ends = {}
    for k, (name, col) in enumerate(pins):
        py = y + h - (k + 1) * h / (len(pins) + 1)
        px = x + w if side == "right" else x
        ax.plot([px], [py], "o", color=col, ms=4)
        ax.text(px + (-0.08 if side == "right" else 0.08), py, name, ha="right" if side == "right" else "left",
                va="center", fontsize=7)
        ends[name] = (px, py)
    return ends


def _wire(ax, a, b, color, lw=1.6, mx=None):
    """An orthogonal wire from pin a to pin b (out horizontally, then vertically at ``mx``, then in)."""
    mx = (a[0] + b[0]) / 2 if mx is None else mx
    ax.plot([a[0], mx, mx, b[0]], [a[1], a[1], b[1], b[1]], color=color, lw=lw, solid_capstyle="round")


def wiring(path: Path) -> None:
    fig, ax = plt.subplots(figsize=(11, 7.2))
    esp = _box(ax, 0.0, 3.2, 2.0, 2.4, "ESP32 DevKitC (esp32dev)",
               [("3V3", PWR), ("GND", GND), ("GPIO21 SDA", SDA), ("GPIO22 SCL", SCL)], "right", "#e8f0fe")
    ax.text(1.0, 3.0, "USB (CP2102/CH340 UART bridge)\nto the host: 921600 baud", ha="center", va="top", fontsize=7.5)
    mux_pins = [("VIN", PWR), ("GND", GND), ("SDA", SDA), ("SCL", SCL), ("A0-A2: GND", GND)]
    mux_in = _box(ax, 3.6, 3.0, 2.0, 2.8, "TCA9548A I2C mux", mux_pins, "left", "#fff4e5")
    for name, col in (("3V3", PWR), ("GND", GND), ("GPIO21 SDA", SDA), ("GPIO22 SCL", SCL)):
        _wire(ax, esp[name], mux_in[{"3V3": "VIN", "GPIO21 SDA": "SDA", "GPIO22 SCL": "SCL"}.get(name, name)], col)
    sites = [s.name for s in load_sites()]
    ch_x = 5.6
    for i, site in enumerate(sites):
        y = 7.0 - i * 1.25
        sd, sc = (ch_x, 5.55 - i * 0.42), (ch_x, 5.4 - i * 0.42)
        ax.plot(*sd, "o", color=SDA, ms=3)
        ax.plot(*sc, "o", color=SCL, ms=3)
        ax.text(ch_x - 0.08, sd[1] - 0.07, f"SD{i}/SC{i}", ha="right", va="center", fontsize=6.5)
        bno = _box(ax, 8.2, y - 0.95, 1.7, 0.9, f"BNO085 #{i + 1}: {site}",
                   [("VIN", PWR), ("GND", GND), ("SDA", SDA), ("SCL", SCL)], "left", "#eaf7ea")
        # each channel its own pair of vertical lanes, so no two channels share a line
        _wire(ax, sd, bno["SDA"], SDA, 1.2, mx=5.85 + 0.25 * i)
        _wire(ax, sc, bno["SCL"], SCL, 1.2, mx=5.95 + 0.25 * i)
        # power and ground bus along x = 7.4 (from the ESP32's 3V3 / GND)
        ax.plot([7.55, bno["VIN"][0]], [bno["VIN"][1]] * 2, color=PWR, lw=1.0)
        ax.plot([7.35, bno["GND"][0]], [bno["GND"][1]] * 2, color=GND, lw=1.0)
    bottom = 7.0 - 5 * 1.25 - 0.95 + 0.9 * 0.6
    ax.plot([7.55, 7.55], [bottom, 6.6], color=PWR, lw=1.0)
    ax.plot([7.35, 7.35], [bottom, 6.4], color=GND, lw=1.0)
    ax.plot([esp["3V3"][0] + 0.3, esp["3V3"][0] + 0.3, 7.55, 7.55], [esp["3V3"][1], 6.6, 6.6, 6.6], color=PWR,
            lw=1.0)
    ax.plot([esp["GND"][0] + 0.45, esp["GND"][0] + 0.45, 7.35], [esp["GND"][1], 6.4, 6.4], color=GND, lw=1.0)
    ax.text(0.0, 1.3, "The mux at 0x70 (A0-A2 to GND); 3.3 V and GND from the ESP32 to every board.\n"
                      "Each BNO085 sits alone on mux channel i at I2C address 0x4A (PS0 = PS1 = low: I2C mode),\n"
                       "mounted at site i (sites.json order). 400 kHz I2C; keep each channel's cable under ~1 m\n"
                       "(4-wire JST-SH / STEMMA QT leads), or drop to 100 kHz for longer runs to the shins.",
            fontsize=7.5, va="bottom")
    for k, (name, col) in enumerate((("SDA", SDA), ("SCL", SCL), ("3.3 V", PWR), ("GND", GND))):
        ax.plot([0.1 + k * 1.1, 0.5 + k * 1.1], [0.9, 0.9], color=col, lw=2)
        ax.text(0.55 + k * 1.1, 0.9, name, va="center", fontsize=7)
    ax.set_xlim(-0.3, 10.3)
    ax.set_ylim(-0.5, 7.6)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title("Reference build: ESP32 + TCA9548A + six BNO085 (firmware_protocol/examples/esp32_six_bno085)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def placement(path: Path) -> None:
    skel = load_skeleton("neutral")
    rot, joints = forward_kinematics(np.tile(np.eye(3), (24, 1, 1)), np.zeros(3), skel)
    sites = load_sites()
    pos = np.stack([joints[s.joint] + rot[s.joint] @ s.local_offset_m(skel) for s in sites])
    fig, axes = plt.subplots(1, 2, figsize=(11, 6.4), gridspec_kw={"width_ratios": [2.2, 1]})
    for ax, (h, v, title) in zip(axes, ((0, 1, "front (the body's left is on the right of the picture)"),
                                        (2, 1, "side, from the body's right (facing right)"))):
        sign = -1.0 if h == 0 else 1.0  # front view: the body's +x (left) drawn to the right, as seen from the front
        for j in range(1, 24):
            p = PARENTS[j]
            ax.plot(sign * -joints[[p, j], h] if h == 0 else joints[[p, j], h], joints[[p, j], v], color="#c9c9c9",
                    lw=9 if j in (1, 2, 4, 5, 3, 6, 9) else 6, solid_capstyle="round", zorder=1)
        ax.add_patch(plt.Circle(((sign * -joints[15, h]) if h == 0 else joints[15, h], joints[15, v] + 0.1), 0.1,
                                color="#c9c9c9", zorder=1))
        for i, (s, p) in enumerate(zip(sites, pos)):
            x = sign * -p[h] if h == 0 else p[h]
            ax.plot(x, p[v], "s", ms=10, color="#2a7de1", mec="black", zorder=3)
            if h == 0:
                dx = 0.25 if p[0] > 0 or s.name == "head" else -0.25
                dy = -0.12 if s.name == "pelvis" else 0.12
                ax.annotate(f"{i + 1} {s.name} (mux ch {i})", (x, p[v]), (x + dx, p[v] + dy), fontsize=8,
                            ha="left" if dx > 0 else "right", arrowprops={"arrowstyle": "-", "lw": 0.7}, zorder=4)
        ax.margins(0.12)  # the sensors sit on the skin, outside the bones' extent (the sacrum in the side view)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.text(0.03, 0.03, "In the T-pose: arms out, palms down, facing forward (+z). Forearms: back of the wrist, "
                          "80 % down the forearm. Shins: front of the tibia, just below the knee.\nHead: headband on "
                          "the forehead. Pelvis: belt at the sacrum. Number = sensor (sites.json order) = TCA9548A "
                          "channel + 1.", fontsize=8, va="bottom")
    fig.suptitle("Where the six sensors go (poseaug_stream/imu/data/sites.json on the SMPL mean body)", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    wiring(OUT / "hardware_wiring.png")
    placement(OUT / "sensor_placement.png")
    print(f"wrote {OUT / 'hardware_wiring.png'} and {OUT / 'sensor_placement.png'}")


if __name__ == "__main__":
    main()

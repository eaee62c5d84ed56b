"""PNG skeleton plots of SMPL motion, optionally overlaid on the source skeleton it came from.

One column per chosen frame, two rows: a front view (looking at the body from where its pelvis
faces in that frame) and a side view (from the body's left), both orthographic, metres, Y up, the
floor as a line at y = 0, each view centred on the pelvis. SMPL bones are coloured by side (left
blue, right red, centre black); the source skeleton is drawn under them in thick grey with its
mapped points as rings, so a retargeting bug (a twisted limb, a bone pointing elsewhere, feet
under the floor) shows at a glance. Retargeting matches bone directions, not lengths: the SMPL
joints sit off the rings by the difference in bone lengths.

A motion whose translation starts at 0 (a model's output: the root at the origin, not on its
legs) or whose feet are mostly under the floor is drawn lifted so its soles stand on y = 0, and
the title says by how much. Drawn with matplotlib's Agg canvas (no pyplot state) and written
atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from poseaug_stream.body.skeleton import JOINT_NAMES, PARENTS
from poseaug_stream.data.bvh.quality import sole_heights
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.utils.atomic import atomic_path

# Soles more than this under the floor (5th percentile over the clip) mean the motion is not
# on its legs (a root-relative output, a file with another floor): drawn lifted onto y = 0.
SUNK_M = 0.05


def _side_colour(j: int) -> str:
    name = JOINT_NAMES[j]
    return "tab:blue" if name.startswith("left") else "tab:red" if name.startswith("right") else "black"


def _view_axes(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal unit vectors (right-of-screen) for the front and side views of one frame."""
    left = joints[1] - joints[2]
    left[1] = 0.0
    n = np.linalg.norm(left)
    left = left / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])
    forward = np.cross(left, [0.0, 1.0, 0.0])
    # front view: the camera looks back at the body, so the body's left is on screen right
    return left, -forward


def choose_frames(num_frames: int, count: int = 4) -> list[int]:
    """``count`` frames spread evenly over the clip, away from its very ends."""
    count = max(1, min(count, num_frames))
    return [int(round(x)) for x in np.linspace(0.1, 0.9, count) * (num_frames - 1)]


def floor_lift_m(motion: MotionSequence, joints_m: np.ndarray) -> tuple[float, str]:
    """Vertical shift that stands the body on the floor for drawing, and why (``""``: none).

    Lifts (or lowers) so that the 5th percentile of the lowest sole over the clip is at y = 0
    when the translation starts at 0 (the root at the origin) or when that percentile is more
    than :data:`SUNK_M` under the floor; otherwise 0, so a jump or a climb stays as recorded.
    ``joints_m`` (T, 24, 3) is the motion's FK.
    """
    lowest = sole_heights(joints_m, motion.skeleton()).min(axis=(1, 2))
    ground = float(np.percentile(lowest, 5))
    if np.all(np.abs(motion.trans_m[0]) < 1e-6):
        return -ground, "translation starts at 0"
    if ground < -SUNK_M:
        return -ground, "feet under the floor"
    return 0.0, ""


def motion_figure(motion: MotionSequence, frames: Sequence[int] | None = None, source_joints: np.ndarray | None = None,
                  source_parents: np.ndarray | None = None, source_points: np.ndarray | None = None,
                  title: str | None = None, dpi: int = 100):
    """The figure of :func:`plot_motion` (a matplotlib Figure on an Agg canvas)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    frames = list(frames) if frames is not None else choose_frames(motion.num_frames)
    bad = [f for f in frames if not 0 <= f < motion.num_frames]
    if bad:
        raise ValueError(f"frames {bad} outside 0..{motion.num_frames - 1}")
    _, joints = motion.forward_kinematics()
    lift, why = floor_lift_m(motion, joints)
    up = np.array([0.0, lift, 0.0])
    joints = joints + up
    source_joints = None if source_joints is None else source_joints + up
    source_points = None if source_points is None else source_points + up
    fig = Figure(figsize=(2.6 * len(frames) + 0.4, 6.6), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(frames), squeeze=False, sharey=True)
    drawn_y, drawn_x = [], []
    for c, f in enumerate(frames):
        centre = joints[f, 0]
        views = _view_axes(joints[f])
        for r, (horiz, label) in enumerate(zip(views, ("front", "side (from its left)"))):
            ax = axes[r, c]

            def xy(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                return (p - centre) @ horiz, p[..., 1]

            if source_joints is not None and source_parents is not None:
                for j, p in enumerate(source_parents):
                    if p >= 0:
                        x, y = xy(source_joints[f, [p, j]])
                        ax.plot(x, y, color="0.65", lw=5, solid_capstyle="round", zorder=1)
                        drawn_x.append(x)
                        drawn_y.append(y)
            if source_points is not None:
                ok = np.isfinite(source_points[f]).all(axis=-1)
                x, y = xy(source_points[f, ok])
                ax.scatter(x, y, s=30, facecolors="none", edgecolors="tab:green", lw=1.0, zorder=3)
            for j in range(1, 24):
                x, y = xy(joints[f, [PARENTS[j], j]])
                ax.plot(x, y, color=_side_colour(j), lw=1.6, marker="o", ms=2.2, zorder=2)
                drawn_x.append(x)
                drawn_y.append(y)
            ax.axhline(0.0, color="tab:brown", lw=0.8)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=6)
            ax.grid(alpha=0.25)
            ax.set_title(f"frame {f} ({f / motion.fps:.2f} s), {label}", fontsize=7)
            ax.set_xlabel("across the body, its left to the right (m)" if r == 0 else
                          "along its facing direction (m)", fontsize=7)
        axes[0, c].set_ylabel("height, Y up (m)" if c == 0 else "", fontsize=7)
        axes[1, c].set_ylabel("height, Y up (m)" if c == 0 else "", fontsize=7)
    # one scale for every panel: at least a standing adult, more when the body reaches further
    xs = np.concatenate([np.ravel(x) for x in drawn_x])
    ys = np.concatenate([np.ravel(y) for y in drawn_y])
    half = max(0.9, float(np.nanmax(np.abs(xs))) + 0.1)
    lo, hi = min(-0.1, float(np.nanmin(ys)) - 0.1), max(2.0, float(np.nanmax(ys)) + 0.1)
    for ax in axes.ravel():
        ax.set_xlim(-half, half)
        ax.set_ylim(lo, hi)
    text = title or (f"{motion.name}: SMPL (colour: left blue, right red)" + (
        " over the source (grey, green rings = mapped points)" if source_joints is not None else ""))
    if why:
        text += f"\ndrawn {'lifted' if lift >= 0 else 'lowered'} {abs(lift):.2f} m to stand on the floor ({why})"
    fig.suptitle(text, fontsize=8)
    return fig


def plot_motion(motion: MotionSequence, path: str | Path, frames: Sequence[int] | None = None,
                source_joints: np.ndarray | None = None, source_parents: np.ndarray | None = None,
                source_points: np.ndarray | None = None, title: str | None = None, dpi: int = 100) -> Path:
    """Write a PNG of ``motion`` at ``frames`` (default: 4 spread over the clip) to ``path``.

    ``source_joints`` (T, J, 3) with ``source_parents`` (J,) draw the source skeleton under the
    SMPL one, ``source_points`` (T, 24, 3) its points mapped to SMPL joints; all in the motion's
    frame (metres, Y up), as :class:`poseaug_stream.data.bvh.retarget.RetargetResult` holds them.
    """
    fig = motion_figure(motion, frames, source_joints, source_parents, source_points, title, dpi)
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return path

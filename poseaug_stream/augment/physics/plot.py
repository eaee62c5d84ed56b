"""Figure of stage 2's support forces: what holds the body up, and how much of it is floor contact.

Stage 2 follows PoseAugment's softer contact model: instead of feet in hard contact with the
floor, any joint that is (almost) not moving may push (support far from the pelvis is cheaper),
and a residual force on the pelvis (the "hand of god", the root's actuation) supplies what the
joints do not. So the vertical forces on the feet alone sum to less than body weight while
walking, the rest coming from knees, hips, hands, the head ... and the residual.

Three panels: the vertical force under each foot over time (the contact forces a user expects
to read) against body weight; every vertical support stacked, feet, other joints and the
residual on the pelvis, whose sum is m (g + vertical acceleration of the centre of mass); the
body with its force arrows on a few frames (side view: the walking direction to the right, +Y up).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poseaug_stream.body.skeleton import JOINT_NAMES, PARENTS
from poseaug_stream.data.motion import MotionSequence
from poseaug_stream.errors import InputError
from poseaug_stream.utils.atomic import atomic_path
from poseaug_stream.units import GRAVITY_M_S2

# SMPL joints of each foot: ankle and toe joint (forces are stored for joints 1..23).
FOOT_JOINTS = {"left": (7, 10), "right": (8, 11)}
_COLORS = {"left": "tab:blue", "right": "tab:red", "other": "tab:green", "residual": "tab:orange", "feet": "0.72"}
SOFT_CONTACT_NOTE = ("PoseAugment's softer contact model: any joint that is almost still may push (cheaper the further "
                     "it is from the pelvis), and a residual force on the pelvis supplies the rest.\nOnly the feet's "
                     "share is contact with the floor. The sum is m (g + vertical acceleration of the centre of mass): "
                     "above body weight while the body is pushed up, below it while it falls.")


def foot_vertical_forces(forces_n: np.ndarray) -> dict[str, np.ndarray]:
    """(T, 23, 3) reaction forces at SMPL joints 1..23 -> {"left", "right"}: (T,) vertical N."""
    return {side: forces_n[:, [j - 1 for j in joints], 1].sum(axis=1) for side, joints in FOOT_JOINTS.items()}


@dataclass(frozen=True)
class VerticalSupport:
    """Vertical (world +Y) forces on an optimised motion, (T,) in newtons.

    ``residual_n`` is the root's linear actuation turned into the world frame, None when the
    motion has no ``torques_nm``. ``other_joints`` names the joints besides the feet that carry
    the most on average, largest first.
    """

    left_foot_n: np.ndarray
    right_foot_n: np.ndarray
    other_joints_n: np.ndarray
    residual_n: np.ndarray | None
    body_weight_n: float
    other_joints: tuple[str, ...]

    @property
    def feet_n(self) -> np.ndarray:
        return self.left_foot_n + self.right_foot_n

    @property
    def total_n(self) -> np.ndarray:
        """Every vertical support: m (g + a_com,y) when the dynamics hold."""
        joints = self.feet_n + self.other_joints_n
        return joints if self.residual_n is None else joints + self.residual_n


def vertical_support(motion: MotionSequence) -> VerticalSupport:
    """The vertical support forces of a motion written by stage 2 (``reaction_forces_n``
    (T, 23, 3) world frame; ``torques_nm`` (T, 75) whose first 3 entries are the residual force
    on the pelvis in the pelvis frame). Raises :class:`InputError` naming a missing or
    misshapen field."""
    src = motion.name or "motion"
    if "reaction_forces_n" not in motion.extras:
        raise InputError(src, "reaction_forces_n", "missing: run 'poseaug physics optimize' first")
    forces = np.asarray(motion.extras["reaction_forces_n"], dtype=np.float64)
    if forces.shape != (motion.num_frames, 23, 3):
        raise InputError(src, "reaction_forces_n", f"must be ({motion.num_frames}, 23, 3), got {forces.shape}")
    residual = None
    if "torques_nm" in motion.extras:
        tau = np.asarray(motion.extras["torques_nm"], dtype=np.float64)
        if tau.shape != (motion.num_frames, 75):
            raise InputError(src, "torques_nm", f"must be ({motion.num_frames}, 75), got {tau.shape}")
        # the root's linear generalised force is in the pelvis frame; the root's local rotation is global
        residual = np.einsum("tb,tb->t", motion.rotations[:, 0, 1, :], tau[:, :3])
    if not np.isfinite(forces).all() or (residual is not None and not np.isfinite(residual).all()):
        raise InputError(src, "reaction_forces_n", "holds non-finite values")
    fy = foot_vertical_forces(forces)
    feet = {j for joints in FOOT_JOINTS.values() for j in joints}
    others = [j for j in range(1, 24) if j not in feet]
    other_fy = forces[:, [j - 1 for j in others], 1]
    order = np.argsort(-other_fy.mean(axis=0))
    return VerticalSupport(fy["left"], fy["right"], other_fy.sum(axis=1), residual,
                           motion.skeleton().total_mass_kg * GRAVITY_M_S2,
                           tuple(JOINT_NAMES[others[i]] for i in order))


def pick_frames(fy: dict[str, np.ndarray], count: int) -> list[int]:
    """``count`` frames spread over the clip, nudged to single-support moments where there are."""
    T = len(next(iter(fy.values())))
    centers = np.linspace(0, T - 1, count + 2)[1:-1].astype(int)
    imbalance = np.abs(fy["left"] - fy["right"])
    half = max(T // (2 * (count + 1)) - 1, 0)     # windows do not overlap
    out = []
    for c in centers:
        lo, hi = max(c - half, 0), min(c + half + 1, T)
        out.append(int(lo + np.argmax(imbalance[lo:hi])))
    return out


def forward_axis(motion: MotionSequence, joints: np.ndarray) -> np.ndarray:
    """Unit horizontal (x, z) direction of travel (start to end), or the pelvis facing (+Z of
    the root) when the body stays in place."""
    d = joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]
    if np.linalg.norm(d) < 0.2:
        d = motion.rotations[0, 0][[0, 2], 2]
    n = np.linalg.norm(d)
    return d / n if n > 1e-9 else np.array([0.0, 1.0])


def _share(part: np.ndarray, sup: VerticalSupport) -> str:
    return f"{100 * part.mean() / sup.body_weight_n:.0f} %"


def forces_figure(motion: MotionSequence, frames: list[int] | None = None, title: str | None = None):
    """The figure of :func:`plot_forces` (matplotlib Figure on an Agg canvas) and the frames drawn."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    src = motion.name or "motion"
    sup = vertical_support(motion)
    forces = np.asarray(motion.extras["reaction_forces_n"], dtype=np.float64)
    mg = sup.body_weight_n
    t = np.arange(motion.num_frames) / motion.fps
    fy = {"left": sup.left_foot_n, "right": sup.right_foot_n}
    frames = pick_frames(fy, 4) if frames is None else [int(f) for f in frames]
    bad = [f for f in frames if not 0 <= f < motion.num_frames]
    if bad:
        raise InputError(src, "frames", f"{bad} outside 0..{motion.num_frames - 1}")
    _, joints = motion.forward_kinematics()

    fig = Figure(figsize=(11, 11), layout="constrained")
    FigureCanvasAgg(fig)
    ax, ax_all, ax_body = fig.subplots(3, 1, gridspec_kw={"height_ratios": [2.1, 2.3, 2.6]})

    # 1. the contact forces: what the floor pushes on each foot
    for side in ("left", "right"):
        ax.plot(t, fy[side] / mg, color=_COLORS[side], label=f"{side} foot (ankle + toes)")
    ax.plot(t, sup.feet_n / mg, color="k", lw=0.8, ls="--",
            label=f"both feet (mean {_share(sup.feet_n, sup)} of body weight)")
    ax.axhline(1.0, color="k", ls=":", lw=1.0, label="body weight")
    contact = motion.extras.get("foot_contact")
    if contact is not None and np.shape(contact) == (motion.num_frames, 2):
        for k, side in enumerate(("left", "right")):
            ax.fill_between(t, -0.08 - 0.06 * k, -0.03 - 0.06 * k, where=np.asarray(contact)[:, k] > 0.5,
                            color=_COLORS[side], alpha=0.35, lw=0, step="mid")
        ax.text(t[-1], -0.05, "kinematic foot contact  ", ha="right", va="center", fontsize=7, color="0.3")
    fb = motion.extras.get("physics_fallback")
    if fb is not None and np.any(fb):
        ax.plot(t[np.asarray(fb, bool)], np.zeros(int(np.sum(fb))), "kx", ms=4, label="fallback frame (no forces)")
    for f in frames:
        ax.axvline(t[f], color="0.7", lw=0.8)
    ax.set_title("Foot contact forces: vertical force from the floor on each foot", fontsize=10, loc="left")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("vertical force / body weight")
    ax.set_xlim(t[0], t[-1])
    ax.set_ylim(bottom=-0.15, top=max(1.25, float(np.max(sup.feet_n / mg)) + 0.1))
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    ax.grid(alpha=0.3)

    # 2. everything that holds the body up, stacked; the residual may pull down (negative)
    feet, upto = sup.feet_n / mg, (sup.feet_n + sup.other_joints_n) / mg
    names = ", ".join(n.replace("_", " ") for n in sup.other_joints[:3])
    ax_all.fill_between(t, 0.0, feet, color=_COLORS["feet"], lw=0, label=f"feet (mean {_share(sup.feet_n, sup)})")
    ax_all.fill_between(t, feet, upto, color=_COLORS["other"], alpha=0.55, lw=0,
                        label=f"other joints' support, mostly {names} (mean {_share(sup.other_joints_n, sup)})")
    if sup.residual_n is not None:
        ax_all.fill_between(t, upto, sup.total_n / mg, color=_COLORS["residual"], alpha=0.6, lw=0,
                            label=f"residual force on the pelvis, not a contact (mean {_share(sup.residual_n, sup)})")
        total_label = "total = m (g + vertical acceleration of the centre of mass)"
    else:
        total_label = "total of the joints (no torques_nm: the residual force on the pelvis is not shown)"
    ax_all.plot(t, sup.total_n / mg, color="k", lw=0.9, label=total_label)
    ax_all.axhline(1.0, color="k", ls=":", lw=1.0, label="body weight")
    ax_all.set_title("All vertical support: feet, other joints and the residual force", fontsize=10, loc="left")
    ax_all.text(0.0, -0.2, SOFT_CONTACT_NOTE, transform=ax_all.transAxes, va="top", fontsize=7.5, color="0.25")
    ax_all.set_xlabel("time (s)")
    ax_all.set_ylabel("vertical force / body weight")
    ax_all.set_xlim(t[0], t[-1])
    lo = min(0.0, float(np.min(sup.total_n / mg)) - 0.05)
    ax_all.set_ylim(lo, max(1.25, float(np.max(sup.total_n / mg)) + 0.1) + 0.45)  # room for the legend
    ax_all.legend(loc="upper left", fontsize=7.5, ncol=2)
    ax_all.grid(alpha=0.3)

    # 3. the body on the drawn frames with its force arrows
    arrow_m_per_n = 0.5 / mg          # an arrow of body weight is 0.5 m long
    fwd = forward_axis(motion, joints)
    shift = 0.0
    tau = np.asarray(motion.extras["torques_nm"], np.float64) if sup.residual_n is not None else None
    for f in frames:
        p = joints[f]
        along = p[:, [0, 2]] @ fwd
        xs = along - along[0] + shift
        ys = p[:, 1]
        for j in range(1, 24):
            ax_body.plot([xs[PARENTS[j]], xs[j]], [ys[PARENTS[j]], ys[j]], color="0.25", lw=1.5)
        ax_body.plot(xs, ys, "o", color="0.25", ms=2)
        arrows = [(j, forces[f, j - 1]) for j in range(1, 24)]
        if tau is not None:
            arrows.append((0, motion.rotations[f, 0] @ tau[f, :3]))
        for j, fj in arrows:
            if np.linalg.norm(fj) < 0.02 * mg:
                continue
            kind = ("residual" if j == 0 else "left" if j in FOOT_JOINTS["left"] else
                    "right" if j in FOOT_JOINTS["right"] else "other")
            f_along = fj[[0, 2]] @ fwd
            ax_body.annotate("", xy=(xs[j] + f_along * arrow_m_per_n, ys[j] + fj[1] * arrow_m_per_n),
                             xytext=(xs[j], ys[j]), arrowprops=dict(arrowstyle="->", color=_COLORS[kind], lw=1.4))
        ax_body.text(shift, ys.min() - 0.12, f"t = {t[f]:.2f} s", ha="center", va="top", fontsize=8)
        shift += 1.4
    ax_body.set_aspect("equal")
    ax_body.margins(y=0.12)
    ax_body.set_xlabel("forward, along the direction of travel (m, each pose re-centred on its pelvis)")
    ax_body.set_ylabel("up Y (m)")
    ax_body.set_title("forces on the frames marked in the top panel (an arrow of 0.5 m = body weight)", fontsize=9)
    kinds = (("left", "left foot"), ("right", "right foot"), ("other", "other joints"),
             ("residual", "residual on the pelvis"))
    ax_body.legend(handles=[Line2D([], [], color=_COLORS[k], lw=1.4, label=label) for k, label in kinds],
                   loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    ax_body.grid(alpha=0.3)
    fig.suptitle(title or f"{src}: vertical support forces from stage 2 (body weight m g = {mg:.0f} N)")
    return fig, frames


def plot_forces(motion: MotionSequence, path: str | Path, frames: list[int] | None = None,
                title: str | None = None) -> list[int]:
    """Write the force figure of an optimised motion to ``path`` (PNG); returns the frames drawn."""
    fig, frames = forces_figure(motion, frames, title)
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    return frames

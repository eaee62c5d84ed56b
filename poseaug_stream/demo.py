"""The end-to-end demo behind ``poseaug demo``: generated motion -> virtual IMUs -> live capture.

Every stage it calls is the library's public path, so the demo doubles as a smoke test.

1. **Offline**: each kind of generated motion -> noisy sensor-frame virtual IMUs -> plots.
2. **Live**: the motions become one capture session (sensors strapped on at random mounting
   rotations, orientations in a z-up inertial frame facing a random heading, realistic noise,
   a calibration preamble: reference sensor held on the body axes, then a T-pose), played by the
   mock device (its own process) on a real pty at ``speed`` x real time. The host streams it
   with the serial source, runs the guided calibration on the preamble, steps the ONNX online
   TransPose (``models/transpose_online_captured.onnx``; without it, the no-network sensor-bone view)
   frame by frame, records, and prints the live rate, latency and pose error against the
   ground truth. Afterwards it checks the accounting (sent = received + dropped), the
   recovered mountings, and the pose error of the same model run offline on the same data with
   the true calibration (the live path should add nothing).

Outputs in ``out_dir``: ``<kind>.npz``, ``<kind>_imu.npz``, ``<kind>_imu.png``, ``summary.json``,
``summary.md``; live: ``live_session_imu.npz`` (what the device sent), ``live_recording.npz``
(+ ``.raw``), ``live_calibration.json``, ``live_device.json``, ``live_report.json``, ``live.png``.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from poseaug_stream.utils.atomic import atomic_path, atomic_write_json, atomic_write_text
from poseaug_stream.utils.markdown import table_lines

log = logging.getLogger(__name__)


def run_demo(out_dir: str | Path, kinds: list[str], seconds: float = 10.0, seed: int = 0, live: bool = True,
             speed: float = 1.0, model: str | Path | None = None, echo=print, realtime: bool = False) -> dict:
    """Run the demo into ``out_dir`` and return the summary dict (``text`` holds the printable part).
    ``echo`` prints live progress (calibration prompts, the status line)."""
    from poseaug_stream.data.procedural import generate_motion
    from poseaug_stream.data.motion import save_motion
    from poseaug_stream.imu.noise import NoiseConfig, add_imu_noise
    from poseaug_stream.imu.plot import plot_imu
    from poseaug_stream.data.imu_sequence import save_imu
    from poseaug_stream.imu.synth import synthesize_imu

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows, motions = [], []
    t0 = time.perf_counter()
    for i, kind in enumerate(kinds):
        motion = generate_motion(kind, seconds=seconds, seed=seed + i)
        motions.append(motion)
        save_motion(out / f"{kind}.npz", motion)
        clean = synthesize_imu(motion, frame="sensor")
        noisy = add_imu_noise(clean, NoiseConfig(), seed=seed + i)
        save_imu(out / f"{kind}_imu.npz", noisy)
        plot_imu(noisy, out / f"{kind}_imu.png")
        acc_norm = np.linalg.norm(noisy.acc_m_s2, axis=-1)
        _, joints = motion.forward_kinematics()
        rows.append({
            "kind": kind, "frames": motion.num_frames, "fps": motion.fps,
            "path_length_m": float(np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1).sum()),
            "root_rise_m": float(joints[-1, 0, 1] - joints[0, 0, 1]),
            "acc_norm_mean_m_s2": dict(zip(noisy.sites, np.round(acc_norm.mean(0), 3).tolist())),
            "acc_norm_max_m_s2": dict(zip(noisy.sites, np.round(acc_norm.max(0), 3).tolist())),
            "noise_rms_m_s2": float(np.sqrt(np.mean((noisy.acc_m_s2 - clean.acc_m_s2) ** 2))),
        })
    offline_s = time.perf_counter() - t0
    # |acc|: the norm of the sensor-frame specific force (gravity included, so ~9.8 standing)
    table = table_lines(
        ["kind", "frames", "path (m)", "root rise (m)", "mean |acc| pelvis (m/s²)", "max |acc| left forearm (m/s²)"],
        [[r["kind"], r["frames"], f"{r['path_length_m']:.2f}", f"{r['root_rise_m']:.2f}",
          f"{r['acc_norm_mean_m_s2']['pelvis']:.2f}", f"{r['acc_norm_max_m_s2']['left_forearm']:.2f}"] for r in rows])
    lines = ["# poseaug demo", "", f"{len(rows)} generated motions, {seconds:g} s each, in {offline_s:.1f} s", "",
             "Acceleration: the norm of the sensor-frame specific force of the noisy virtual IMUs "
             "(gravity included: 9.81 m/s² standing still).", "", *table]
    summary = {"motions": rows, "offline_s": offline_s, "out_dir": str(out)}
    if live and motions:
        report = run_live(out, motions, seed=seed, speed=speed, model=model, echo=echo, realtime=realtime)
        summary["live"] = report
        lines += ["", *live_lines(report)]
    summary["elapsed_s"] = time.perf_counter() - t0
    text = "\n".join(lines) + "\n"
    atomic_write_json(out / "summary.json", summary)
    atomic_write_text(out / "summary.md", text)
    summary["text"] = text + f"\nwrote {out}/summary.md, summary.json" + (
        ", live_report.json, live.png" if "live" in summary else "") + f" in {summary['elapsed_s']:.0f} s\n"
    return summary


# ------------------------------------------------------------------------------------------ live


def run_live(out: Path, motions: list, seed: int = 0, speed: float = 1.0, model=None, echo=print,
             realtime: bool = False) -> dict:
    """The live part of the demo (see the module docstring); returns its report."""
    from poseaug_stream.stream.inference import DEFAULT_MODEL, load_estimator
    from poseaug_stream.stream.mock.harness import public, run_session
    from poseaug_stream.stream.mock.scenario import capture_session, inertial_frame, random_mounting

    rng = np.random.default_rng(seed)
    session = capture_session(motions, random_mounting(seed), inertial_frame(float(rng.uniform(0, 360)), "z"),
                              seed=seed)
    estimator = load_estimator(model)
    if getattr(estimator, "name", "") == "sensor-bones":
        echo(f"live: {DEFAULT_MODEL.name} not found, using the no-network sensor-bone view")
    fps = session.imu.fps
    echo(f"live: mock device playing {session.imu.num_frames} frames ({session.imu.num_frames / fps:.0f} s: "
         f"calibration, then {', '.join(m.name for m in motions)}) at x{speed:g} on a pty")
    report = run_session(session, out, estimator, speed=speed, echo=lambda t: echo(f"live: {t}"), realtime=realtime)
    collector = report["_collector"]
    if collector.index:
        _plot_live(out / "live.png", report, collector, session)
    return public(report)


# The SIP error as DIP-IMU and TransPose define it, said on the plot where the number is shown.
SIP_MEANING = ("SIP error: mean global rotation error of the upper arms and thighs (SMPL shoulders and hips), "
               "the joints no sensor is on")


def _plot_live(path: Path, report: dict, collect, session) -> None:
    """Write :func:`live_figure` to ``path`` (PNG) atomically."""
    fig = live_figure(report, collect, session)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def live_figure(report: dict, collect, session):
    """Pose error over time (live and offline) with the session's segments named above it, the
    latency histogram and the counters. ``collect`` holds per output the session frame
    ``index``, the pose ``local`` (24, 3, 3) and ``latency_s``; ``session`` the ``imu.fps``,
    ``truth_local`` (T, 24, 3, 3) and ``segments`` (name, start, stop frames). Returns a
    matplotlib Figure on an Agg canvas (no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.transforms import blended_transform_factory

    from poseaug_stream.body.joint_sets import SIP_JOINTS
    from poseaug_stream.body.kinematics import local_to_global
    from poseaug_stream.body.rotations import angle_between

    sip = list(SIP_JOINTS)
    idx = np.array(collect.index)
    fps = session.imu.fps
    ok = (idx >= 0) & (idx < len(session.truth_local))
    truth = local_to_global(session.truth_local[idx[ok]])

    def sip_err(local):
        return np.degrees(angle_between(local_to_global(local)[:, sip], truth[:, sip])).mean(-1)

    fig = Figure(figsize=(10, 8.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots(3, 1, gridspec_kw={"height_ratios": [3, 2, 0.55]})
    ax[0].plot(idx[ok] / fps, sip_err(np.stack(collect.local).astype(np.float64)[ok]), lw=0.8, label="live")
    offline = report.get("pose", {}).get("_offline")
    if offline is not None:
        ax[0].plot(idx[ok] / fps, sip_err(offline[idx[ok]]), lw=0.8, ls="--", label="offline, true calibration")
    # Segment names sit in a band above the plot (x in seconds, y in axes units), so neither the
    # curves nor the legend inside the plot can cover them.
    above = blended_transform_factory(ax[0].transData, ax[0].transAxes)
    for k, (name, a, b) in enumerate(session.segments):
        ax[0].axvspan(a / fps, b / fps, alpha=0.05 if name in ("align", "tpose") else 0.0, color="k")
        if k:
            ax[0].axvline(a / fps, color="0.6", lw=0.6)
        ax[0].text((a + b) / 2 / fps, 1.01, name, ha="center", va="bottom", fontsize=8, transform=above)
    ax[0].set_xlabel("device time (s)")
    ax[0].set_ylabel("SIP error (deg)")
    mean = report.get("pose", {}).get("mean", {})
    live_sip, off_sip = mean.get("live_sip_deg", float("nan")), mean.get("offline_sip_deg", float("nan"))
    ax[0].set_title(f"pose error vs ground truth, {report['estimator']}: mean SIP error live {live_sip:.1f} deg, "
                    f"offline {off_sip:.1f} deg\n{SIP_MEANING}", fontsize=9, pad=16)
    ax[0].legend(loc="upper right", fontsize=8)
    lat_ms = np.array(collect.latency_s) * 1e3
    s = report["stream"]
    if lat_ms.size:
        ax[1].hist(lat_ms, bins=np.logspace(np.log10(max(lat_ms.min(), 0.05)), np.log10(lat_ms.max() + 1e-3), 60))
        ax[1].set_xscale("log")
        for p, style in ((50, "-"), (99, "--")):
            v = s.get(f"latency_p{p}_ms")
            if v:
                ax[1].axvline(v, color="k", ls=style, lw=0.8, label=f"p{p} {v:.2f} ms")
        ax[1].legend(fontsize=8)
    ax[1].set_xlabel("latency, byte arrival to pose out (ms)")
    ax[1].set_ylabel("frames")
    ax[2].axis("off")
    acc = report["accounting"]
    cal = report.get("calibration", {})
    text = [f"rate {s['rate_hz'] or float('nan'):.1f} Hz (x{report['speed']:g}); frames sent {acc['sent']}, received "
            f"{acc['received']}, dropped {acc['dropped']} (exact: {acc['exact']}); CRC errors {s['crc_errors']}, "
            f"reconnects {s['reconnects']}",
            "mounting error (deg): " + ", ".join(f"{k} {v:.2f}" for k, v in cal.get("mounting_error_deg", {}).items())]
    ax[2].text(0.0, 1.0, "\n".join(text), va="top", family="monospace", fontsize=8, transform=ax[2].transAxes)
    return fig


def live_lines(report: dict) -> list[str]:
    """The live part of ``summary.md``."""
    s, acc = report["stream"], report["accounting"]
    lines = ["## Live capture through the mock device", "",
             f"- model: {report['estimator']}; played x{report['speed']:g} in {report['wall_s']:.1f} s; "
             f"capture thread {report['stream']['scheduling']}",
             f"- rate {s['rate_hz'] or float('nan'):.1f} Hz, latency (byte arrival to pose out) p50 {s['latency_p50_ms']} ms, "
             f"p99 {s['latency_p99_ms']} ms, max {s['latency_max_ms']} ms",
             f"- frames: sent {acc['sent']} = received {acc['received']} + dropped {acc['dropped']}: "
             f"{'exact' if acc['exact'] else 'MISMATCH'}; CRC errors {s['crc_errors']}, reconnects {s['reconnects']}"]
    cal = report.get("calibration")
    if cal:
        errs = cal["mounting_error_deg"]
        lines.append(f"- calibration: mounting recovered within {max(errs.values()):.2f} deg "
                     f"(heading/tilt of the inertial frame {cal['r_gi_error_deg']:.2f} deg)")
    pose = report.get("pose")
    if pose and pose["mean"]:
        m = pose["mean"]
        lines += [f"- pose error vs ground truth: live SIP {m['live_sip_deg']:.2f} deg, angular "
                  f"{m['live_ang_deg']:.2f} deg, position {m['live_pos_cm']:.2f} cm; offline (true calibration, "
                  f"no wire) SIP {m['offline_sip_deg']:.2f}, angular {m['offline_ang_deg']:.2f} deg, position "
                  f"{m['offline_pos_cm']:.2f} cm",
                  f"- the model re-run on the live inputs reproduces the live poses to "
                  f"{pose['replay_max_abs_diff']:.1e}"]
    return lines

"""What a study found: ``results.json``, the markdown table, the plots, the measured costs.

Table convention (as the paper's): the NoAug row gives absolute errors; every other row the
change relative to NoAug *trained with the same seed*, ``100 (x_arm - x_noaug) / x_noaug`` %,
then mean +- sample standard deviation over the seeds (negative = lower error than NoAug).
An arm with ``compare_to`` is relative to that noaug arm instead (marked "vs ..."); in a suite,
the reference row (NoAug trained on a whole corpus) is relative to the basic set's NoAug.
The plots show absolute errors against the augmentation factor (0 = no copies).

Costs: each unit's wall time and CPU time (this process plus finished child processes, e.g. the
physics workers) from ``state.json``, and per-unit-of-work rates (TransPose and VAE CPU seconds
per training frame and epoch, generation and physics CPU seconds per output frame) that
:func:`estimate_study` multiplies out for a config's sizes.
"""

from __future__ import annotations

import math
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from poseaug_stream.mocap.evaluate import METRIC_LABELS
from poseaug_stream.study.arms import parse_source_tag
from poseaug_stream.study.record import RESULTS_FILE, StudyRecord
from poseaug_stream.utils.atomic import atomic_path, atomic_write_json, atomic_write_text
from poseaug_stream.utils.machine import cpu_model

RESULTS_FORMAT = "poseaug_stream.experiment_results"  # a file format name: kept when the code moved to study/
TABLE_FILE = "results.md"
TEST_SETS = ("test", "dip")
TEST_SET_LABELS = {"test": "held-out test clips, synthetic IMU", "dip": "DIP-IMU test split (real IMU)"}
SHORT_LABELS = {"sip_deg": "SIP err (deg)", "ang_deg": "Ang err (deg)", "pos_cm": "Pos err (cm)",
                "mesh_cm": "Mesh err (cm)", "jitter": "Jitter (100 m/s^3)", "tran_err_1s_cm": "Tran err 1 s (cm)"}


def machine_info() -> dict[str, Any]:
    """The machine a study ran on (for the committed results)."""
    import torch

    cpu = cpu_model()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"platform": platform.platform(), "python": platform.python_version(), "torch": torch.__version__,
            "cpu": cpu, "usable_cores": cores, "load_average": [round(x, 2) for x in os.getloadavg()]}


def _mean_std(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=np.float64)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0, "n": int(len(a))}


def paired_change_by_seed(runs: list[dict[str, Any]], key: str, ref: str, test_set: str, metric: str) -> dict[int, float]:
    """Seed -> ``100 (x_key - x_ref) / x_ref`` % for every seed both variants have a done run of."""
    done = [r for r in runs if r.get("status") == "done" and isinstance(r.get(test_set), dict)]
    base = {r["seed"]: r[test_set] for r in done if r["variant"] == ref}
    return {r["seed"]: 100.0 * (r[test_set][metric] - base[r["seed"]][metric]) / base[r["seed"]][metric] for r in done
            if r["variant"] == key and r[test_set].get(metric) is not None and r["seed"] in base
            and base[r["seed"]].get(metric)}


def paired_change(runs: list[dict[str, Any]], key: str, ref: str, test_set: str, metric: str) -> list[float]:
    """``100 (x_key - x_ref) / x_ref`` % for every seed both variants have a done run of."""
    return list(paired_change_by_seed(runs, key, ref, test_set, metric).values())


def summarize(runs: list[dict[str, Any]], variant_keys: list[str], baseline: str | dict[str, str], test_set: str,
              metrics: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Per variant: ``abs`` (mean/std/n of each metric over seeds) and ``rel`` (paired % change to
    ``baseline``, or to ``baseline[key]`` when it maps variant keys to the key they compare to;
    none for a variant compared to nothing). ``runs`` rows: ``variant``, ``seed``, ``status`` and
    ``test_set`` metric dicts."""
    done = [r for r in runs if r.get("status") == "done" and isinstance(r.get(test_set), dict)]
    out: dict[str, dict[str, Any]] = {}
    for key in variant_keys:
        rows = [r for r in done if r["variant"] == key]
        if not rows:
            continue
        ref = baseline.get(key) if isinstance(baseline, dict) else baseline
        entry: dict[str, Any] = {"n": len(rows), "seeds": sorted(r["seed"] for r in rows), "abs": {}, "rel": {}}
        for m in metrics:
            vals = [r[test_set][m] for r in rows if r[test_set].get(m) is not None]
            if vals:
                entry["abs"][m] = _mean_std(vals)
            rel = paired_change(done, key, ref, test_set, m) if ref not in (None, key) else []
            if rel:
                entry["rel"][m] = _mean_std(rel)
        out[key] = entry
    return out


def _fmt(ms: dict[str, float] | None, digits: int, suffix: str = "", signed: bool = False) -> str:
    if ms is None or not math.isfinite(ms["mean"]):
        return "–"
    mean = f"{ms['mean']:+.{digits}f}" if signed else f"{ms['mean']:.{digits}f}"
    return f"{mean}{suffix}" if ms["n"] < 2 else f"{mean} ± {ms['std']:.{digits}f}{suffix}"


def format_table(results: dict[str, Any], test_set: str = "test") -> str:
    """The markdown table of one test set (NoAug absolute, the others relative, see the module doc)."""
    metrics = tuple(results["config"]["study"]["metrics"])
    summary = results["summary"].get(test_set, {})
    baseline = results["baseline"]
    labels = {v["key"]: v["label"] for v in results["variants"]}
    head = ["Arm", "Training data"] + [SHORT_LABELS[m] for m in metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    other_refs = []  # noaug arms other rows compare to, besides the baseline: their absolute errors below
    for v in results["variants"]:
        s = summary.get(v["key"])
        if s is None:
            continue
        data = v.get("train_minutes")
        if v["kind"] == "reference":
            data_text = "corpus" + (f" ({_minutes(data)} min)" if data else "")
        else:
            data_text = f"{v['factor'] + 1}x" + (f" ({data:.1f} min)" if data else "")
        if v["key"] == baseline:
            cells = [_fmt(s["abs"].get(m), 2) for m in metrics]
        else:
            cells = [_fmt(s["rel"].get(m), 1, " %", signed=True) for m in metrics]
        name = _arm_name(v)
        ref = v.get("compare_to", baseline)
        if ref not in (None, baseline):
            name += f" (vs {labels.get(ref, ref)})"
            other_refs += [ref] * (ref not in other_refs)
        lines.append("| " + " | ".join([name, data_text] + cells) + " |")
    n = max((s["n"] for s in summary.values()), default=0)
    lines.append("")
    lines.append(f"{baseline_label(results)}: absolute errors; other rows: change relative to it with the same "
                 f"seed (negative = better)" + (", or to the arm named after \"vs\"" if other_refs else "")
                 + f". Mean ± sample std over {n} seed{'s' if n != 1 else ''}.")
    for ref in other_refs:
        if ref in summary:
            lines.append(f"Absolute errors of {labels.get(ref, ref)}: " + ", ".join(
                f"{SHORT_LABELS[m]} {_fmt(summary[ref]['abs'].get(m), 2)}" for m in metrics) + ".")
    return "\n".join(lines)


def _minutes(value: float) -> str:
    return f"{value:.0f}" if value >= 10 else f"{value:.1f}"


def baseline_label(results: dict[str, Any]) -> str:
    return next(v["label"] for v in results["variants"] if v["key"] == results["baseline"])


def format_sources(results: dict[str, Any]) -> str:
    """Fidelity/diversity, jitter and IMU-space error of every augmentation source."""
    rows = results.get("sources", [])
    if not rows:
        return ""
    lines = ["| Copies | Clips x copies | e_pos (cm) | d_pos (cm) | e_rot (deg) | d_rot (deg) | "
             "Jitter copies / source (100 m/s^3) | IMU acc error (% of source RMS) | IMU ori error (deg) | "
             "Physics fallback frames |", "|" + "---|" * 10]
    nan = float("nan")
    for r in rows:
        m = r["metrics"]
        fb = r.get("fallback_frames")
        num = lambda k, scale=1.0, fmt=".1f": "–" if m.get(k) is None else f"{m[k] * scale:{fmt}}"  # noqa: E731
        lines.append(f"| {r['label']} | {r.get('copies', '–')} | {m.get('e_pos_cm', nan):.2f} | "
                     f"{m.get('d_pos_cm', nan):.2f} | {m.get('e_rot_deg', nan):.2f} | "
                     f"{m.get('d_rot_deg', nan):.2f} | {m.get('jitter_copies', nan):.1f} / "
                     f"{m.get('jitter_source', nan):.1f} | {num('imu_acc_err_rel', 100.0, '.0f')} | "
                     f"{num('imu_ori_err_deg', 1.0, '.2f')} | {'–' if fb is None else fb} |")
    if any(r["metrics"].get("imu") for r in rows):
        lines += ["", "IMU error: each copy's virtual IMU (global free acceleration, sensor orientation) against "
                  "its source clip's, frame by frame; the acceleration error is the RMS difference over the six "
                  "sensors relative to the source signal's RMS (per sensor in results.json)."]
    return "\n".join(lines)


def format_costs(results: dict[str, Any]) -> str:
    c = results.get("costs", {})
    lines = ["| Stage | Units | Wall (min) | CPU (min) |", "|---|---|---|---|"]
    for name, row in c.get("stages", {}).items():
        lines.append(f"| {name} | {row['units']} | {row['wall_s'] / 60:.1f} | {row['cpu_s'] / 60:.1f} |")
    lines.append(f"| total | | {c.get('total_wall_s', 0) / 60:.1f} | {c.get('total_cpu_s', 0) / 60:.1f} |")
    rates = c.get("rates", {})
    if rates:
        lines.append("")
        lines.append("Measured rates: " + ", ".join(f"{k} {v:.3g}" for k, v in sorted(rates.items())))
    return "\n".join(lines)


def format_markdown(results: dict[str, Any]) -> str:
    """``results.md``: what ran, on what, the tables, the costs."""
    cfg = results["config"]
    data = results["data"]
    sp = data.get("splits", {})
    tp = cfg["transpose"]
    out = [f"# {cfg['study']['name']}: TransPose trained with and without PoseAugment", ""]
    if results.get("profile") == "quick":
        out += ["**Quick profile: checks the machinery on tiny data and budgets; the numbers mean nothing.**", ""]
    elif results.get("profile") not in (None, "full"):
        out += [f"Profile `{results['profile']}` of the config (its `[profiles.{results['profile']}]` tables "
                "merged over the main study's).", ""]
    command = results.get("command")
    out += ["- Command: " + (f"`{command}`" if command else "not recorded (run from Python)"),
            f"- Machine: {results['machine'].get('cpu')}, {results['machine'].get('usable_cores')} usable cores, "
            f"load average {results['machine'].get('load_average')} at the end; torch {results['machine'].get('torch')}",
            (f"- Ran {results['started']} to {results['finished']} (the last invocation)" if results.get("started")
             else f"- Report rewritten {results.get('finished')}") + "; the units' wall times sum to "
            f"{results['costs'].get('total_wall_s', 0) / 60:.0f} min, CPU {results['costs'].get('total_cpu_s', 0) / 60:.0f} min"
            + (f" ({jobs} TransPose runs at once, so their wall times overlap)" if (jobs := cfg['study'].get('jobs', 1)) > 1
               else "")]
    desc = data.get("kind")
    if desc == "bandai":
        desc = (f"Bandai Namco ds1, contents {', '.join(data['contents'])}; basic set = styles "
                f"{', '.join(data['train_styles'])}; validation = {', '.join(data['val_styles']) or '–'}; "
                f"test = {', '.join(data['test_styles'])}")
    elif desc == "generated":
        desc = f"generated motion ({data['minutes']} min, seed {data['seed']}), split by clip {data['split']}"
    out.append(f"- Data: {desc}")
    out.append("- Sizes: " + "; ".join(f"{s} {v['clips']} clips / {v['minutes']:.1f} min" for s, v in sp.items()))
    out.append(f"- Test IMU: synthesised with the `{cfg['data']['test_imu_noise']}` noise model, one fixed draw "
               f"(seed {cfg['data']['test_noise_seed']}) for every run")
    own_noise = [f"{a['name']} `{a['imu_noise']}`" for a in cfg["arms"] if a.get("imu_noise") not in (None, tp["imu_noise"])]
    out.append(f"- TransPose: {tp['variant']}, {tp['epochs']} epochs ({cfg['budget']} budget), batch {tp['batch_size']}, "
               f"window {tp['window']}, training IMU noise `{tp['imu_noise']}`"
               + (f" (except {', '.join(own_noise)})" if own_noise else "")
               + f", best epoch by validation angular error; seeds {cfg['study']['seeds']}")
    out.append(f"- Augmentation: VAE {cfg['vae']['epochs']} epochs on the basic set; generation "
               f"{cfg['generation']['candidates']} candidates, latent scale {cfg['generation']['latent_scale']}; "
               + ("one augmentation per seed" if cfg["per_seed_augmentation"] else "one augmentation shared by all seeds"))
    prior = results.get("prior")
    if prior:
        origin = {"file": "the file's recommended value, chosen on validation data when it was shipped",
                  "config": "[prior] latent_scale", "generation": "[generation] latent_scale"}[prior["latent_scale_from"]]
        out.append(f"- Prior (arms with `vae = \"prior\"`: no VAE trained): `{prior['file']}` ({prior['name']}, "
                   f"sha256 {prior['sha256'][:12]}, {prior['fps']:g} Hz, {prior['decoder']} decoder), latent scale "
                   f"{prior['latent_scale']:g} ({origin})" + (f"; trained on {prior['data']}" if prior.get("data") else ""))
    for ts in TEST_SETS:
        if results["summary"].get(ts):
            out += ["", f"## {TEST_SET_LABELS[ts]}", "", format_table(results, ts), "",
                    f"![error vs augmentation factor](error_vs_factor_{ts}.png)"]
    ref_line = format_reference_status(results)
    if ref_line:
        out += ["", ref_line]
    src = format_sources(results)
    if src:
        out += ["", "## Augmented copies (fidelity: e_*, diversity: d_*)", "", src]
    missing = format_missing(results)
    if missing:
        out += ["", missing]
    if results.get("failures"):
        out += ["", "## Failed runs", ""] + [f"- {f['run']}: {f['error']}" for f in results["failures"]]
    out += ["", "## Costs", "", format_costs(results), ""]
    return "\n".join(out)


def plot_factors(results: dict[str, Any], test_set: str, path: str | Path) -> None:
    """Absolute error against augmentation factor per arm, one panel per metric (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = [m for m in results["config"]["study"]["metrics"]][:4]
    summary = results["summary"][test_set]
    variants = results["variants"]
    max_factor = max([v["factor"] for v in variants] + [1])
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.6), dpi=100, squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    arms: dict[str, list[dict]] = {}
    for v in variants:
        if v["key"] in summary:
            arms.setdefault(v["arm"], []).append(v)
    for ax, m in zip(axes[0], metrics):
        for i, (arm, vs) in enumerate(arms.items()):
            color = colors[i % len(colors)]
            pts = [(v["factor"], summary[v["key"]]["abs"].get(m)) for v in vs]
            pts = [(f, s) for f, s in pts if s is not None]
            if not pts:
                continue
            if vs[0]["kind"] in ("noaug", "jitter", "reference"):
                mean, std = pts[0][1]["mean"], pts[0][1]["std"]
                ax.axhline(mean, color=color, ls={"noaug": "-", "jitter": "--"}.get(vs[0]["kind"], ":"), label=arm)
                ax.axhspan(mean - std, mean + std, color=color, alpha=0.12)
            else:  # dodged sideways so arms at the same factor stay apart
                f = [p[0] + 0.07 * (i - len(arms) / 2) for p in pts]
                ax.errorbar(f, [p[1]["mean"] for p in pts], yerr=[p[1]["std"] for p in pts], color=color,
                            marker="o", ms=4, capsize=3, ls="-" if len(pts) > 1 else "none", label=arm)
        ax.set_xticks(range(0, max_factor + 1))
        ax.set_xlim(-0.3, max_factor + 0.3)
        ax.set_xlabel("augmentation factor (copies per clip)")
        ax.set_ylabel(METRIC_LABELS.get(m, m))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    n = max((s["n"] for s in summary.values()), default=0)
    fig.suptitle(f"{results['config']['study']['name']}: {TEST_SET_LABELS[test_set]} (mean ± std over {n} seeds)",
                 fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# Costs and the runtime estimate


def stage_costs(units: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Wall and CPU time per kind of unit (``vae``, ``augment``, ``physics``, ``run``, ...)."""
    stages: dict[str, dict[str, float]] = {}
    for key, rec in units.items():
        spent = rec.get("spent")
        if not spent:
            continue
        kind = key.split("/", 1)[0]
        row = stages.setdefault(kind, {"units": 0, "wall_s": 0.0, "cpu_s": 0.0})
        row["units"] += 1
        row["wall_s"] += spent.get("wall_s", 0.0)
        row["cpu_s"] += spent.get("cpu_s", 0.0) + spent.get("child_cpu_s", 0.0)
    return {"stages": stages, "total_wall_s": sum(r["wall_s"] for r in stages.values()),
            "total_cpu_s": sum(r["cpu_s"] for r in stages.values())}


def measured_rates(units: dict[str, dict[str, Any]]) -> dict[str, float]:
    """CPU (and wall) seconds per unit of work, from the done units of a study's state.

    ``transpose_cpu_s_per_frame_epoch`` (training only), ``transpose_eval_s_per_run``,
    ``vae_cpu_s_per_frame_epoch``, ``generate_cpu_s_per_frame`` and ``physics_cpu_s_per_frame``
    (output frames), and the same with ``wall`` for the wall clock.
    """
    acc: dict[str, list[float]] = {}

    def add(name: str, work: float, cpu: float, wall: float) -> None:
        if work > 0:
            a = acc.setdefault(name, [0.0, 0.0, 0.0])
            a[0] += work
            a[1] += cpu
            a[2] += wall

    evals = []
    for key, rec in units.items():
        if rec.get("status") != "done" or not rec.get("spent"):
            continue
        res, sp = rec.get("result", {}), rec["spent"]
        cpu = sp.get("cpu_s", 0.0) + sp.get("child_cpu_s", 0.0)
        kind = key.split("/", 1)[0]
        if kind == "run" and res.get("train_cpu_s") is not None:
            work = res["trainset"]["train_frames"] * res.get("trained_epochs", res["epochs"])
            add("transpose", work, res["train_cpu_s"], res.get("train_wall_s") or 0.0)
            evals.append(res.get("eval_s", 0.0))
        elif kind == "vae":
            add("vae", res.get("train_frames", 0) * res.get("epochs", 0), cpu, sp.get("wall_s", 0.0))
        elif kind == "augment":
            add("generate", res.get("generated_frames", 0), cpu, sp.get("wall_s", 0.0))
        elif kind == "physics":
            add("physics", res.get("frames", 0), cpu, sp.get("wall_s", 0.0))
    out: dict[str, float] = {}
    for name, (work, cpu, wall) in acc.items():
        unit = "frame_epoch" if name in ("transpose", "vae") else "frame"
        out[f"{name}_cpu_s_per_{unit}"] = cpu / work
        out[f"{name}_wall_s_per_{unit}"] = wall / work
    if evals:
        out["transpose_eval_s_per_run"] = float(np.mean(evals))
    return out


def estimate_study(plan: list[dict[str, Any]], rates: dict[str, float], kind: str = "cpu", jobs: int = 1) -> dict[str, Any]:
    """Seconds of every planned unit (rows with ``unit`` = vae/augment/physics/run and ``work``:
    frame-epochs or frames) at ``rates`` (:func:`measured_rates`; ``kind`` "cpu" or "wall").
    ``total_s`` is their sum, except that with ``kind`` "wall" the runs count ``1 / jobs``
    (``jobs`` of them train at once; the stages run one after the other)."""
    names = {"run": ("transpose", "frame_epoch"), "vae": ("vae", "frame_epoch"), "augment": ("generate", "frame"),
             "physics": ("physics", "frame")}
    per_unit, total = [], 0.0
    for row in plan:
        if row["unit"] == "eval":  # a model trained elsewhere scored on a test set (work: 1 per model)
            rate = rates.get("transpose_eval_s_per_run")
            seconds = None if rate is None else row["work"] * rate
        else:
            name, unit = names[row["unit"]]
            rate = rates.get(f"{name}_{kind}_s_per_{unit}")
            seconds = None if rate is None else row["work"] * rate + (
                rates.get("transpose_eval_s_per_run", 0.0) if row["unit"] == "run" else 0.0)
        per_unit.append({**row, "seconds": seconds})
        share = 1.0 / jobs if kind == "wall" and row["unit"] == "run" else 1.0
        total += (seconds or 0.0) * share
    return {"units": per_unit, "total_s": total, "missing": sorted({r["unit"] for r in per_unit if r["seconds"] is None})}


# ---------------------------------------------------------------------------------------------
# The whole report


def collect_results(record: StudyRecord, started: str | None = None,
                    failures: list[dict[str, str]] | None = None) -> dict[str, Any]:
    """``results.json`` content from a study's record (its config and unit records)."""
    config = record.config
    units = record.units
    planned = record.variants
    variants, runs = [], []
    for v in planned:
        ref = config.compare_to(v.arm)
        row = {"key": v.key, "label": v.label, "arm": v.arm.name, "kind": v.arm.kind, "factor": v.factor,
               "sigma": v.arm.sigma, "decoder": v.arm.decoder if v.source else None,
               "physics": v.arm.physics if v.source else None, "vae": v.arm.vae if v.source else None,
               "imu_noise": config.imu_noise(v.arm), "compare_to": None if ref is None else ref.slug,
               "note": v.arm.note}
        for seed in config.study.seeds:
            rec = units.get(f"run/{v.key}/s{seed}")
            if rec is None:
                continue
            res = rec.get("result") or {}
            if res.get("trainset"):
                row["train_minutes"] = res["trainset"]["train_minutes"]
            dip = units.get(f"dip/{v.key}/s{seed}", {})
            runs.append({"variant": v.key, "seed": seed, "status": rec.get("status"), "error": rec.get("error"),
                         "test": res.get("test"), "dip": (dip.get("result") or {}).get("dip")
                         if dip.get("status") == "done" else None,
                         **{k: res.get(k) for k in ("best_epoch", "epochs", "trained_epochs", "stopped_early",
                                                    "trainset", "train_wall_s", "train_cpu_s", "eval_s")},
                         "spent": rec.get("spent")})
        variants.append(row)
    baseline = planned[0].key
    reference = _reference_rows(config, units, baseline)
    if reference["rows"]:
        variants.append(reference["variant"])
        runs += reference["rows"]
    keys = [v["key"] for v in variants]
    compare = {v["key"]: v["compare_to"] for v in variants}
    summary = {ts: summarize(runs, keys, compare, ts, tuple(config.study.metrics)) for ts in TEST_SETS}
    prior = (units.get("prior") or {}).get("result") if (units.get("prior") or {}).get("status") == "done" else None
    sources = []
    for key, rec in sorted(units.items()):
        kind = key.split("/", 1)[0]
        if kind in ("augment", "physics") and rec.get("status") == "done":
            r = rec["result"]
            metrics = {k: r.get(k) for k in ("e_pos_cm", "d_pos_cm", "e_rot_deg", "d_rot_deg")}
            metrics["jitter_copies"] = r.get("jitter_augmented_100m_s3", r.get("jitter_copies_100m_s3"))
            metrics["jitter_source"] = r.get("jitter_source_100m_s3")
            imu = (units.get(f"imu/{key}") or {}).get("result") or {}
            metrics["imu_acc_err_rel"] = imu.get("acc_err_rel")
            metrics["imu_ori_err_deg"] = float(np.mean(imu["ori_err_deg"])) if imu.get("ori_err_deg") else None
            metrics["imu"] = imu or None
            vae, decoder = parse_source_tag(key.split("/")[1])
            label = f"{decoder} decoder, {'after physics' if kind == 'physics' else 'kinematic'}" + (
                f" ({key.split('/')[2]})" if key.count("/") > 1 else "")
            if vae == "prior":
                label = f"prior {prior['name'] if prior else ''} (latent scale " \
                        f"{prior['latent_scale'] if prior else '?'}), {label}"
            elif prior is not None or any(a.vae == "prior" for a in config.arms if a.kind == "poseaug"):
                label = f"self-trained VAE (latent scale {config.generation.latent_scale}), {label}"
            sources.append({"key": key, "label": label, "vae": vae, "decoder": decoder,
                            "copies": r.get("copies") or r.get("sequences"), "metrics": metrics,
                            "fallback_frames": r.get("fallback_frames") if kind == "physics" else None})
    data_rec = units.get("data", {})
    command = record.command  # the study's own command line (a rewrite by `experiment report` keeps the run's)
    costs = stage_costs(units)
    costs["rates"] = measured_rates(units)
    return {
        "format": RESULTS_FORMAT, "version": 1, "profile": config.profile, "command": command,
        "started": started, "finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "machine": machine_info(),
        "config": config.as_json(), "data": data_rec.get("result", {}), "baseline": baseline,
        "variants": variants, "runs": runs, "summary": summary, "sources": sources,
        "stages": {k: {"status": r.get("status"), "result": r.get("result"), "spent": r.get("spent")}
                   for k, r in units.items() if not k.startswith(("run/", "dip/"))},
        "failures": failures or [], "costs": costs, "dip": None if record.dip is None else str(record.dip),
        "missing": missing_runs(record), "resume_command": command or default_command(record),
        "prior": prior, "reference": reference["status"],
    }


REFERENCE_KEY = "_reference"  # the reference row's variant key ("_" is never in an arm's slug)


def _reference_rows(config, units: dict[str, dict[str, Any]], baseline: str) -> dict[str, Any]:
    """The suite's reference row of this study (its ``reference/s<seed>`` units): the variant,
    its runs, and a status for the report (None outside a suite)."""
    ref = config.reference
    if ref is None:
        return {"variant": None, "rows": [], "status": None}
    rows, variant = [], None
    for seed in ref.seeds:
        rec = units.get(f"reference/s{seed}") or {}
        if rec.get("status") != "done":
            continue
        res = rec["result"]
        minutes = res.get("train_minutes")
        label = f"Reference: NoAug on the {ref.name} corpus" + (f" ({_minutes(minutes)} min)" if minutes else "")
        variant = {"key": REFERENCE_KEY, "label": label, "arm": label, "kind": "reference",
                   "factor": 0, "sigma": 0.0, "decoder": None, "physics": None, "vae": None, "imu_noise": None,
                   "compare_to": baseline, "train_minutes": minutes, "note": f"{res.get('epochs')} epochs on the corpus"}
        rows.append({"variant": REFERENCE_KEY, "seed": seed, "status": "done", "error": None, "test": res.get("test"),
                     "dip": None, "epochs": res.get("epochs"), "spent": rec.get("spent")})
    status = {"name": ref.name, "corpus": ref.corpus, "epochs": ref.epochs, "seeds": list(ref.seeds),
              "evaluated_seeds": [r["seed"] for r in rows]}
    return {"variant": variant, "rows": rows, "status": status}


def missing_runs(record: StudyRecord) -> list[dict[str, Any]]:
    """Every planned run that is not ``done``: variant, label, seed, status ("not started" when it
    has no record) and the error of a failed one."""
    out = []
    for v in record.variants:
        for seed in record.config.study.seeds:
            rec = record.unit(f"run/{v.key}/s{seed}") or {}
            if rec.get("status") != "done":
                out.append({"variant": v.key, "label": v.label, "seed": seed,
                            "status": rec.get("status") or "not started", "error": rec.get("error")})
    return out


def default_command(record: StudyRecord) -> str:
    """The command that runs (or resumes) ``record``'s study, for a state that recorded none."""
    import shlex

    cfg = record.config
    flags = {"full": "", "quick": " --quick"}.get(cfg.profile, f" --profile {shlex.quote(cfg.profile)}")
    root = record.root.parent if cfg.basic_set else record.root  # a basic set's study is DIR/<slug> of its suite
    return f"poseaug experiment run {shlex.quote(cfg.source)} -o {shlex.quote(str(root))}{flags}"


def _arm_name(v: dict[str, Any]) -> str:
    return v["label"] + (f" (σ = {v['sigma']:g})" if v["kind"] == "jitter" else "")


def format_reference_status(results: dict[str, Any]) -> str:
    """A line on the suite's reference when this study's table has no reference row ("" otherwise)."""
    status = results.get("reference")
    if not status or status["evaluated_seeds"]:
        return ""
    return (f"The reference row (NoAug trained on the {status['name']} corpus, {status['epochs']} epochs) is not here: "
            "it has not been trained. Add it with `--corpus-source CORPUS_DATA_DIR` (the corpus's motion folder, e.g. "
            "Bandai-Namco-Research-Motiondataset-2/data) on the same command; what is done is kept.")


def format_missing(results: dict[str, Any]) -> str:
    """The "Not finished" section: which arms and seeds have no result yet, and how to finish them."""
    missing = results.get("missing") or []
    if not missing:
        return ""
    total = len(results["variants"]) * len(results["config"]["study"]["seeds"])
    in_table = set(results["summary"].get("test", {}))
    lines = [f"## Not finished: {len(missing)} of {total} runs", "",
             "The tables above are over the finished runs only.", ""]
    for v in results["variants"]:
        rows = [m for m in missing if m["variant"] == v["key"]]
        if not rows:
            continue
        seeds = ", ".join(f"seed {m['seed']} ({m['status']}" + (f": {m['error']}" if m.get("error") else "") + ")"
                          for m in rows)
        lines.append(f"- {_arm_name(v)}: {seeds}" + ("" if v["key"] in in_table else "; not in the table"))
    lines += ["", f"Finish them with `{results['resume_command']}` (it resumes: only what is missing runs)."]
    return "\n".join(lines)


def missing_line(results: dict[str, Any]) -> str:
    """One line for the terminal: how many runs are not finished, which, and the command (or "")."""
    missing = results.get("missing") or []
    if not missing:
        return ""
    total = len(results["variants"]) * len(results["config"]["study"]["seeds"])
    parts = []
    for v in results["variants"]:
        seeds = [str(m["seed"]) for m in missing if m["variant"] == v["key"]]
        if seeds:
            parts.append(f"{v['label']} seed{'s' if len(seeds) > 1 else ''} {', '.join(seeds)}")
    return (f"{len(missing)} of {total} runs not finished ({', '.join(parts)}): "
            f"finish them with `{results['resume_command']}`")


def write_report(record: StudyRecord, started: str | None = None,
                 failures: list[dict[str, str]] | None = None) -> dict[str, Any]:
    """Write ``results.json``, ``results.md`` and ``error_vs_factor_<test set>.png`` into the study's
    folder (``record.root``); ``started``: when the run that ends with this report began."""
    results = collect_results(record, started, failures)
    root = record.root
    root.mkdir(parents=True, exist_ok=True)  # a record read from a folder nothing ran in yet
    atomic_write_json(root / RESULTS_FILE, results)
    for ts in TEST_SETS:
        if results["summary"].get(ts):
            plot_factors(results, ts, root / f"error_vs_factor_{ts}.png")
    atomic_write_text(root / TABLE_FILE, format_markdown(results))
    return results

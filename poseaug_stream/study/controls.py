"""Controlled experiments of a study: one changed thing at a time, side by side.

A *control* is one PoseAugment variant of some study's ``results.json`` (the main study's own
ablation arm, or a separate study that changes one setting and trains its own NoAug with the
same seeds) set against an *anchor*: the main study's variant it differs from in that one thing.
Per control, for every metric:

- ``vs_baseline``: the paired change against the NoAug of its own study (``100 (x - x_noaug) /
  x_noaug`` per seed; mean ± sample std over seeds), as in the study tables;
- ``vs_anchor``: that change minus the anchor's change *with the same seed*, in percentage
  points (negative = the control helps more than the anchor). Each study's NoAug is the
  reference of its own runs, so a control whose NoAug differs from the anchor's (another basic
  set) is still compared as "change against change";
- the copies it trained on (fidelity e_pos, diversity d_pos, IMU acceleration error relative to
  the source signal's RMS, orientation error) from the study's ``sources``.

The numbers are the studies' own (``runs``, ``summary``, ``sources``), the changes computed with
the same paired rule as their tables (:func:`poseaug_stream.study.report.paired_change_by_seed`),
never typed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from poseaug_stream.study.report import _mean_std, paired_change_by_seed
from poseaug_stream.utils.atomic import atomic_path

METRICS = ("pos_cm", "ang_deg", "jitter")
COPY_METRICS = ("e_pos_cm", "d_pos_cm", "imu_acc_err_rel", "imu_ori_err_deg")


@dataclass(frozen=True)
class Control:
    """One row: ``variant`` of the study in ``study`` (a folder holding ``results.json``,
    relative to the results root), trained on the copies ``source`` (a key of that study's
    ``sources``; None: no copies), against ``anchor`` = (study, variant)."""

    name: str
    changed: str
    study: str
    variant: str
    source: str | None
    anchor: tuple[str, str]


def changes_by_seed(results: dict[str, Any], key: str, metric: str, test_set: str = "test") -> dict[int, float]:
    """Seed -> % change of variant ``key`` against the arm it compares to (its ``compare_to``, or
    the study's baseline) with the same seed; seeds without both runs done are left out."""
    variant = next((v for v in results["variants"] if v["key"] == key), None)
    if variant is None:
        raise KeyError(f"variant {key!r} is not in the study ({[v['key'] for v in results['variants']]})")
    ref = variant.get("compare_to") or results["baseline"]
    return paired_change_by_seed(results["runs"], key, ref, test_set, metric)


def _stats(values: list[float]) -> dict[str, float] | None:
    return _mean_std(values) if values else None


def baseline_abs(results: dict[str, Any], metric: str, test_set: str = "test") -> dict[str, float] | None:
    """The study's NoAug (its baseline arm) in absolute units, mean ± std over seeds (its summary)."""
    return results["summary"][test_set].get(results["baseline"], {}).get("abs", {}).get(metric)


def copies_metrics(results: dict[str, Any], source: str | None) -> dict[str, float] | None:
    """The fidelity/diversity/IMU numbers of the copies ``source`` (None when not there)."""
    if source is None:
        return None
    src = next((s for s in results.get("sources", []) if s["key"] == source), None)
    if src is None:
        return None
    return {m: src["metrics"].get(m) for m in COPY_METRICS} | {"label": src["label"], "copies": src["copies"]}


def control_row(control: Control, results: dict[str, Any] | None, anchor: dict[str, Any] | None) -> dict[str, Any]:
    """One control's numbers (see the module docstring); ``results`` None: not run yet."""
    row: dict[str, Any] = {"name": control.name, "changed": control.changed, "study": control.study,
                           "variant": control.variant, "anchor": list(control.anchor)}
    if results is None or not any(v["key"] == control.variant for v in results["variants"]):
        return row | {"status": "not run"}
    vs_base, vs_anchor, seeds = {}, {}, set()
    for m in METRICS:
        own = changes_by_seed(results, control.variant, m)
        if not own:
            continue
        seeds |= set(own)
        vs_base[m] = _stats(list(own.values()))
        if anchor is not None and (control.study, control.variant) != tuple(control.anchor):
            ref = changes_by_seed(anchor, control.anchor[1], m)
            vs_anchor[m] = _stats([own[s] - ref[s] for s in sorted(own) if s in ref])
    if not vs_base:
        return row | {"status": "not run"}
    return row | {"status": "ran", "seeds": sorted(seeds), "vs_baseline": vs_base, "vs_anchor": vs_anchor,
                  "baseline_abs": {m: baseline_abs(results, m) for m in METRICS},
                  "copies": copies_metrics(results, control.source)}


def _pct(ms: dict[str, float] | None, unit: str = " %") -> str:
    if not ms:
        return "–"
    return f"{ms['mean']:+.1f}" + (f" ± {ms['std']:.1f}" if ms["n"] > 1 else "") + unit


def format_rows(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and cells of the controls table."""
    header = ["Control", "What changed", "Pos vs NoAug", "Ang vs NoAug", "Jitter vs NoAug", "Pos vs anchor",
              "Ang vs anchor", "NoAug pos (cm)", "Copies e_pos / d_pos (cm)", "Copies IMU acc err / ori err"]
    cells = []
    for r in rows:
        if r["status"] != "ran":
            cells.append([r["name"], r["changed"]] + ["not run yet"] + ["–"] * (len(header) - 3))
            continue
        b, a, c = r["vs_baseline"], r["vs_anchor"], r["copies"]
        base = r["baseline_abs"].get("pos_cm")
        cells.append([
            r["name"], r["changed"], _pct(b.get("pos_cm")), _pct(b.get("ang_deg")), _pct(b.get("jitter")),
            _pct(a.get("pos_cm"), " pt") if a else "(anchor)", _pct(a.get("ang_deg"), " pt") if a else "(anchor)",
            f"{base['mean']:.2f}" if base else "–",
            f"{c['e_pos_cm']:.2f} / {c['d_pos_cm']:.2f}" if c else "–",
            f"{100 * c['imu_acc_err_rel']:.0f} % / {c['imu_ori_err_deg']:.1f}°" if c and c.get("imu_acc_err_rel") is not None else "–",
        ])
    return header, cells


def plot_controls(rows: list[dict[str, Any]], path: str | Path, target_percent: float | None = None, title: str = "") -> None:
    """Horizontal bars: each ran control's positional and angular change against its NoAug, with
    the seed std as error bars, the target as a dashed line (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ran = [r for r in rows if r["status"] == "ran"]
    fig, ax = plt.subplots(figsize=(8.0, 0.55 * max(len(ran), 2) + 1.4), dpi=100)
    h = 0.38
    for k, (m, label) in enumerate((("pos_cm", "positional"), ("ang_deg", "angular"))):
        ys = [i + (k - 0.5) * h for i in range(len(ran))]
        ms = [r["vs_baseline"].get(m) or {"mean": float("nan"), "std": 0.0} for r in ran]
        ax.barh(ys, [s["mean"] for s in ms], height=h, xerr=[s["std"] for s in ms], capsize=3, label=label)
    ax.axvline(0.0, color="black", lw=0.8)
    if target_percent is not None:
        ax.axvline(target_percent, color="tab:red", ls="--", lw=1.0, label=f"target {target_percent:+.0f} %")
    ax.set_yticks(range(len(ran)))
    ax.set_yticklabels([r["name"] for r in ran], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("change against the study's NoAug, same seed (%; negative = better)")
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)

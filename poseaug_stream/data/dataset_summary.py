"""What a built dataset holds: files and minutes per split and per name tag, as JSON and one PNG.

Tags come from the corpus config's ``tags`` pattern (:mod:`poseaug_stream.data.corpus`), e.g.
``content`` and ``style`` of Bandai Namco clips; a dataset without tags gets the split table only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from poseaug_stream.data.dataset import SPLITS, DatasetIndex

# Tags drawn as a content x style matrix when both are present (the Bandai names); any other
# tag gets a bar chart of its own.
_MATRIX_TAGS = ("content", "style")


def dataset_summary(index: DatasetIndex) -> dict[str, Any]:
    """Counts and durations per split, minutes per tag value, the selection rule and the bad files."""
    ok = index.ok
    by_tag: dict[str, dict[str, dict[str, float]]] = {}
    for e in ok:
        for key, value in (e.tags or {}).items():
            if key == "take":  # one value per clip: a table of it says nothing
                continue
            slot = by_tag.setdefault(key, {}).setdefault(value, {"files": 0, "minutes": 0.0})
            slot["files"] += 1
            slot["minutes"] += (e.duration_s or 0.0) / 60.0
    for values in by_tag.values():
        for slot in values.values():
            slot["minutes"] = round(slot["minutes"], 3)
    out: dict[str, Any] = {
        "dataset": str(index.root), "files": len(ok), "skipped": len(index.bad),
        "minutes": round(index.duration_s() / 60.0, 3),
        "splits": {s: {"files": len(index.files(s)), "duration_s": round(index.duration_s(s), 3)} for s in SPLITS},
        "by_tag": {k: dict(sorted(v.items())) for k, v in sorted(by_tag.items())},
        "bad_files": [{"source": e.source, "status": e.status, "reason": e.reason} for e in index.bad],
    }
    if all(t in by_tag for t in _MATRIX_TAGS):
        out["minutes_by_content_style"] = _matrix(index)
    if index.selection:
        out["selection"] = index.selection
    return out


def _matrix(index: DatasetIndex) -> dict[str, dict[str, float]]:
    rows: dict[str, dict[str, float]] = {}
    for e in index.ok:
        t = e.tags or {}
        if "content" in t and "style" in t:
            row = rows.setdefault(t["content"], {})
            row[t["style"]] = row.get(t["style"], 0.0) + (e.duration_s or 0.0) / 60.0
    return {c: {s: round(m, 3) for s, m in sorted(r.items())} for c, r in sorted(rows.items())}


def plot_dataset_summary(summary: dict[str, Any], path: str | Path) -> Path:
    """One page: minutes per content x style (or per tag), and per split; returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from poseaug_stream.utils.atomic import atomic_path

    matrix = summary.get("minutes_by_content_style")
    # a tag with one value (every clip from "dataset 2") has nothing to compare: no panel
    other = [k for k, v in summary["by_tag"].items() if len(v) > 1 and (k not in _MATRIX_TAGS or not matrix)]
    n_panels = (1 if matrix else 0) + len(other) + 1
    fig, axes = plt.subplots(n_panels, 1, figsize=(9, 2.2 + 2.6 * n_panels), squeeze=False)
    axes = list(axes[:, 0])
    title = (f"{Path(summary['dataset']).name}: {summary['files']} clips, {summary['minutes']:.1f} min"
             + (f", {summary['skipped']} skipped" if summary["skipped"] else ""))
    excluded = sum((summary.get("selection") or {}).get("excluded", {}).values())
    if excluded:
        title += f"; {excluded} files excluded by rule"
    fig.suptitle(title)
    if matrix:
        ax = axes.pop(0)
        contents = list(matrix)
        styles = sorted({s for r in matrix.values() for s in r})
        grid = np.array([[matrix[c].get(s, 0.0) for s in styles] for c in contents])
        im = ax.imshow(grid, cmap="viridis", aspect="auto", vmin=0.0)  # from 0: no exaggerated contrast
        ax.set_xticks(range(len(styles)), [f"{s}\n{grid[:, j].sum():.1f}" for j, s in enumerate(styles)],
                      rotation=30, ha="right")
        ax.set_yticks(range(len(contents)), [f"{c}  {grid[i].sum():.1f}" for i, c in enumerate(contents)])
        for i in range(len(contents)):
            for j in range(len(styles)):
                ax.text(j, i, f"{grid[i, j]:.1f}", ha="center", va="center", fontsize=7,
                        color="white" if grid[i, j] < 0.6 * grid.max() else "black")
        ax.set_title("minutes per content (rows) and style (columns); totals beside the labels")
        fig.colorbar(im, ax=ax, label="minutes")
    for key in other:
        ax = axes.pop(0)
        values = summary["by_tag"][key]
        ax.barh(range(len(values)), [v["minutes"] for v in values.values()], color="tab:blue")
        ax.set_yticks(range(len(values)), list(values))  # positions, so "2" stays a label
        ax.set_xlabel("minutes")
        ax.set_title(f"minutes per {key}")
    ax = axes.pop(0)
    splits = summary["splits"]
    minutes = [v["duration_s"] / 60.0 for v in splits.values()]
    ax.barh(range(len(splits)), minutes, color="tab:gray")
    ax.set_yticks(range(len(splits)), list(splits))
    for i, v in enumerate(splits.values()):
        ax.text(v["duration_s"] / 60.0, i, f" {v['files']} clips, {v['duration_s'] / 60.0:.1f} min", va="center")
    ax.set_xlim(0, 1.4 * max(max(minutes), 1e-3))  # room for the labels
    ax.set_xlabel("minutes")
    ax.set_title("split (by file)")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path

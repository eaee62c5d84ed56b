"""A suite's combined report: ``DIR/results.json`` and ``DIR/results.md``.

One table per basic set (the same table as the set's own ``results.md``: NoAug absolute, the
others relative to their ``compare_to`` with the same seed), the reference's status, then the
"Conclusion data": per basic set, every PoseAugment variant against the arm it compares to
(NoAug) and against Jitter, for positional and angular error: the paired relative change
(mean ± sample std over seeds) and whether it *exceeds the seed spread* (|mean| > std: the
sign holds across seeds), plus NoAug's own seed-to-seed spread for scale. The numbers are the
basic sets' own (``DIR/<slug>/results.json``), copied, never recomputed differently.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from poseaug_stream.study.report import (
    SHORT_LABELS, _mean_std, format_table, machine_info, paired_change,
)
from poseaug_stream.utils.atomic import atomic_write_json, atomic_write_text

if TYPE_CHECKING:
    from poseaug_stream.study.suite_runner import SuiteRunner

SUITE_FORMAT = "poseaug_stream.experiment_suite_results"
RESULTS_FILE = "results.json"
TABLE_FILE = "results.md"
CONCLUSION_METRICS = ("pos_cm", "ang_deg")
TARGET_PERCENT = -5.0  # issue 16's target: PoseAugment 4x (prior) >= 5 % lower pos and ang error than NoAug


def _change(runs: list[dict[str, Any]], key: str, ref: str | None, metric: str) -> dict[str, Any] | None:
    if ref is None:
        return None
    values = paired_change(runs, key, ref, "test", metric)
    if not values:
        return None
    ms = _mean_std(values)
    return {**ms, "exceeds_spread": ms["n"] > 1 and abs(ms["mean"]) > ms["std"]}


def conclusion_rows(results: dict[str, Any]) -> dict[str, Any]:
    """The conclusion data of one basic set's ``results`` (see the module docstring)."""
    variants = results["variants"]
    runs = results["runs"]
    by_key = {v["key"]: v for v in variants}
    jitters = [v for v in variants if v["kind"] == "jitter"]
    rows = []
    for v in variants:
        if v["kind"] != "poseaug":
            continue
        ref = v.get("compare_to")
        jitter = next((j for j in jitters if j.get("imu_noise") == v.get("imu_noise")), None)
        vs_ref = {m: _change(runs, v["key"], ref, m) for m in CONCLUSION_METRICS}
        vs_jit = {m: _change(runs, v["key"], None if jitter is None else jitter["key"], m) for m in CONCLUSION_METRICS}
        target = all(c is not None and c["mean"] <= TARGET_PERCENT and c["exceeds_spread"] for c in vs_ref.values())
        rows.append({"variant": v["key"], "label": v["label"], "vae": v.get("vae"), "factor": v["factor"],
                     "physics": v.get("physics"), "compare_to": ref,
                     "compare_label": by_key[ref]["label"] if ref in by_key else None,
                     "jitter": None if jitter is None else jitter["key"], "vs_compare_to": vs_ref,
                     "vs_jitter": vs_jit, "meets_target": target})
    base = results["summary"]["test"].get(results["baseline"], {}).get("abs", {})
    spread = {m: 100.0 * base[m]["std"] / base[m]["mean"] for m in CONCLUSION_METRICS
              if m in base and base[m]["mean"] and base[m]["n"] > 1}
    return {"rows": rows, "baseline_spread_percent": spread}


def collect_suite(runner: "SuiteRunner", set_results: list[dict[str, Any]], reference: dict[str, Any]) -> dict[str, Any]:
    """``DIR/results.json`` of a suite from its basic sets' results (None: a set not started yet)
    and the reference's status."""
    suite = runner.suite
    sets = []
    for bs, res in zip(suite.sets, set_results):
        if res is None:
            sets.append({"name": bs.name, "slug": bs.slug, "dir": str(runner.root / bs.slug), "status": "not started"})
            continue
        sets.append({"name": bs.name, "slug": bs.slug, "dir": str(runner.root / bs.slug), "status": "ran", "data": res["data"],
                     "baseline": res["baseline"], "variants": res["variants"], "runs": res["runs"],
                     "summary": res["summary"]["test"], "conclusion": conclusion_rows(res),
                     "sources": res["sources"], "failures": res["failures"], "missing": res["missing"],
                     "costs": {k: res["costs"][k] for k in ("total_wall_s", "total_cpu_s")}})
    ref = {k: v for k, v in reference.items() if k != "results"}
    if reference.get("results"):
        rr = reference["results"]
        ref.update(summary=rr["summary"]["test"], data=rr["data"], runs=rr["runs"],
                   costs={k: rr["costs"][k] for k in ("total_wall_s", "total_cpu_s")},
                   corpus=(rr["stages"].get("corpus") or {}).get("result"))
    ran = [s for s in sets if s["status"] == "ran"]
    command = runner.command or next((r.get("command") for r in set_results if r and r.get("command")), None)
    costs = {key: sum(s["costs"][key] for s in ran) + (ref.get("costs") or {}).get(key, 0)
             for key in ("total_wall_s", "total_cpu_s")}
    return {"format": SUITE_FORMAT, "version": 1, "name": suite.name, "profile": suite.profile, "command": command,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "machine": machine_info(),
            "metrics": list(suite.base.study.metrics), "seeds": list(suite.base.study.seeds),
            "prior": next((r.get("prior") for r in set_results if r and r.get("prior")), None),
            "sets": sets, "reference": ref, "costs": costs}


def _pct(c: dict[str, Any] | None) -> str:
    if c is None:
        return "–"
    text = f"{c['mean']:+.1f}" + (f" ± {c['std']:.1f}" if c["n"] > 1 else "") + " %"
    return f"**{text}**" if c["exceeds_spread"] else text


def format_conclusion(suite: dict[str, Any]) -> str:
    """The "Conclusion data" section's tables (one per basic set)."""
    out = ["PoseAugment variants against the arm they compare to (NoAug) and Jitter (with the same training "
           "IMU noise), paired by seed; mean ± sample std over seeds, **bold** where the change exceeds the seed "
           f"spread (|mean| > std). Target: pos and ang both {TARGET_PERCENT:+.0f} % or better against NoAug, "
           "beyond the spread."]
    for s in (s for s in suite["sets"] if s["status"] == "ran"):
        c = s["conclusion"]
        spread = ", ".join(f"{SHORT_LABELS[m]} {v:.1f} %" for m, v in c["baseline_spread_percent"].items())
        out += ["", f"### {s['name']}", "",
                f"NoAug's seed-to-seed spread (std / mean): {spread or '– (one seed)'}.", "",
                "| Variant | VAE | vs | Pos vs it | Ang vs it | Pos vs Jitter | Ang vs Jitter | Target met |",
                "|---|---|---|---|---|---|---|---|"]
        for r in c["rows"]:
            out.append(f"| {r['label']} | {r['vae'] or '–'} | {r['compare_label'] or '–'} | "
                       f"{_pct(r['vs_compare_to']['pos_cm'])} | {_pct(r['vs_compare_to']['ang_deg'])} | "
                       f"{_pct(r['vs_jitter']['pos_cm'])} | {_pct(r['vs_jitter']['ang_deg'])} | "
                       f"{'yes' if r['meets_target'] else 'no'} |")
    return "\n".join(out)


def format_suite_markdown(suite: dict[str, Any], set_results: list[dict[str, Any]]) -> str:
    """``DIR/results.md``."""
    out = [f"# {suite['name']}: TransPose with and without PoseAugment on {len(suite['sets'])} basic sets", ""]
    if suite["profile"] == "quick":
        out += ["**Quick profile: checks the machinery on tiny data and budgets; the numbers mean nothing.**", ""]
    m = suite["machine"]
    out += ["- Command: " + (f"`{suite['command']}`" if suite["command"] else "not recorded (run from Python)"),
            f"- Machine: {m.get('cpu')}, {m.get('usable_cores')} usable cores; torch {m.get('torch')}; "
            f"report written {suite['finished']}",
            "- Every model and setting is chosen on validation data only (TransPose's best epoch by validation "
            "angular error; the prior's latent scale on dataset-1 val when it was shipped); the official code "
            "picks the best augmentation scale per stage on the DIP test split, this study does not.",
            f"- Each basic set is a whole study in its folder (its own `results.md`, plots, copies' "
            "fidelity/diversity and IMU error per VAE condition, costs)."]
    prior = suite.get("prior")
    if prior:
        out.append(f"- Prior: `{prior['file']}` ({prior['name']}, sha256 {prior['sha256'][:12]}), latent scale "
                   f"{prior['latent_scale']:g}")
    for s, res in zip(suite["sets"], set_results):
        if res is None:
            out += ["", f"## {s['name']}", "", "Not started yet: " + (f"`{suite['command']}` runs it (what is done "
                    "is kept)." if suite["command"] else "run the suite's command again (what is done is kept).")]
            continue
        sp = s["data"].get("splits", {})
        out += ["", f"## {s['name']}", "",
                f"[{s['slug']}/results.md]({s['slug']}/results.md); sizes: "
                + "; ".join(f"{k} {v['clips']} clips / {v['minutes']:.1f} min" for k, v in sp.items()), "",
                format_table(res, "test"), "", f"![error vs augmentation factor]({s['slug']}/error_vs_factor_test.png)"]
        if s["missing"]:
            out += ["", f"{len(s['missing'])} runs of this set are not finished (see its results.md)."]
    out += ["", "## Reference", "", _reference_text(suite["reference"])]
    out += ["", "## Conclusion data", "", format_conclusion(suite)]
    out += ["", "## Costs", "", "| Part | Wall (min) | CPU (min) |", "|---|---|---|"]
    for s in (s for s in suite["sets"] if s["status"] == "ran"):
        out.append(f"| {s['name']} | {s['costs']['total_wall_s'] / 60:.1f} | {s['costs']['total_cpu_s'] / 60:.1f} |")
    if suite["reference"].get("costs"):
        c = suite["reference"]["costs"]
        out.append(f"| reference | {c['total_wall_s'] / 60:.1f} | {c['total_cpu_s'] / 60:.1f} |")
    out.append(f"| total | {suite['costs']['total_wall_s'] / 60:.1f} | {suite['costs']['total_cpu_s'] / 60:.1f} |")
    out += ["", "Wall times are the units' own and overlap when runs train at once.", ""]
    return "\n".join(out)


def _reference_text(ref: dict[str, Any]) -> str:
    if ref.get("status") == "skipped":
        return (f"Not trained ({ref.get('reason')}). Add it with `--corpus-source CORPUS_DATA_DIR` (the corpus's "
                "motion folder, e.g. Bandai-Namco-Research-Motiondataset-2/data) on the same command: the basic "
                "sets are kept, only the reference runs, and every table gets its row.")
    corpus = ref.get("corpus") or {}
    excluded = ", ".join(f"{n} by the rule {rule}" for rule, n in (corpus.get("excluded") or {}).items())
    text = (f"NoAug trained on the {corpus.get('name', 'reference')} corpus ({corpus.get('clips', '?')} clips, train "
            f"{corpus.get('train_minutes', '?')} min, from `{ref.get('source', corpus.get('source', '?'))}`; "
            f"files kept out: {excluded or 'none'}), status {ref.get('status')}"
            + (f" ({ref['reason']})" if ref.get("reason") else "") + "; its row in each "
            "table above is on that basic set's test set, relative to its NoAug with the same seed. Details: "
            "[reference/results.md](reference/results.md).")
    base = (ref.get("summary") or {}).get("noaug", {}).get("abs", {})
    if base:
        text += " On the corpus's own test split: " + ", ".join(
            f"{SHORT_LABELS[m]} {v['mean']:.2f}" for m, v in base.items()) + "."
    return text


def write_suite_report(runner: "SuiteRunner", set_results: list[dict[str, Any]], reference: dict[str, Any]) -> dict[str, Any]:
    """Write ``DIR/results.json`` and ``DIR/results.md``; returns the former's content."""
    suite = collect_suite(runner, set_results, reference)
    atomic_write_json(runner.root / RESULTS_FILE, suite)
    atomic_write_text(runner.root / TABLE_FILE, format_suite_markdown(suite, set_results))
    return suite

"""Issue 16's controlled experiments, side by side: why PoseAugment 4x with the motion prior does
or does not beat NoAug on the Bandai dataset-1 basic sets.

    python benchmarks/prior_controls.py   # after the runs below; reads their results.json

Each control changes ONE thing against the main study's "PoseAugment 4x" arm (prior latent
scale 4.0, stage 2 on, the "updates" budget, the locomotion/gesture basic set):

- stage 2 off: the main study's Ours-opt 4x (same copies before physics), on every basic set;
- latent scale 1.0 (fidelity up, diversity down) and 5x updates (the "epochs" budget: copies
  added without diluting the basic clips' share of the updates), two studies of their own
  (``examples/experiment_bandai_prior_controls.toml``, its base and ``more-updates`` profiles)
  that train their own NoAug with the same seeds;
- basic-set size and fewer copies: the main study's 1-minute set and its 1x arm.

Writes ``CONTROLS/results.md``, ``results.json`` and ``controls.png`` (``CONTROLS`` =
``benchmarks/results/experiment_bandai_prior_controls``). A study that has not finished is a
"not run yet" row (its results.json appears when its last run is done, or with ``poseaug
experiment report``). Numbers come from the studies' own runs (``poseaug_stream.study.controls``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

from poseaug_stream.errors import InputError  # noqa: E402
from poseaug_stream.study.controls import Control, control_row, format_rows, plot_controls  # noqa: E402
from poseaug_stream.study.suite_report import TARGET_PERCENT  # noqa: E402
from poseaug_stream.utils.atomic import atomic_write_json, atomic_write_text  # noqa: E402
from poseaug_stream.utils.markdown import table_lines  # noqa: E402

MAIN = "experiment_bandai_prior"
CONTROLS_DIR = "experiment_bandai_prior_controls"
LOCO = f"{MAIN}/locomotion-gesture"
ANCHOR = (LOCO, "poseaugment-4x")
PHYS, KIN = "physics/prior-poseaugment", "augment/prior-poseaugment"

CONTROLS = (
    Control("anchor: PoseAugment 4x (prior)", "none: latent scale 4.0, stage 2, updates budget, locomotion/gesture",
            LOCO, "poseaugment-4x", PHYS, ANCHOR),
    Control("stage 2 off", "Ours-opt 4x: the same copies before physics", LOCO, "ours-opt-4x", KIN, ANCHOR),
    Control("latent scale 1.0", "copies drawn nearer their source (fidelity up, diversity down)",
            f"{CONTROLS_DIR}/scale-1", "poseaugment-4x", PHYS, ANCHOR),
    Control("5x updates", "epochs budget: 100 epochs over the 5x data (5x NoAug's updates)",
            f"{CONTROLS_DIR}/more-updates", "poseaugment-4x", PHYS, ANCHOR),
    Control("fewer copies (1x)", "1 copy per clip instead of 4", LOCO, "poseaugment-1x", PHYS, ANCHOR),
    Control("basic set ~1 min", "the same contents in 2 styles (0.9 min) instead of 4 (2.3 min)",
            f"{MAIN}/small-1-min", "poseaugment-4x", PHYS, ANCHOR),
    Control("basic set ~1 min, 1x", "as above, 1 copy per clip", f"{MAIN}/small-1-min", "poseaugment-1x", PHYS,
            (f"{MAIN}/small-1-min", "poseaugment-4x")),
    Control("basic set ~1 min, stage 2 off", "Ours-opt 4x on the 1-minute set", f"{MAIN}/small-1-min", "ours-opt-4x", KIN,
            (f"{MAIN}/small-1-min", "poseaugment-4x")),
    Control("other contents", "dash, guide, byebye, walk-left, walk-right instead (1.5 min)",
            f"{MAIN}/other-contents", "poseaugment-4x", PHYS, ANCHOR),
    Control("other contents, stage 2 off", "Ours-opt 4x on the other-contents set", f"{MAIN}/other-contents",
            "ours-opt-4x", KIN, (f"{MAIN}/other-contents", "poseaugment-4x")),
)


def load_results(root: Path, study: str) -> dict | None:
    """``root/study/results.json``, None when it is not there yet; a broken file is an InputError."""
    path = root / study / "results.json"
    if not path.exists():
        return None
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(path, None, f"not readable as JSON ({exc})") from exc
    if not isinstance(obj, dict) or not {"variants", "runs", "baseline"} <= set(obj):
        raise InputError(path, None, "not a study's results.json (variants, runs, baseline)")
    return obj


def build(root: Path) -> list[dict]:
    cache: dict[str, dict | None] = {}

    def get(study: str) -> dict | None:
        if study not in cache:
            cache[study] = load_results(root, study)
        return cache[study]

    return [control_row(c, get(c.study), get(c.anchor[0])) for c in CONTROLS]


def prior_sweep_lines(card: dict) -> list[str]:
    """The prior card's sweep (``benchmarks/prior_card.py``): how far the copies are from their
    source (e_pos) and from each other (d_pos) per latent scale on dataset-1 test, and on the
    dataset-2 test split (the prior's own distribution) at the chosen scale."""
    rows = [[f"dataset-1 test, scale {r['latent_scale']:g}", f"{r['e_pos_cm']:.2f}", f"{r['d_pos_cm']:.2f}",
             f"{r['e_rot_deg']:.1f}", f"{r['jitter_augmented_100m_s3']:.1f} / {r['jitter_source_100m_s3']:.1f}"]
            for r in card["sweep"] if r["split"] == "test"]
    d2 = card.get("ds2_test_at_chosen")
    if d2:
        rows.append([f"dataset-2 test (held out), scale {card['chosen_latent_scale_on_val']:g}", f"{d2['e_pos_cm']:.2f}",
                     f"{d2['d_pos_cm']:.2f}", f"{d2['e_rot_deg']:.1f}", "–"])
    return table_lines(["Clips copied by the prior (kinematic, 4 copies)", "e_pos (cm)", "d_pos (cm)", "e_rot (deg)",
                        "jitter copies / source (100 m/s^3)"], rows)


def markdown(rows: list[dict], card: dict | None = None) -> str:
    header, cells = format_rows(rows)
    out = [
        "# The motion-prior study's controlled experiments (issue 16)", "",
        "Generated by `python benchmarks/prior_controls.py` from the studies' results.json; do not edit.", "",
        "Every row is one PoseAugment variant trained with 3 seeds. *vs NoAug*: the paired change against the "
        "NoAug of the same study and seed (mean ± sample std over seeds; negative = better). *vs anchor*: that "
        "change minus the anchor's change with the same seed, in percentage points (the anchor is the locomotion/"
        "gesture PoseAugment 4x unless the row names its own set's 4x). Copies: fidelity e_pos (distance to "
        "the source clip), diversity d_pos (copies of one clip apart), and the copies' virtual IMU against the "
        f"source's (acceleration RMS error relative to the source RMS, orientation error). Target: "
        f"{TARGET_PERCENT:+.0f} % or better on both pos and ang, beyond the seed spread.", "",
        *table_lines(header, cells), "",
        "Rows with their own set's anchor: " + ", ".join(
            f"{r['name']} (vs {r['anchor'][0].split('/')[-1]} {r['anchor'][1]})" for r in rows
            if tuple(r["anchor"]) != ANCHOR) + ".", "",
        "![controls](controls.png)", "",
    ]
    if card:
        out += ["## Where the copies' distance from their source comes from", "",
                "From the prior's card (`benchmarks/results/motion_prior.json`, `python benchmarks/prior_card.py`): "
                "the same prior, the copies before stage 2. e_pos is the copies' distance from their source clip, "
                "d_pos their distance from each other.", "", *prior_sweep_lines(card), ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=HERE / "results",
                        help="the folder holding experiment_bandai_prior and experiment_bandai_prior_controls")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="where results.md/json and controls.png go (default RESULTS/experiment_bandai_prior_controls)")
    args = parser.parse_args(argv)
    out = args.output or args.results / CONTROLS_DIR
    try:
        rows = build(args.results)
    except InputError as exc:
        print(f"prior_controls: {exc}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "results.json", {"format": "poseaug_stream.study_controls", "version": 1,
                                             "command": "python benchmarks/prior_controls.py",
                                             "written": time.strftime("%Y-%m-%dT%H:%M:%S"),
                                             "target_percent": TARGET_PERCENT, "controls": rows})
    card_path = args.results / "motion_prior.json"
    card = json.loads(card_path.read_text(encoding="utf-8")) if card_path.exists() else None
    atomic_write_text(out / "results.md", markdown(rows, card))
    plot_controls(rows, out / "controls.png", TARGET_PERCENT,
                  "PoseAugment with the motion prior: controlled experiments (mean ± std over seeds)")
    ran = sum(r["status"] == "ran" for r in rows)
    print(f"{ran} of {len(rows)} controls ran; wrote {out / 'results.md'}, results.json, controls.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())

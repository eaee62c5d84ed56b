"""Re-make every metric in every shipped model card from the shipped files, with one command.

    python benchmarks/model_cards.py                          # generated + Bandai ds1 rows
    python benchmarks/model_cards.py --ds2 BANDAI/dataset/Bandai-Namco-Research-Motiondataset-2/data
    python benchmarks/model_cards.py --update-cards           # also rewrite the cards' tables

The test sets are rebuilt from their recipes (never read from a folder someone made earlier):

* ``generated``: ``poseaug dataset generate --minutes 60 --seed 0``, its test split;
* ``bandai_ds1``: ``poseaug dataset build ../shared/mocap/bandai_namco_ds1 --config
  examples/corpus_bandai_ds1.toml`` (seed 0, 80/10/10 by file), its test split (18 clips);
* ``bandai_ds2`` (with ``--ds2``): the corpus config ``examples/corpus_bandai_ds2.toml``, its test
  split (non-reserved clips only: the reserved takes 001-005 are excluded by the config's rule).

Each shipped ``models/*.onnx`` (not the ``*.chunk.onnx`` companions) is scored frame by frame from a zero state (``transpose eval
--model``), with IMU noise ``none`` and ``realistic`` (seed 0). Results go to
``benchmarks/results/model_cards.json``; ``--update-cards`` replaces the table between the
``<!-- metrics:begin -->`` and ``<!-- metrics:end -->`` markers of each ``models/<name>.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

from poseaug_stream.utils.atomic import atomic_write_json, atomic_write_text, read_json_object  # noqa: E402
from poseaug_stream.utils.machine import cpu_model  # noqa: E402
from poseaug_stream.utils.markdown import GENERATED_BEGIN as BEGIN, GENERATED_END as END, replace_generated  # noqa: E402
NOISES = ("none", "realistic")
COLUMNS = (("sip_deg", "SIP (°)"), ("ang_deg", "angular (°)"), ("pos_cm", "positional (cm)"),
           ("jitter", "jitter (100 m/s³)"), ("jitter_gt", "jitter of truth"),
           ("tran_err_1s_cm", "translation error over 1 s (cm)"))
SET_LABELS = {"generated": "generated test", "bandai_ds1": "Bandai Namco ds1 test split",
              "bandai_ds2": "Bandai Namco ds2 test split (non-reserved)"}


def build_test_sets(work: Path, shared_mocap: Path, ds2: Path | None) -> dict[str, Path]:
    """Rebuild each test set from its recipe under ``work``; returns name -> dataset folder."""
    from poseaug_stream.data.corpus import load_corpus_config
    from poseaug_stream.data.dataset import build_dataset
    from poseaug_stream.data.procedural_dataset import generate_dataset

    sets = {"generated": generate_dataset(work / "generated", minutes=60.0, seed=0, progress=False).root}
    for name, folder, config in (("bandai_ds1", shared_mocap / "bandai_namco_ds1", "corpus_bandai_ds1.toml"),
                                 ("bandai_ds2", ds2, "corpus_bandai_ds2.toml")):
        if folder is None:
            continue
        if not Path(folder).is_dir():
            print(f"skipping {name}: {folder} is not a folder", file=sys.stderr)
            continue
        corpus = load_corpus_config(REPO / "examples" / config)
        sets[name] = build_dataset([folder], work / name, corpus.build_config(), workers=2, progress=False,
                                   selection=corpus.selection).root
    return sets


def score(model: Path, sets: dict[str, Path]) -> list[dict]:
    from poseaug_stream.mocap.evaluate import evaluate_dataset
    from poseaug_stream.mocap.predictors import OnnxPredictor

    predictor = OnnxPredictor(model, threads=1)
    rows = []
    for name, folder in sets.items():
        for noise in NOISES:
            t0 = time.perf_counter()
            report = evaluate_dataset(predictor, folder, "test", imu_noise=noise, seed=0)
            frames = sum(r["frames"] for r in report.per_sequence)
            rows.append({"test_set": name, "imu_noise": noise, "sequences": len(report.per_sequence), "frames": frames,
                         **{k: report.metrics.get(k) for k, _ in COLUMNS}, "seconds": round(time.perf_counter() - t0, 1)})
            print(f"{model.name} {name} {noise}: " + ", ".join(
                f"{k} {rows[-1][k]:.2f}" for k, _ in COLUMNS if rows[-1][k] is not None), flush=True)
    return rows


def card_table(rows: list[dict]) -> str:
    head = "| test set | IMU noise | " + " | ".join(label for _, label in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (2 + len(COLUMNS))]
    for r in rows:
        label = f"{SET_LABELS.get(r['test_set'], r['test_set'])} ({r['sequences']} clips, {r['frames']:,} frames)"
        cells = [f"{r[k]:.2f}" if r[k] is not None else "n/a" for k, _ in COLUMNS]
        lines.append(f"| {label} | {r['imu_noise']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def update_card(card: Path, table: str) -> bool:
    new = replace_generated(card.read_text(encoding="utf-8"), table)
    if new is None:
        print(f"{card}: no {BEGIN} ... {END} markers; table not written", file=sys.stderr)
        return False
    atomic_write_text(card, new)
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ds2", type=Path, default=None,
                        help="Bandai Namco Motiondataset-2 data folder (adds the ds2 test-split rows)")
    parser.add_argument("--shared-mocap", type=Path, default=REPO.parent / "shared" / "mocap",
                        help="folder holding bandai_namco_ds1/ (default ../shared/mocap)")
    parser.add_argument("--models", type=Path, nargs="*", default=None, help="ONNX files (default models/*.onnx)")
    parser.add_argument("--work", type=Path, default=None, help="where to rebuild the test sets (default a temp folder)")
    parser.add_argument("--update-cards", action="store_true", help="rewrite the metrics table of each model card")
    parser.add_argument("-o", "--output", type=Path, default=HERE / "results" / "model_cards.json")
    args = parser.parse_args(argv)
    # chunk companions (*.chunk.onnx) are their model's weights in another graph: not scored apart
    models = args.models or sorted(p for p in (REPO / "models").glob("*.onnx") if not p.name.endswith(".chunk.onnx"))
    with tempfile.TemporaryDirectory(prefix="poseaug_cards_") as tmp:
        work = args.work or Path(tmp)
        sets = build_test_sets(work, args.shared_mocap, args.ds2)
        results = {"command": "python benchmarks/model_cards.py" + (" --ds2 DS2_DATA" if args.ds2 else ""),
                   "machine": cpu_model(), "models": {}}
        if args.models and args.output.is_file():  # re-scoring some models keeps the others' rows
            results["models"] = dict(read_json_object(args.output).get("models", {}))
        for model in models:
            rows = score(model, sets)
            results["models"][model.name] = rows
            if args.update_cards:
                update_card(model.with_suffix(".md"), card_table(rows))
    atomic_write_json(args.output, results)
    for name, rows in results["models"].items():
        print(f"\n{name}\n{card_table(rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

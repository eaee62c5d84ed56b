"""The suite's reference: NoAug TransPose trained once on a whole corpus (the paper's "full AMASS"
row: how much captured data do a small basic set and augmentation stand in for?).

``DIR/reference/`` is a study of its own (:class:`~.scheduler.StudyRunner`, resumable unit by unit):
unit ``corpus`` builds the corpus (:func:`~poseaug_stream.data.dataset.build_dataset` with the
corpus config's selection rule, which keeps reserved clips out; resumable), then one NoAug run per
reference seed on its train split (val = its val split; the suite's ``[transpose]`` settings,
``[reference] epochs``, "epochs" budget) scored on the corpus's own test split. Each basic set's
study then scores those models on *its* test set (unit ``reference/s<seed>`` of that study), so
its table gets the reference row, relative to its NoAug of the same seed.

The corpus's fingerprint is its selected files (path relative to the folder, size), the rule and
the build settings: the same clips in another folder are the same corpus, other clips start the
reference again.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from poseaug_stream.errors import InputError
from poseaug_stream.study.arms import StudyError
from poseaug_stream.study.config import ArmConfig, DataSettings, ExperimentConfig
from poseaug_stream.study.fingerprints import fingerprint, reference_fingerprint
from poseaug_stream.study.scheduler import StudyRunner

log = logging.getLogger(__name__)

CORPUS_DIR = "corpus"  # DIR/reference/cache/corpus: the built corpus


@dataclass(frozen=True)
class ReferenceModel:
    """A trained reference run: what a basic set's study needs to score it."""

    seed: int
    model_path: Path
    fingerprint: str  # of the reference run (its settings and corpus)
    train_minutes: float
    epochs: int


def corpus_fingerprint(corpus, source_dir: Path) -> str:
    """The fingerprint of the corpus config ``corpus`` over ``source_dir`` (see the module docstring)."""
    from poseaug_stream.data.dataset import MOTION_SUFFIXES

    files = []
    for f in sorted(source_dir.rglob("*")):
        if f.is_file() and f.suffix.lower() in MOTION_SUFFIXES:
            rel = f.relative_to(source_dir).as_posix()
            if corpus.selection.rejects(rel) is None:
                files.append((rel, f.stat().st_size))
    if not files:
        raise InputError(source_dir, "--corpus-source", f"no motion files that {Path(corpus.path).name} selects")
    return fingerprint("corpus", files, corpus.selection.as_json(), corpus.build_config().as_json())


def reference_config(base: ExperimentConfig, suite_name: str, corpus_root: Path) -> ExperimentConfig:
    """The reference's study: NoAug only, on the corpus built in ``corpus_root``, ``[reference]``
    epochs and seeds, otherwise ``base``'s (the suite's) TransPose settings; tested with the
    suite's test-side IMU."""
    ref = base.reference
    data = DataSettings(kind="dataset", path=str(corpus_root), test_imu_noise=base.data.test_imu_noise,
                        test_noise_seed=base.data.test_noise_seed)
    study = replace(base.study, name=f"{suite_name}, reference: NoAug on the {ref.name} corpus", seeds=ref.seeds,
                    jobs=min(base.study.jobs, len(ref.seeds)))
    return ExperimentConfig(study, data, base.vae, base.generation, base.physics,
                            replace(base.transpose, epochs=ref.epochs), (ArmConfig("NoAug", "noaug"),),
                            budget="epochs", source=base.source, profile=base.profile)


def train_reference(base: ExperimentConfig, suite_name: str, source_dir: Path, root: Path, progress: bool = True,
                    command: str | None = None) -> tuple[list[ReferenceModel], dict[str, Any]]:
    """Build the corpus and train the reference runs into ``root`` (resumable) -> the trained
    models and the reference study's results."""
    from poseaug_stream.data.corpus import load_corpus_config
    from poseaug_stream.data.dataset import build_dataset

    ref = base.reference
    corpus = load_corpus_config(ref.corpus)
    corpus_fp = corpus_fingerprint(corpus, source_dir)
    corpus_root = root / "cache" / CORPUS_DIR
    config = reference_config(base, suite_name, corpus_root)
    runner = StudyRunner(config, root, progress=progress, command=command, data_version=corpus_fp)

    def build(_resuming: bool) -> dict[str, Any]:
        index = build_dataset([source_dir], corpus_root, corpus.build_config(), workers=ref.workers, progress=progress,
                              selection=corpus.selection)
        for e in index.entries:  # the rule is tested; this keeps a broken one from training on reserved clips
            why = corpus.selection.rejects(Path(e.source).name)
            if why is not None:
                raise StudyError(f"{e.source} is in the built corpus although the rule keeps it out ({why})")
        splits = {s: len(index.files(s)) for s in ("train", "val", "test")}
        if not splits["train"] or not splits["test"]:
            raise InputError(source_dir, "--corpus-source", f"the corpus has splits {splits}: it needs train and test clips")
        return {"corpus": str(corpus.path), "name": corpus.name, "source": str(source_dir), "clips": len(index.ok),
                "splits": splits, "minutes": round(index.duration_s() / 60.0, 2),
                "train_minutes": round(index.duration_s("train") / 60.0, 2),
                "excluded": index.selection.get("excluded")}

    runner.unit("corpus", corpus_fp, build, [corpus_root], f"corpus {corpus.name} from {source_dir}")
    results = runner.run_all()
    models = []
    for seed in ref.seeds:
        rec = runner.state.get(f"run/noaug/s{seed}") or {}
        if rec.get("status") != "done":
            log.warning("reference seed %d did not finish (%s): its row is left out", seed, rec.get("status"))
            continue
        res = rec["result"]
        models.append(ReferenceModel(seed, root / "runs" / f"noaug_s{seed}" / "model.pt", res["fingerprint"],
                                     float(res["trainset"]["train_minutes"]), int(res["epochs"])))
    return models, results


def evaluate_reference(runner: StudyRunner, model: ReferenceModel) -> dict[str, Any]:
    """Unit ``reference/s<seed>`` of a basic set's study: ``model`` on that study's test set."""
    from poseaug_stream.mocap.evaluate import evaluate_items
    from poseaug_stream.mocap.model import load_model
    from poseaug_stream.utils.atomic import atomic_write_json

    d = runner.config.data
    fp = reference_fingerprint(model.fingerprint, runner.data_fingerprint, d.test_imu_noise, d.test_noise_seed)
    out_dir = runner.root / "runs" / f"_reference_s{model.seed}"

    def work(_resuming: bool) -> dict[str, Any]:
        net, extra = load_model(model.model_path)
        report = evaluate_items(net, runner.test_items())
        report.source = f"study test split (imu_noise={d.test_imu_noise}, seed={d.test_noise_seed})"
        atomic_write_json(out_dir / "eval_test.json", report.as_json())
        return {"test": report.metrics, "model": str(model.model_path), "best_epoch": extra.get("epoch"),
                "epochs": model.epochs, "train_minutes": model.train_minutes, "fingerprint": fp}

    return runner.unit(f"reference/s{model.seed}", fp, work, [out_dir],
                       f"reference (seed {model.seed}) on the test set of {runner.config.basic_set or 'the study'}")

"""The units of a study, one function each: given its inputs (settings, folders, its fingerprint),
do one unit's work through a :class:`~.state.UnitLedger` and return what later units need.

Which units run, in what order, with which fingerprints, and what runs in a worker process is
the scheduler's business (:mod:`.scheduler`); nothing here knows about other units. Every unit
resumes from what it left on disk (VAE and TransPose per epoch, generation per group of clips,
physics per sequence). A TransPose run is a picklable :class:`RunJob` so that it can go to a
worker process; :func:`train_and_evaluate` is what that worker calls.
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from poseaug_stream.study.arms import StudyError, copy_path, measure_copies
from poseaug_stream.study.prior import check_prior, describe_prior
from poseaug_stream.study.state import UnitLedger
from poseaug_stream.utils import signals
from poseaug_stream.utils.atomic import atomic_write_json, read_json_object

log = logging.getLogger(__name__)

RESULT_FILE = "result.json"  # a finished TransPose run's result, in its run folder


def data_unit(ledger: UnitLedger, settings: Any, out_dir: Path, fp: str, progress: bool):
    """Unit ``data``: the basic/val/test dataset of ``settings`` (``[data]``) in ``out_dir`` -> its index."""
    from poseaug_stream.study.data import prepare_data

    holder: dict[str, Any] = {}

    def work(_resuming: bool) -> dict[str, Any]:
        index, summary = prepare_data(settings, out_dir, progress)
        holder["index"] = index
        return summary

    summary = ledger.run("data", fp, work, [out_dir])
    if "index" not in holder:  # done before: reopen it (cheap)
        from poseaug_stream.data.dataset import load_dataset

        holder["index"] = load_dataset(summary["root"])
    return holder["index"]


def clip_frames(files: list[Path]):
    """The VAE's frame tensors of ``files`` and their common frame rate (StudyError when they differ)."""
    from poseaug_stream.augment.representation import motion_to_frames
    from poseaug_stream.data.motion import load_motion

    frames, fps = [], None
    for path in files:
        m = load_motion(path)
        if fps is not None and abs(m.fps - fps) > 1e-6:
            raise StudyError(f"{path}: {m.fps:g} Hz, other clips are {fps:g} Hz")
        fps = m.fps
        frames.append(motion_to_frames(m).float())
    return frames, fps


def vae_unit(ledger: UnitLedger, index, vae_settings: Any, decoder: str, run_dir: Path, fp: str,
             progress: bool) -> Path:
    """Unit ``vae/<decoder>``: stage 1 trained (or resumed) on ``index``'s train split, validated on
    its val split, into ``run_dir`` -> its ``vae.pt``."""
    from poseaug_stream.augment.train_vae import STATE_FILE as STATE_FILE_VAE
    from poseaug_stream.augment.train_vae import VAE_FILE, train_vae
    from poseaug_stream.augment.vae import VAEConfig

    def work(resuming: bool) -> dict[str, Any]:
        train, fps = clip_frames(index.files("train"))
        val, _ = clip_frames(index.files("val"))
        res = train_vae(train, val, fps, run_dir, vae_settings, resume=resuming, progress=progress,
                        data_info={"dataset": str(index.root), "split": "train"},
                        model_config=VAEConfig(decoder=decoder))
        last = res.history[-1] if res.history else {}
        (run_dir / STATE_FILE_VAE).unlink(missing_ok=True)  # 3x the weights; only needed to resume
        return {"epochs": len(res.history), "train_recon": last.get("train_recon"),
                "val_recon": last.get("val_recon"), "train_frames": int(sum(f.shape[0] for f in train))}

    ledger.run(f"vae/{decoder}", fp, work, [run_dir], f"VAE ({decoder} decoder)")
    return run_dir / VAE_FILE


def prior_unit(ledger: UnitLedger, settings: Any, sha256: str, latent_scale: float | None, fp: str,
               train_fps: dict[str, float], prior_arms: dict[str, str]) -> dict[str, Any]:
    """Unit ``prior``: the ``[prior]`` file read (frame rate, decoder, latent scale) and checked
    against the basic set's clip rates ``train_fps`` and the prior arms' decoders ``prior_arms``
    (InputError naming the file otherwise) -> its description."""
    info = ledger.run("prior", fp, lambda _r: describe_prior(settings, sha256, latent_scale), [],
                      f"prior {Path(settings.file).name}")
    check_prior(info, settings.file, train_fps, prior_arms)
    return info


def augment_unit(ledger: UnitLedger, key: str, fp: str, vae_path: Path, clips: list[Path], out_dir: Path,
                 generation: Any, times: int, label: str, progress: bool) -> None:
    """Unit ``augment/...``: ``times`` kinematic copies of every clip of ``clips``, sampled from the
    VAE file ``vae_path`` with ``generation`` settings, into ``out_dir``."""

    def work(_resuming: bool) -> dict[str, Any]:
        from poseaug_stream.augment.files import SourceClip, augment_clips
        from poseaug_stream.augment.vae import load_vae

        vae = load_vae(vae_path)
        report = augment_clips(vae.model, vae.fps, [SourceClip(p, "train") for p in clips], out_dir, generation,
                               progress=progress)
        out = report.as_dict()
        out.update(times=times, copies=len(clips) * times)
        return out

    ledger.run(key, fp, work, [out_dir], label)


def physics_unit(ledger: UnitLedger, key: str, fp: str, clips: list[Path], kin_dir: Path, out_dir: Path,
                 times: int, physics: Any, executor: str, workers: int, label: str, progress: bool) -> None:
    """Unit ``physics/...``: stage 2 (``physics`` settings) on the ``times`` copies of each clip in
    ``kin_dir``, into ``out_dir``; ``executor`` "serial" or "process" with ``workers``."""

    def work(_resuming: bool) -> dict[str, Any]:
        from poseaug_stream.augment.physics import optimize_files

        inputs = [copy_path(kin_dir, c, k) for c in clips for k in range(times)]
        outputs = [copy_path(out_dir, c, k) for c in clips for k in range(times)]
        out_dir.mkdir(parents=True, exist_ok=True)
        report = optimize_files(inputs, outputs, physics, executor=executor, workers=workers, resume=True,
                                progress=progress)
        if report.failed:
            raise StudyError(f"stage 2 failed on {len(report.failed)} copies, e.g. {report.failed[0]}")
        out = {k: v for k, v in report.as_dict().items() if k not in ("per_sequence", "errors")}
        out.update(measure_copies(clips, out_dir, times))
        return out

    ledger.run(key, fp, work, [out_dir], label)


def imu_fidelity_unit(ledger: UnitLedger, stage_key: str, fp: str, clips: list[Path], copies_dir: Path,
                      times: int) -> None:
    """Unit ``imu/<stage_key>``: the copies' virtual IMU against their sources'
    (:func:`~poseaug_stream.augment.metrics.imu_fidelity`), for the report."""
    from poseaug_stream.augment.metrics import ImuFidelity, imu_fidelity
    from poseaug_stream.data.motion import load_motion

    def work(_resuming: bool) -> dict[str, Any]:
        items = [imu_fidelity(load_motion(c), [load_motion(copy_path(copies_dir, c, k)) for k in range(times)])
                 for c in clips]
        return ImuFidelity.combine(items).as_dict()

    ledger.run(f"imu/{stage_key}", fp, work, [], f"IMU fidelity of {stage_key}")


@dataclass(frozen=True)
class RunJob:
    """Everything one TransPose run needs, picklable for a worker process."""

    label: str
    trainset_root: Path
    trainset: dict[str, Any]
    run_dir: Path
    config: Any  # poseaug_stream.mocap.train.TrainConfig
    features_dir: Path
    test_root: Path
    test_imu_noise: str
    test_noise_seed: int
    data_fingerprint: str
    threads: int
    progress: bool
    fingerprint: str
    announce: bool = False  # log when it starts (in a worker, where it may have waited in the queue)


@functools.lru_cache(maxsize=2)
def test_items(root: Path, imu_noise: str, noise_seed: int, data_fp: str) -> list:
    """The fixed test set (IMU with the test-side noise model, one draw), once per process and
    data version ``data_fp``."""
    from poseaug_stream.mocap.evaluate import dataset_items

    return list(dataset_items(root, "test", imu_noise, noise_seed))


def train_and_evaluate(job: RunJob) -> dict[str, Any]:
    """Train (or resume) ``job``'s TransPose run, evaluate it on the test set; the unit's result
    plus ``spent`` (this call's wall/CPU seconds). The result is also left in the run folder
    (``result.json``, fingerprinted), so a run finished just before an interruption is not
    trained again."""
    import torch

    from poseaug_stream.mocap.evaluate import evaluate_items
    from poseaug_stream.mocap.model import load_model
    from poseaug_stream.mocap.run_files import STATE_FILE as TP_STATE
    from poseaug_stream.mocap.train import MODEL_FILE, train

    t0, c0 = time.perf_counter(), time.process_time()
    done_file = job.run_dir / RESULT_FILE
    if (job.run_dir / MODEL_FILE).is_file():
        saved = read_json_object(done_file)
        if saved.get("fingerprint") == job.fingerprint:
            return {**saved, "spent": {"wall_s": 0.0, "cpu_s": 0.0, "child_cpu_s": 0.0}}
    torch.set_num_threads(job.threads)
    resume = (job.run_dir / TP_STATE).is_file()
    if job.announce:
        log.info("%s %s", "resuming" if resume else "starting", job.label)
    res = train(job.trainset_root, job.run_dir, job.config, resume=resume, progress=job.progress,
                cache_dir=job.features_dir)
    t_eval = time.perf_counter()
    net, extra = load_model(job.run_dir / MODEL_FILE)
    report = evaluate_items(net, test_items(job.test_root, job.test_imu_noise, job.test_noise_seed, job.data_fingerprint))
    report.source = f"study test split: {job.test_root} (imu_noise={job.test_imu_noise}, seed={job.test_noise_seed})"
    last = res.history[-1] if res.history else {}
    result = {"test": report.metrics, "best_epoch": extra.get("epoch"), "epochs": job.config.epochs,
              "trained_epochs": len(res.history), "stopped_early": res.stopped_early, "trainset": job.trainset,
              "train_wall_s": last.get("elapsed_s"), "train_cpu_s": last.get("cpu_elapsed_s"),
              "eval_s": round(time.perf_counter() - t_eval, 2), "fingerprint": job.fingerprint}
    with signals.shielded():  # a finished run returns its result even when asked to stop now
        atomic_write_json(job.run_dir / "eval_test.json", report.as_json())
        atomic_write_json(done_file, result)
        (job.run_dir / TP_STATE).unlink(missing_ok=True)  # 3x the weights; only needed to resume
    return {**result, "spent": {"wall_s": round(time.perf_counter() - t0, 2),
                                "cpu_s": round(time.process_time() - c0, 2), "child_cpu_s": 0.0}}


def strip_spent(result: dict[str, Any]) -> dict[str, Any]:
    """A :func:`train_and_evaluate` result as the unit records it (its timing goes to ``spent``)."""
    return {k: v for k, v in result.items() if k != "spent"}


def run_unit(ledger: UnitLedger, key: str, job: RunJob, label: str | None = None) -> dict[str, Any]:
    """Unit ``run/<variant>/s<seed>``: ``job`` trained and evaluated in this process."""
    return ledger.run(key, job.fingerprint, lambda _resuming: strip_spent(train_and_evaluate(job)), [job.run_dir],
                      label)


def dip_unit(ledger: UnitLedger, key: str, fp: str, run_dir: Path, dip_dir: Path, label: str) -> dict[str, Any]:
    """Unit ``dip/<variant>/s<seed>``: the model in ``run_dir`` on the DIP-IMU test split in ``dip_dir``."""
    from poseaug_stream.mocap.evaluate import evaluate_dip
    from poseaug_stream.mocap.model import load_model
    from poseaug_stream.mocap.train import MODEL_FILE

    def work(_resuming: bool) -> dict[str, Any]:
        net, _ = load_model(run_dir / MODEL_FILE)
        report = evaluate_dip(net, dip_dir)
        atomic_write_json(run_dir / "eval_dip.json", report.as_json())
        return {"dip": report.metrics, "sequences": len(report.per_sequence), "skipped": len(report.skipped)}

    return ledger.run(key, fp, work, [], label)

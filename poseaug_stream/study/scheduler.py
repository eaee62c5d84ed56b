"""Scheduling a study: which units run, in what order, where (this process or a worker), resumable.

Units, in order (each keyed in ``RESULTS_DIR/state.json`` with a fingerprint of every setting
and upstream unit it depends on, :mod:`.fingerprints`; each one's work is a function of
:mod:`.units`):

1. ``data`` - the basic/val/test dataset (:mod:`.data`);
2. ``vae/<decoder>`` - stage 1 training on the basic train split (val split for validation);
   ``prior`` instead for the arms with ``vae = "prior"``: the ``[prior]`` file read and checked
   (frame rate, decoder), its sha256 recorded; nothing trained;
3. ``augment/<tag>[/s<seed>]`` - the kinematic copies, as many as the largest factor (``<tag>``:
   the decoder for the self-trained VAE, ``prior-<decoder>`` for the prior);
4. ``physics/<tag>[/s<seed>]`` - stage 2 on those copies (when an arm uses physics);
   ``imu/augment/...`` and ``imu/physics/...``: the copies' virtual IMU against their sources';
5. ``run/<variant>/s<seed>`` - TransPose training on the variant's training set, then the
   evaluation on the fixed test set (IMU with the test-side noise model, a fixed draw);
6. ``dip/<variant>/s<seed>`` - the same model on the DIP-IMU test split (with ``dip``);
7. ``reference/s<seed>`` - in a suite, the suite's reference model on this study's test set
   (:mod:`.reference`).

A unit whose record is ``done`` with the same fingerprint is skipped; one that was interrupted
or failed continues from what it left on disk (every stage below is resumable: VAE and TransPose
per epoch, generation per group of clips, physics per sequence); one whose fingerprint changed
is started again from scratch (:class:`~.state.UnitLedger`). Runs go seed by seed (all variants
of seed 0 first), so a study cut short still has complete comparisons; a stage is built when the
first run that needs it comes up. A failed run is recorded and the others go on; a failed stage
stops the study.

Ctrl-C or SIGTERM (:mod:`poseaug_stream.utils.signals`): nothing more is started, the running
units stop within seconds keeping their last epoch / clip group / sequence, a run that finished
meanwhile is recorded as done, the others as interrupted, and no worker process is left (they
also exit on their own when this process is killed). A second Ctrl-C stops at once.

Layout of ``RESULTS_DIR``: ``state.json``, ``results.json``, ``results.md``, ``*.png``,
``runs/<variant>_s<seed>/`` (TransPose run: logs, learning curve, ``eval_*.json``, ``model.pt``),
``vae/<decoder>/`` (VAE logs, loss curve, ``vae.pt``), ``cache/`` (data, copies, IMU features)
and a ``.gitignore`` that keeps the cache and the weights out of git. A finished run or VAE
keeps its weights (a later ``--dip`` evaluates them) but not its resumable training state
(optimiser included, three times their size).
"""

from __future__ import annotations

import logging
import signal
import time
from concurrent.futures import CancelledError
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

from poseaug_stream.study import fingerprints as fps
from poseaug_stream.study import units
from poseaug_stream.study.arms import (
    Source, StudyError, TrainSet, Variant, build_trainset, decoder_times, mocap_config, physics_decoders,
    plan_variants, run_epochs,
)
from poseaug_stream.study.config import ExperimentConfig
from poseaug_stream.study.prior import file_sha256
from poseaug_stream.study.record import StudyRecord
from poseaug_stream.study.state import STATE_FILE, StudyLock, StudyState, UnitLedger
from poseaug_stream.study.units import RunJob, strip_spent, train_and_evaluate
from poseaug_stream.utils import signals, worker_pool
from poseaug_stream.utils.atomic import atomic_write_text
from poseaug_stream.utils.signals import StopRequested

log = logging.getLogger(__name__)

GITIGNORE = """# Written by 'poseaug experiment run': regenerable data and weights stay out of git.
cache/
*.pt
*.safetensors
"""
STOP_GRACE_S = 15.0  # on a stop, running TransPose runs get this long to return before they are killed


def _init_worker(level: int) -> None:
    """Logging in a spawned run worker (the parent's configuration is not inherited)."""
    logging.basicConfig(level=level, format="%(levelname)s [%(processName)s] %(name)s: %(message)s")


class StudyRunner:
    """Runs (or resumes) a study into ``results_dir``; see the module docstring.

    The stage methods (:meth:`data`, :meth:`vae`, :meth:`prior`, :meth:`source`,
    :meth:`trainset`) compute a unit's fingerprint and folders, hand them to its function in
    :mod:`.units` once, and remember what later units need."""

    def __init__(self, config: ExperimentConfig, results_dir: str | Path, dip: str | Path | None = None,
                 progress: bool = True, command: str | None = None, data_version: str | None = None):
        """``data_version``: a fingerprint of the data's content, when its settings do not
        determine it (the reference's corpus: the same folder, other clips); with it a change
        of content starts every unit again."""
        self.config = config
        self.data_version = data_version
        self.root = Path(results_dir)
        self.cache = self.root / "cache"
        self.dip = None if dip is None else Path(dip)
        self.progress = progress
        self.command = command
        self.root.mkdir(parents=True, exist_ok=True)
        if not (self.root / ".gitignore").is_file():
            atomic_write_text(self.root / ".gitignore", GITIGNORE)
        self.state = StudyState(self.root / STATE_FILE)
        if command is not None:  # kept with the state: `experiment report` and a resume say what ran
            self.state.command = command
        self.ledger = UnitLedger(self.state)
        self.variants = plan_variants(config)
        self._data_fp = ""
        self._index = None
        self._sources: dict[tuple[Source, int | None], tuple[Path, str]] = {}
        self._vae_fp: dict[str, str] = {}
        self._prior: dict[str, Any] | None = None
        self._trainsets: dict[str, tuple[TrainSet, str]] = {}

    def unit(self, key: str, fp: str, work: Callable[[bool], dict[str, Any]], outputs: list[Path],
             label: str | None = None) -> dict[str, Any]:
        """Run ``work(resuming)`` as unit ``key`` of this study's state unless it is done with
        fingerprint ``fp`` (then its recorded result); ``outputs`` are removed when ``fp`` changed."""
        return self.ledger.run(key, fp, work, outputs, label)

    def record(self) -> StudyRecord:
        """What the report is made of: this study's config, folder and unit records as they are now."""
        return StudyRecord.of_state(self.config, self.root, self.state, self.dip)

    # -- stages -------------------------------------------------------------------------------

    def data(self):
        """The study's dataset (basic train / val / test)."""
        if self._index is None:
            self._data_fp = fps.data_fingerprint(self.config.data, self.data_version)
            self._index = units.data_unit(self.ledger, self.config.data, self.cache / "data", self._data_fp,
                                          self.progress)
        return self._index

    @property
    def data_fingerprint(self) -> str:
        """The fingerprint of the study's data (after :meth:`data`)."""
        self.data()
        return self._data_fp

    def vae(self, decoder: str) -> Path:
        """Train (or reuse) the VAE with ``decoder`` on the basic set -> its ``vae.pt``."""
        index = self.data()
        fp = fps.vae_fingerprint(self._data_fp, self.config.vae, decoder)
        self._vae_fp[decoder] = fp
        return units.vae_unit(self.ledger, index, self.config.vae, decoder, self.root / "vae" / decoder, fp,
                              self.progress)

    def prior(self) -> dict[str, Any]:
        """Unit ``prior``: the ``[prior]`` file read (frame rate, decoder, latent scale, sha256) and
        checked against the basic set and the prior arms (InputError naming the file otherwise)."""
        settings = self.config.prior
        if settings is None:
            raise StudyError("no [prior] in the config")
        if self._prior is None:
            index = self.data()
            sha = file_sha256(settings.file)
            latent_scale = self.config.generation.latent_scale
            arms = {a.name: a.decoder for a in self.config.arms if a.kind == "poseaug" and a.vae == "prior"}
            info = units.prior_unit(self.ledger, settings, sha, latent_scale,
                                    fps.prior_unit_fingerprint(sha, settings, latent_scale),
                                    {e.id: float(e.fps or 60.0) for e in index.ok if e.split == "train"}, arms)
            self._prior = {**info, "fingerprint": fps.prior_source_fingerprint(sha, info["decoder"])}
        return self._prior

    def source(self, source: Source, seed: int | None) -> tuple[Path, str]:
        """The folder of ``source``'s copies (for ``seed`` when augmentation is per seed) and its
        fingerprint."""
        key = (source, seed)
        if key in self._sources:
            return self._sources[key]
        times = decoder_times(self.config)[source.tag]
        tag = source.tag + ("" if seed is None else f"_s{seed}")
        base = self.cache / "augment" / tag
        kin_dir = base / "kinematic"
        clips = self.data().files("train")
        gen = replace(self.config.generation, times=times,
                      seed=self.config.generation.seed + (0 if seed is None else seed))
        if source.vae == "prior":  # the pretrained file: nothing trained, its copies depend on it and the clips
            prior = self.prior()
            vae_path = Path(prior["file"])
            gen = replace(gen, latent_scale=prior["latent_scale"])
            kin_fp = fps.prior_augment_fingerprint(prior["fingerprint"], self._data_fp, gen)
        else:
            vae_path = self.vae(source.decoder)
            kin_fp = fps.augment_fingerprint(self._vae_fp[source.decoder], gen)
        suffix = "" if seed is None else f"/s{seed}"
        what = f"{source.decoder} decoder" + ("" if source.vae == "self" else " of the prior")
        kin_key = f"augment/{source.tag}{suffix}"
        units.augment_unit(self.ledger, kin_key, kin_fp, vae_path, clips, kin_dir, gen, times,
                           f"augmentation ({what}, {times}x)", self.progress)
        units.imu_fidelity_unit(self.ledger, kin_key, fps.imu_fingerprint(kin_fp), clips, kin_dir, times)
        result = (kin_dir, kin_fp)
        if source.physics:
            phys_dir = base / "physics"
            phys_fp = fps.physics_fingerprint(kin_fp, self.config.physics)
            phys_key = f"physics/{source.tag}{suffix}"
            st = self.config.study
            units.physics_unit(self.ledger, phys_key, phys_fp, clips, kin_dir, phys_dir, times, self.config.physics,
                               "serial" if st.physics_executor == "serial" else "process", st.physics_workers,
                               f"physics ({what}, {times}x)", self.progress)
            units.imu_fidelity_unit(self.ledger, phys_key, fps.imu_fingerprint(phys_fp), clips, phys_dir, times)
            result = (phys_dir, phys_fp)
        self._sources[key] = result
        return result

    def trainset(self, variant: Variant, seed: int) -> tuple[TrainSet, str]:
        """The training set of ``variant`` (copies of ``seed``'s augmentation when per seed)."""
        index = self.data()
        copies, src_fp = None, None
        aug_seed = seed if self.config.per_seed_augmentation else None
        tag = variant.key + ("" if aug_seed is None or variant.source is None else f"_s{seed}")
        if tag not in self._trainsets:
            if variant.source is not None:
                copies, src_fp = self.source(variant.source, aug_seed)
            ts = build_trainset(variant, index, copies, self.cache / "trainsets" / tag)
            self._trainsets[tag] = (ts, fps.trainset_fingerprint(self._data_fp, src_fp, variant.factor))
        return self._trainsets[tag]

    def test_items(self) -> list:
        """The fixed test set (IMU with the test-side noise model, one draw for every run)."""
        d = self.config.data
        return units.test_items(self.data().root, d.test_imu_noise, d.test_noise_seed, self._data_fp)

    def run_job(self, variant: Variant, seed: int, label: str | None = None) -> tuple[str, RunJob]:
        """The unit key and the self-contained job (picklable: it runs in a worker process with
        ``jobs`` > 1) that trains TransPose on ``variant``'s training set with ``seed`` and evaluates it."""
        ts, ts_fp = self.trainset(variant, seed)
        basic_frames = sum(e.frames or 0 for e in self.data().ok if e.split == "train")
        cfg = mocap_config(self.config, variant, seed, basic_frames, ts.train_frames)
        d = self.config.data
        fp = fps.run_fingerprint(ts_fp, cfg, d.test_imu_noise, d.test_noise_seed)
        job = RunJob(label=label or f"{variant.label}, seed {seed}", trainset_root=ts.root,
                     trainset=ts.as_json(), run_dir=self.root / "runs" / f"{variant.key}_s{seed}", config=cfg,
                     features_dir=self.cache / "features", test_root=self.data().root,
                     test_imu_noise=d.test_imu_noise, test_noise_seed=d.test_noise_seed,
                     data_fingerprint=self._data_fp, threads=self.config.study.threads,
                     progress=self.progress, fingerprint=fp)
        return f"run/{variant.key}/s{seed}", job

    def run(self, variant: Variant, seed: int, label: str | None = None) -> dict[str, Any]:
        """Train TransPose on ``variant``'s training set with ``seed``, then evaluate it (in this process)."""
        key, job = self.run_job(variant, seed, label)
        return units.run_unit(self.ledger, key, job, label)

    def dip_eval(self, variant: Variant, seed: int, run_result: dict[str, Any]) -> dict[str, Any]:
        """The run's model on the DIP-IMU test split."""
        fp = fps.dip_fingerprint(run_result.get("fingerprint"), str(self.dip.resolve()))
        return units.dip_unit(self.ledger, f"dip/{variant.key}/s{seed}", fp, self.root / "runs" / f"{variant.key}_s{seed}",
                              self.dip, f"DIP-IMU eval of {variant.label} seed {seed}")

    # -- the whole study ----------------------------------------------------------------------

    def run_all(self) -> dict[str, Any]:
        """Every unit of the study, then ``results.json``, ``results.md`` and the plots."""
        import torch

        from poseaug_stream.study.report import write_report

        threads = torch.get_num_threads()
        started = time.strftime("%Y-%m-%dT%H:%M:%S")
        failures: list[dict[str, str]] = []
        with signals.handle_signals(), StudyLock(self.root):
            torch.set_num_threads(self.config.study.threads)
            try:
                self._run_units(failures)
            finally:
                torch.set_num_threads(threads)
            return write_report(self.record(), started=started, failures=failures)

    def _planned_runs(self):
        """(variant, seed, label) of every run, seed by seed."""
        seeds = self.config.study.seeds
        total = len(seeds) * len(self.variants)
        i = 0
        for seed in seeds:
            for variant in self.variants:
                i += 1
                yield variant, seed, f"[{i}/{total}] {variant.label}, seed {seed}"

    def _run_units(self, failures: list[dict[str, str]]) -> None:
        """Data, then every run seed by seed (the stages each needs on first use)."""
        self.data()
        if self.config.prior is not None and any(t.startswith("prior-") for t in decoder_times(self.config)):
            self.prior()  # a prior that does not fit fails now, not after hours of runs
        if self.config.study.jobs > 1:
            self._run_units_parallel(failures, self.config.study.jobs)
            return
        for variant, seed, label in self._planned_runs():
            self.trainset(variant, seed)  # the stages it needs: a failure there stops the study
            try:
                result = self.run(variant, seed, label)
                if self.dip is not None:
                    self.dip_eval(variant, seed, result)
            except Exception as exc:  # noqa: BLE001 - one failed run is recorded, the others go on
                log.error("%s failed: %s: %s", label, type(exc).__name__, exc)
                failures.append({"run": f"{variant.key}/s{seed}", "error": f"{type(exc).__name__}: {exc}"})

    def _run_units_parallel(self, failures: list[dict[str, str]], jobs: int) -> None:
        """As :meth:`_run_units`, with the TransPose runs in ``jobs`` worker processes.

        This process builds the stages (data, VAEs, copies, physics) in run order while the
        workers train the runs already submitted, and is the only writer of ``state.json``.
        Workers are spawned, not forked: this process has run torch (its thread pools do not
        survive a fork). On a stop (Ctrl-C, SIGTERM, a failed stage) nothing more is handed
        out, the workers are told to stop (a run keeps its last epoch) and whatever finished
        meanwhile is recorded as done; see :func:`~poseaug_stream.utils.worker_pool.stop_pool`."""
        from concurrent.futures import FIRST_COMPLETED, wait

        pending: dict[Any, tuple[str, Variant, int, str, dict[str, Any]]] = {}

        def collect(done, stopping: bool = False) -> None:
            for fut in done:
                key, variant, seed, label, prev = pending.pop(fut)
                try:
                    result = fut.result()
                except (KeyboardInterrupt, CancelledError):  # the worker was told to stop
                    self.state.update(key, status="interrupted")
                    if not stopping:  # a worker stopped on its own (SIGTERM to it): the study stops
                        raise StopRequested(signals.stop_requested() or signal.SIGTERM) from None
                    continue
                except Exception as exc:  # noqa: BLE001 - recorded, the others go on
                    self.state.update(key, status="failed", error=f"{type(exc).__name__}: {exc}")
                    log.error("%s failed: %s: %s", label, type(exc).__name__, exc)
                    failures.append({"run": f"{variant.key}/s{seed}", "error": f"{type(exc).__name__}: {exc}"})
                    continue
                self.ledger.finish(key, label, strip_spent(result), result["spent"], prev)
                if self.dip is not None and not stopping:
                    self.dip_eval(variant, seed, result)

        level = logging.getLogger().getEffectiveLevel()
        pool = worker_pool.spawn_pool(jobs, _init_worker, (level,))
        try:
            for variant, seed, label in self._planned_runs():
                key, job = self.run_job(variant, seed, label)  # builds the stages it needs
                with signals.deferred():
                    collect([f for f in pending if f.done()])
                    started = self.ledger.start(key, job.fingerprint, [job.run_dir], label, queued=True)
                    if started is None:  # done before
                        if self.dip is not None:
                            self.dip_eval(variant, seed, self.state.get(key)["result"])
                        continue
                    fut = worker_pool.submit(pool, train_and_evaluate, replace(job, progress=False, announce=True))
                    pending[fut] = (key, variant, seed, label, started)
            while pending:
                done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                with signals.deferred():
                    collect(done)
        except BaseException as exc:
            with signals.deferred():  # a second signal still exits at once
                if pending:
                    log.info("stopping %d queued or running TransPose runs (%s)", len(pending), type(exc).__name__)
                done, _ = worker_pool.stop_pool(pool, list(pending), STOP_GRACE_S)
                collect(done, stopping=True)
                for key, *_ in pending.values():
                    self.state.update(key, status="interrupted")
                pending.clear()
            raise
        pool.shutdown(wait=True)


def run_study(config: ExperimentConfig, results_dir: str | Path, dip: str | Path | None = None,
              progress: bool = True, command: str | None = None) -> dict[str, Any]:
    """Run (or resume) a whole study; returns the content of ``results.json``."""
    return StudyRunner(config, results_dir, dip, progress, command).run_all()


def plan_study(config: ExperimentConfig, results_dir: str | Path, progress: bool = False,
               data_version: str | None = None) -> list[dict[str, Any]]:
    """Every unit the study will run with its amount of work (frame-epochs for training, output
    frames for generation and physics), for :func:`~.report.estimate_study`. Prepares the data
    (into ``results_dir``'s cache) to know its sizes and checks the prior; trains nothing."""
    runner = StudyRunner(config, results_dir, progress=progress, data_version=data_version)
    index = runner.data()
    if any(t.startswith("prior-") for t in decoder_times(config)):
        runner.prior()
    basic = int(sum(e.frames or 0 for e in index.ok if e.split == "train"))
    val = int(sum(e.frames or 0 for e in index.ok if e.split == "val"))
    rows: list[dict[str, Any]] = []
    times = decoder_times(config)
    groups = config.study.seeds if config.per_seed_augmentation else (None,)
    for decoder in sorted(times):
        if not decoder.startswith("prior-"):  # a prior is not trained
            rows.append({"unit": "vae", "key": f"vae/{decoder}", "work": basic * config.vae.epochs,
                         "val_frames": val})
        for g in groups:
            sfx = "" if g is None else f"/s{g}"
            rows.append({"unit": "augment", "key": f"augment/{decoder}{sfx}", "work": basic * times[decoder]})
            if decoder in physics_decoders(config):
                rows.append({"unit": "physics", "key": f"physics/{decoder}{sfx}", "work": basic * times[decoder]})
    for seed in config.study.seeds:
        for v in runner.variants:
            frames = basic * (v.factor + 1)
            epochs = run_epochs(config, basic, frames)
            rows.append({"unit": "run", "key": f"run/{v.key}/s{seed}", "work": frames * epochs, "frames": frames,
                         "epochs": epochs})
    return rows


__all__ = ["STOP_GRACE_S", "StudyRunner", "plan_study", "run_study"]

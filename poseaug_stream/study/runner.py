"""Running a study: every stage once, every run once, resumable unit by unit.

Units, in order (each keyed in ``RESULTS_DIR/state.json`` with a fingerprint of every setting
and upstream unit it depends on):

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
is started again from scratch. Runs go seed by seed (all variants of seed 0 first), so a study
cut short still has complete comparisons. A failed run is recorded and the others go on; a failed
stage stops the study.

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

import functools
import hashlib
import json
import logging
import resource
import shutil
import signal
import time
from concurrent.futures import CancelledError
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Callable

from poseaug_stream.study.arms import (
    Source, StudyError, TrainSet, Variant, build_trainset, copy_path, decoder_times, measure_copies, mocap_config,
    physics_decoders, plan_variants,
)
from poseaug_stream.study.prior import check_prior, describe_prior, file_sha256
from poseaug_stream.study.config import ExperimentConfig
from poseaug_stream.errors import InputError
from poseaug_stream.utils import signals, worker_pool
from poseaug_stream.utils.atomic import atomic_write_json, atomic_write_text, read_json_object
from poseaug_stream.utils.signals import StopRequested

log = logging.getLogger(__name__)

STATE_FILE = "state.json"
STATE_FORMAT = "poseaug_stream.experiment_state"
GITIGNORE = """# Written by 'poseaug experiment run': regenerable data and weights stay out of git.
cache/
*.pt
*.safetensors
"""


def fingerprint(*parts: Any) -> str:
    """A short stable hash of JSON-able ``parts``."""
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class StudyState:
    """``state.json``: one record per unit (status, fingerprint, timings, result), saved atomically
    on every change."""

    def __init__(self, path: Path):
        self.path = path
        self.units: dict[str, dict[str, Any]] = {}
        self.command: str | None = None  # the command line of the last `experiment run` (for the report)
        if path.is_file():
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise InputError(path, None, f"unreadable study state ({exc}); remove it to start again") from exc
            if data.get("format") != STATE_FORMAT:
                raise InputError(path, "format", f"not a study state (expected {STATE_FORMAT!r})")
            self.units = data.get("units", {})
            self.command = data.get("command") if isinstance(data.get("command"), str) else None

    def get(self, key: str) -> dict[str, Any] | None:
        return self.units.get(key)

    def update(self, key: str, **values: Any) -> None:
        self.units.setdefault(key, {}).update(values)
        self.save()

    def save(self) -> None:
        atomic_write_json(self.path, {"format": STATE_FORMAT, "version": 1, "command": self.command,
                                      "units": self.units})


class StudyLock:
    """``RESULTS_DIR/.lock`` holding this process's pid while a study runs, so that two runs never
    write the same state; a lock whose process is gone is taken over."""

    def __init__(self, root: Path):
        self.path = root / ".lock"

    def __enter__(self) -> "StudyLock":
        import os

        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().strip() or "0")
                except (OSError, ValueError):
                    pid = 0
                if pid > 0 and _alive(pid):
                    raise InputError(self.path.parent, None, f"another study is running in this folder (pid {pid})")
                self.path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(str(os.getpid()))
            return self
        raise InputError(self.path, None, "could not take the study lock")

    def __exit__(self, *exc) -> None:
        self.path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _child_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


RESULT_FILE = "result.json"
STOP_GRACE_S = 15.0  # on a stop, running TransPose runs get this long to return before they are killed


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
def _test_items(root: Path, imu_noise: str, noise_seed: int, data_fp: str) -> list:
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
    report = evaluate_items(net, _test_items(job.test_root, job.test_imu_noise, job.test_noise_seed, job.data_fingerprint))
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


def _strip_spent(result: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in result.items() if k != "spent"}


def _init_worker(level: int) -> None:
    """Logging in a spawned run worker (the parent's configuration is not inherited)."""
    logging.basicConfig(level=level, format="%(levelname)s [%(processName)s] %(name)s: %(message)s")


class StudyRunner:
    """Runs (or resumes) a study into ``results_dir``; see the module docstring."""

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
        self.variants = plan_variants(config)
        self._data_fp = ""
        self._index = None
        self._sources: dict[tuple[Source, int | None], tuple[Path, str]] = {}
        self._vae_fp: dict[str, str] = {}
        self._prior: dict[str, Any] | None = None
        self._trainsets: dict[str, tuple[TrainSet, str]] = {}

    # -- unit bookkeeping ---------------------------------------------------------------------

    def _start(self, key: str, fp: str, outputs: list[Path], label: str | None = None,
               queued: bool = False) -> dict[str, Any] | None:
        """Mark ``key`` running unless it is done with fingerprint ``fp`` (then None). Returns
        ``{"resuming": bool, "spent": time already recorded}``; when the settings changed, the
        stale ``outputs`` are removed first. ``queued``: handed to a worker, which says when it starts."""
        rec = self.state.get(key)
        if rec is not None and rec.get("fingerprint") == fp and rec.get("status") == "done":
            return None
        resuming = rec is not None and rec.get("fingerprint") == fp
        if rec is not None and not resuming:
            log.info("%s: settings changed since it ran: starting it again", key)
            for path in outputs:
                if path.is_dir():
                    shutil.rmtree(path)
        log.info("%s %s", "queued" if queued else "resuming" if resuming else "starting", label or key)
        self.state.update(key, fingerprint=fp, status="running", started=time.strftime("%Y-%m-%dT%H:%M:%S"),
                          error=None)
        return {"resuming": resuming, "spent": dict(rec.get("spent") or {}) if resuming else {}}

    def _finish(self, key: str, label: str | None, result: dict[str, Any], spent: dict[str, float],
                started: dict[str, Any]) -> None:
        prev = started["spent"]
        total = {k: round(v + float(prev.get(k, 0.0)), 2) for k, v in spent.items()}
        self.state.update(key, status="done", result=result, spent=total, finished=time.strftime("%Y-%m-%dT%H:%M:%S"))
        log.info("%s done in %.0f s (cpu %.0f s)", label or key, spent["wall_s"], spent["cpu_s"] + spent["child_cpu_s"])

    def unit(self, key: str, fp: str, work: Callable[[bool], dict[str, Any]], outputs: list[Path],
             label: str | None = None) -> dict[str, Any]:
        """Run ``work(resuming)`` as unit ``key`` of this study's state unless it is done with
        fingerprint ``fp`` (then its recorded result); ``outputs`` are removed when ``fp`` changed."""
        return self._unit(key, fp, work, outputs, label)

    def _unit(self, key: str, fp: str, work: Callable[[bool], dict[str, Any]], outputs: list[Path],
              label: str | None = None) -> dict[str, Any]:
        """Run ``work(resuming)`` unless ``key`` is done with fingerprint ``fp``; returns its result."""
        started = self._start(key, fp, outputs, label)
        if started is None:
            return self.state.get(key)["result"]
        t0, c0, k0 = time.perf_counter(), time.process_time(), _child_cpu_s()
        try:
            result = work(started["resuming"])
        except KeyboardInterrupt:
            self.state.update(key, status="interrupted")
            raise
        except Exception as exc:
            self.state.update(key, status="failed", error=f"{type(exc).__name__}: {exc}")
            raise
        spent = {"wall_s": round(time.perf_counter() - t0, 2), "cpu_s": round(time.process_time() - c0, 2),
                 "child_cpu_s": round(_child_cpu_s() - k0, 2)}
        with signals.deferred():  # a unit that finished is recorded as finished
            self._finish(key, label, result, spent, started)
        return result

    # -- stages -------------------------------------------------------------------------------

    def data(self):
        """The study's dataset (basic train / val / test)."""
        from poseaug_stream.study.data import prepare_data

        if self._index is None:
            settings = self.config.data
            self._data_fp = fingerprint("data", asdict(settings)) if self.data_version is None else \
                fingerprint("data", asdict(settings), self.data_version)
            out = self.cache / "data"
            holder: dict[str, Any] = {}

            def work(_resuming: bool) -> dict[str, Any]:
                index, summary = prepare_data(settings, out, self.progress)
                holder["index"] = index
                return summary

            summary = self._unit("data", self._data_fp, work, [out])
            if "index" not in holder:  # done before: reopen it (cheap)
                from poseaug_stream.data.dataset import load_dataset

                holder["index"] = load_dataset(summary["root"])
            self._index = holder["index"]
        return self._index

    @property
    def data_fingerprint(self) -> str:
        """The fingerprint of the study's data (after :meth:`data`)."""
        self.data()
        return self._data_fp

    def _frames(self, files: list[Path]):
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

    def vae(self, decoder: str) -> Path:
        """Train (or reuse) the VAE with ``decoder`` on the basic set -> its ``vae.pt``."""
        from poseaug_stream.augment.train_vae import STATE_FILE as STATE_FILE_VAE
        from poseaug_stream.augment.train_vae import VAE_FILE, train_vae
        from poseaug_stream.augment.vae import VAEConfig

        index = self.data()
        run_dir = self.root / "vae" / decoder
        fp = fingerprint("vae", self._data_fp, asdict(self.config.vae), decoder)
        self._vae_fp[decoder] = fp

        def work(resuming: bool) -> dict[str, Any]:
            train, fps = self._frames(index.files("train"))
            val, _ = self._frames(index.files("val"))
            res = train_vae(train, val, fps, run_dir, self.config.vae, resume=resuming, progress=self.progress,
                            data_info={"dataset": str(index.root), "split": "train"},
                            model_config=VAEConfig(decoder=decoder))
            last = res.history[-1] if res.history else {}
            (run_dir / STATE_FILE_VAE).unlink(missing_ok=True)  # 3x the weights; only needed to resume
            return {"epochs": len(res.history), "train_recon": last.get("train_recon"),
                    "val_recon": last.get("val_recon"), "train_frames": int(sum(f.shape[0] for f in train))}

        self._unit(f"vae/{decoder}", fp, work, [run_dir], f"VAE ({decoder} decoder)")
        return run_dir / VAE_FILE

    def prior(self) -> dict[str, Any]:
        """Unit ``prior``: the ``[prior]`` file read (frame rate, decoder, latent scale, sha256) and
        checked against the basic set and the prior arms (InputError naming the file otherwise)."""
        settings = self.config.prior
        if settings is None:
            raise StudyError("no [prior] in the config")
        if self._prior is None:
            index = self.data()
            sha = file_sha256(settings.file)
            fp = fingerprint("prior", sha, asdict(settings), self.config.generation.latent_scale)
            info = self._unit("prior", fp, lambda _r: describe_prior(settings, sha, self.config.generation.latent_scale),
                              [], f"prior {Path(settings.file).name}")
            arms = {a.name: a.decoder for a in self.config.arms if a.kind == "poseaug" and a.vae == "prior"}
            check_prior(info, settings.file, {e.id: float(e.fps or 60.0) for e in index.ok if e.split == "train"}, arms)
            self._prior = {**info, "fingerprint": fingerprint("prior", sha, info["decoder"])}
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
            kin_fp = fingerprint("augment", prior["fingerprint"], self._data_fp, asdict(gen))
        else:
            vae_path = self.vae(source.decoder)
            kin_fp = fingerprint("augment", self._vae_fp[source.decoder], asdict(gen))
        suffix = "" if seed is None else f"/s{seed}"
        what = f"{source.decoder} decoder" + ("" if source.vae == "self" else " of the prior")

        def generate(_resuming: bool) -> dict[str, Any]:
            from poseaug_stream.augment.files import SourceClip, augment_clips
            from poseaug_stream.augment.vae import load_vae

            vae = load_vae(vae_path)
            report = augment_clips(vae.model, vae.fps, [SourceClip(p, "train") for p in clips], kin_dir, gen,
                                   progress=self.progress)
            out = report.as_dict()
            out.update(times=times, copies=len(clips) * times)
            return out

        self._unit(f"augment/{source.tag}{suffix}", kin_fp, generate, [kin_dir],
                   f"augmentation ({what}, {times}x)")
        self._imu_fidelity(f"augment/{source.tag}{suffix}", kin_fp, clips, kin_dir, times)
        result = (kin_dir, kin_fp)
        if source.physics:
            phys_dir = base / "physics"
            phys_fp = fingerprint("physics", kin_fp, self.config.physics.to_dict())

            def optimise(_resuming: bool) -> dict[str, Any]:
                from poseaug_stream.augment.physics import optimize_files

                inputs = [copy_path(kin_dir, c, k) for c in clips for k in range(times)]
                outputs = [copy_path(phys_dir, c, k) for c in clips for k in range(times)]
                phys_dir.mkdir(parents=True, exist_ok=True)
                st = self.config.study
                executor = "serial" if st.physics_executor == "serial" else "process"
                report = optimize_files(inputs, outputs, self.config.physics, executor=executor,
                                        workers=st.physics_workers, resume=True, progress=self.progress)
                if report.failed:
                    raise StudyError(f"stage 2 failed on {len(report.failed)} copies, e.g. {report.failed[0]}")
                out = {k: v for k, v in report.as_dict().items() if k not in ("per_sequence", "errors")}
                out.update(measure_copies(clips, phys_dir, times))
                return out

            self._unit(f"physics/{source.tag}{suffix}", phys_fp, optimise, [phys_dir],
                       f"physics ({what}, {times}x)")
            self._imu_fidelity(f"physics/{source.tag}{suffix}", phys_fp, clips, phys_dir, times)
            result = (phys_dir, phys_fp)
        self._sources[key] = result
        return result

    def _imu_fidelity(self, stage_key: str, stage_fp: str, clips: list[Path], copies_dir: Path, times: int) -> None:
        """Unit ``imu/<stage_key>``: the copies' virtual IMU against their sources'
        (:func:`~poseaug_stream.augment.metrics.imu_fidelity`), for the report."""
        from poseaug_stream.augment.metrics import ImuFidelity, imu_fidelity
        from poseaug_stream.data.motion import load_motion

        def work(_resuming: bool) -> dict[str, Any]:
            items = [imu_fidelity(load_motion(c), [load_motion(copy_path(copies_dir, c, k)) for k in range(times)])
                     for c in clips]
            return ImuFidelity.combine(items).as_dict()

        self._unit(f"imu/{stage_key}", fingerprint("imu", stage_fp, 1), work, [], f"IMU fidelity of {stage_key}")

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
            self._trainsets[tag] = (ts, fingerprint("trainset", self._data_fp, src_fp, variant.factor))
        return self._trainsets[tag]

    def test_items(self) -> list:
        """The fixed test set (IMU with the test-side noise model, one draw for every run)."""
        d = self.config.data
        return _test_items(self.data().root, d.test_imu_noise, d.test_noise_seed, self._data_fp)

    def run_job(self, variant: Variant, seed: int, label: str | None = None) -> tuple[str, "RunJob"]:
        """The unit key and the self-contained job (picklable: it runs in a worker process with
        ``jobs`` > 1) that trains TransPose on ``variant``'s training set with ``seed`` and evaluates it."""
        ts, ts_fp = self.trainset(variant, seed)
        basic_frames = sum(e.frames or 0 for e in self.data().ok if e.split == "train")
        cfg = mocap_config(self.config, variant, seed, basic_frames, ts.train_frames)
        d = self.config.data
        settings = {k: v for k, v in cfg.as_json().items() if k != "threads"}  # threads change no result
        fp = fingerprint("run", ts_fp, settings, d.test_imu_noise, d.test_noise_seed)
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
        return self._unit(key, job.fingerprint, lambda _resuming: _strip_spent(train_and_evaluate(job)),
                          [job.run_dir], label)

    def dip_eval(self, variant: Variant, seed: int, run_result: dict[str, Any]) -> dict[str, Any]:
        """The run's model on the DIP-IMU test split."""
        from poseaug_stream.mocap.evaluate import evaluate_dip
        from poseaug_stream.mocap.model import load_model
        from poseaug_stream.mocap.train import MODEL_FILE

        run_dir = self.root / "runs" / f"{variant.key}_s{seed}"
        fp = fingerprint("dip", run_result.get("fingerprint"), str(self.dip.resolve()))

        def work(_resuming: bool) -> dict[str, Any]:
            net, _ = load_model(run_dir / MODEL_FILE)
            report = evaluate_dip(net, self.dip)
            atomic_write_json(run_dir / "eval_dip.json", report.as_json())
            return {"dip": report.metrics, "sequences": len(report.per_sequence), "skipped": len(report.skipped)}

        return self._unit(f"dip/{variant.key}/s{seed}", fp, work, [], f"DIP-IMU eval of {variant.label} seed {seed}")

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
            return write_report(self, started=started, failures=failures)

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
                self._finish(key, label, _strip_spent(result), result["spent"], prev)
                if self.dip is not None and not stopping:
                    self.dip_eval(variant, seed, result)

        level = logging.getLogger().getEffectiveLevel()
        pool = worker_pool.spawn_pool(jobs, _init_worker, (level,))
        try:
            for variant, seed, label in self._planned_runs():
                key, job = self.run_job(variant, seed, label)  # builds the stages it needs
                with signals.deferred():
                    collect([f for f in pending if f.done()])
                    started = self._start(key, job.fingerprint, [job.run_dir], label, queued=True)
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
    from poseaug_stream.study.arms import run_epochs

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

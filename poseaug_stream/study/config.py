"""The study's configuration: a TOML file read into frozen dataclasses, validated on construction.

File layout (every table optional except ``[[arms]]``; see ``examples/experiment_bandai.toml``)::

    [study]       name, seeds, threads, physics_workers, physics_executor, jobs, metrics
    [data]        kind = "bandai" | "generated" | "dataset" and its settings (DataSettings)
    [vae]         any field of poseaug_stream.augment.train_vae.TrainConfig (stage 1 training)
    [generation]  any field of poseaug_stream.augment.generate.GenerationConfig except ``times``
                  (the arms give it), plus ``per_seed``
    [physics]     any field of poseaug_stream.augment.physics.PhysicsConfig (stage 2)
    [transpose]   any field of poseaug_stream.mocap.train.TrainConfig except ``seed``, ``jitter``
                  and ``threads`` (the study and the arms give them), plus ``budget``
    [[arms]]      name, kind = "noaug" | "jitter" | "poseaug", and the kind's settings (ArmConfig)
    [prior]       a pretrained VAE for the arms with ``vae = "prior"``: file, latent_scale (PriorSettings)
    [[basic_sets]] several basic sets, one study each (see :mod:`.suite`): name, data (keys merged
                  over [data]), arms (the names of the arms run on it; default all)
    [reference]   with [[basic_sets]]: NoAug trained once on a corpus (ReferenceSettings)
    [quick]       the ``--quick`` profile: tables merged over the ones above (``arms`` and
                  ``basic_sets`` replace)
    [profiles.X]  more profiles of the same form, chosen with ``--profile X`` (e.g. a longer
                  budget on fewer arms to check a finding of the main study)

Relative paths are relative to the config file's folder. Every error names the file and the key
(:class:`~poseaug_stream.errors.InputError`).
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from poseaug_stream.errors import InputError
from poseaug_stream.study.prior import PriorSettings
from poseaug_stream.study.tables import build_dataclass, merge_tables, read_config_file, resolve_path

ARM_KINDS = ("noaug", "jitter", "poseaug")
VAE_CONDITIONS = ("self", "prior")  # the VAE trained on the basic set, or the [prior] file
DATA_KINDS = ("bandai", "generated", "dataset")
BUDGETS = ("epochs", "updates")
EXECUTORS = ("process", "serial")
METRICS = ("sip_deg", "ang_deg", "pos_cm", "mesh_cm", "jitter", "tran_err_1s_cm")
MAX_FACTOR = 16
_SLUG = re.compile(r"[^a-z0-9]+")


def slugify(text: str) -> str:
    """A folder-safe lower-case form of an arm name: ``"Ours-opt"`` -> ``"ours-opt"``."""
    return _SLUG.sub("-", text.lower()).strip("-")


def _int_tuple(name: str, values: Any, minimum: int) -> tuple[int, ...]:
    if isinstance(values, (int, float)) and not isinstance(values, bool):
        values = [values]
    try:
        out = tuple(int(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a list of integers, got {values!r}") from None
    if any(isinstance(v, bool) or int(v) != v for v in values) or any(v < minimum for v in out):
        raise ValueError(f"{name} must be integers >= {minimum}, got {list(values)}")
    if len(set(out)) != len(out):
        raise ValueError(f"{name} has duplicates: {list(out)}")
    return out


def _str_tuple(name: str, values: Any) -> tuple[str, ...]:
    if isinstance(values, str):
        values = [values]
    if not all(isinstance(v, str) and v for v in values):
        raise ValueError(f"{name} must be a list of non-empty strings, got {values!r}")
    return tuple(values)


@dataclass(frozen=True)
class StudySettings:
    """How the study runs.

    Attributes:
        name: shown in the table and the plots.
        seeds: TransPose training seeds; every run of every arm is repeated over them.
        threads: torch threads of each training/generation stage (the machine has 2 shared
            cores; on it, 1 thread ran as fast as 2 for these small models).
        physics_workers: processes of stage 2 (one sequence per core is its fast layout).
        physics_executor: "process" (worker processes) or "serial" (in this process: tests).
        jobs: TransPose runs trained at once, each in its own process with ``threads`` torch
            threads (2 on the 2-core machine: runs are independent, and one small model does not
            keep two cores busy). Results do not depend on it.
        metrics: columns of the table, in order (TransPose evaluation keys; the first one is
            the headline metric of the plot's first panel).
    """

    name: str = "study"
    seeds: tuple[int, ...] = (0, 1, 2)
    threads: int = 1
    physics_workers: int = 2
    physics_executor: str = "process"
    jobs: int = 1
    metrics: tuple[str, ...] = ("pos_cm", "ang_deg", "sip_deg", "jitter")

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("name must not be empty")
        object.__setattr__(self, "seeds", _int_tuple("seeds", self.seeds, 0))
        if not self.seeds:
            raise ValueError("seeds must not be empty")
        for name in ("threads", "physics_workers", "jobs"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.physics_executor not in EXECUTORS:
            raise ValueError(f"physics_executor must be one of {EXECUTORS}, got {self.physics_executor!r}")
        object.__setattr__(self, "metrics", _str_tuple("metrics", self.metrics))
        bad = [m for m in self.metrics if m not in METRICS]
        if bad or not self.metrics:
            raise ValueError(f"metrics must be some of {METRICS}, got {list(self.metrics)}")


@dataclass(frozen=True)
class DataSettings:
    """The basic (training) set, its validation set and the fixed test set.

    ``kind = "bandai"``: clips ``dataset-1_{content}_{style}_{id}.bvh`` of ``bandai_dir`` for the
    ``contents``; the basic set is the ``train_styles``, validation the ``val_styles``, the test
    set the ``test_styles`` (empty: every other style of the same contents).
    ``kind = "generated"``: ``minutes`` of generated motion (``seed``), split by clip ``split``.
    ``kind = "dataset"``: an existing dataset folder ``path`` with its own train/val/test splits.

    The test side always gets the IMU synthesised with the ``test_imu_noise`` sensor model,
    drawn from ``test_noise_seed`` (the same draw for every run).
    """

    kind: str = "bandai"
    bandai_dir: str = ""
    contents: tuple[str, ...] = ()
    train_styles: tuple[str, ...] = ()
    val_styles: tuple[str, ...] = ()
    test_styles: tuple[str, ...] = ()
    minutes: float = 3.0
    seed: int = 0
    split: tuple[float, float, float] = (0.6, 0.2, 0.2)
    path: str = ""
    test_imu_noise: str = "realistic"
    test_noise_seed: int = 0
    workers: int = 1  # BVH import processes

    def __post_init__(self) -> None:
        from poseaug_stream.imu.noise import NOISE_PRESETS

        if self.kind not in DATA_KINDS:
            raise ValueError(f"kind must be one of {DATA_KINDS}, got {self.kind!r}")
        for name in ("contents", "train_styles", "val_styles", "test_styles"):
            object.__setattr__(self, name, _str_tuple(name, getattr(self, name)))
        object.__setattr__(self, "split", tuple(float(x) for x in self.split))
        if self.kind == "bandai":
            if not self.bandai_dir:
                raise ValueError("bandai_dir is required with kind = 'bandai'")
            if not self.contents or not self.train_styles:
                raise ValueError("contents and train_styles are required with kind = 'bandai'")
            groups = [set(self.train_styles), set(self.val_styles), set(self.test_styles)]
            for i in range(3):
                for j in range(i + 1, 3):
                    if groups[i] & groups[j]:
                        raise ValueError(f"a style is in two of train/val/test styles: {sorted(groups[i] & groups[j])}")
        elif self.kind == "generated":
            if not (self.minutes > 0 and math.isfinite(self.minutes)):
                raise ValueError(f"minutes must be positive, got {self.minutes!r}")
            if len(self.split) != 3 or min(self.split) < 0 or abs(sum(self.split) - 1) > 1e-6 or self.split[2] <= 0:
                raise ValueError(f"split must be three fractions summing to 1 with a test share > 0, got {list(self.split)}")
        elif not self.path:
            raise ValueError("path is required with kind = 'dataset'")
        if self.test_imu_noise not in NOISE_PRESETS:
            raise ValueError(f"test_imu_noise must be one of {NOISE_PRESETS}, got {self.test_imu_noise!r}")
        if isinstance(self.workers, bool) or int(self.workers) != self.workers or self.workers < 1:
            raise ValueError(f"workers must be a positive integer, got {self.workers!r}")


@dataclass(frozen=True)
class ArmConfig:
    """One arm of the study.

    Attributes:
        name: shown in the table (unique; its slug names the run folders).
        kind: "noaug" (the basic set only; the first noaug arm is the study's baseline, the
            default ``compare_to`` of every other arm), "jitter" (the basic set with IMU-space
            Gaussian noise of ``sigma`` on the 72 TransPose inputs, a new draw every epoch) or
            "poseaug" (the basic set plus ``factor`` augmented copies of each clip, for every
            factor in ``times``).
        sigma: Jitter's standard deviation on the normalised network inputs.
        times: augmentation factors of a "poseaug" arm (1 = one copy per clip: 2x the data).
        physics: "poseaug": run stage 2 on the copies (False: the "Ours-opt" ablation).
        decoder: "poseaug": the VAE decoder, "poseaugment" or "mvae" (the "MVAE+opt" ablation).
        vae: "poseaug": where the VAE comes from, "self" (trained on the basic set) or "prior"
            (the pretrained ``[prior]`` file, never trained here).
        imu_noise: the training IMU's sensor noise preset (None: ``[transpose] imu_noise``);
            "none" is the paper's setting (the official code adds no sensor noise).
        compare_to: the noaug arm this arm's relative changes are against, seed by seed (None:
            the baseline). The test set is the same for every arm.
        note: free text for the table's notes.
    """

    name: str
    kind: str
    sigma: float = 0.0
    times: tuple[int, ...] = ()
    physics: bool = True
    decoder: str = "poseaugment"
    vae: str = "self"
    imu_noise: str | None = None
    compare_to: str | None = None
    note: str = ""

    def __post_init__(self) -> None:
        from poseaug_stream.augment.vae import DECODERS
        from poseaug_stream.imu.noise import NOISE_PRESETS

        if not isinstance(self.name, str) or not slugify(self.name):
            raise ValueError(f"name must contain a letter or digit, got {self.name!r}")
        if self.kind not in ARM_KINDS:
            raise ValueError(f"kind must be one of {ARM_KINDS}, got {self.kind!r}")
        object.__setattr__(self, "times", _int_tuple("times", self.times, 1))
        if self.kind == "poseaug":
            if not self.times:
                raise ValueError("times (augmentation factors) is required with kind = 'poseaug'")
            if max(self.times) > MAX_FACTOR:
                raise ValueError(f"times must be <= {MAX_FACTOR}, got {list(self.times)}")
            if self.decoder not in DECODERS:
                raise ValueError(f"decoder must be one of {DECODERS}, got {self.decoder!r}")
            if self.vae not in VAE_CONDITIONS:
                raise ValueError(f"vae must be one of {VAE_CONDITIONS}, got {str(self.vae)[:40]!r}")
            object.__setattr__(self, "times", tuple(sorted(self.times)))
        elif self.times:
            raise ValueError(f"times applies to kind = 'poseaug' only (this arm is {self.kind!r})")
        elif self.vae != "self":
            raise ValueError(f"vae applies to kind = 'poseaug' only (this arm is {self.kind!r})")
        if self.kind == "jitter":
            if not (self.sigma > 0 and math.isfinite(self.sigma)):
                raise ValueError(f"sigma must be > 0 with kind = 'jitter', got {self.sigma!r}")
        elif self.sigma:
            raise ValueError(f"sigma applies to kind = 'jitter' only (this arm is {self.kind!r})")
        if not isinstance(self.physics, bool):
            raise ValueError(f"physics must be true or false, got {self.physics!r}")
        if self.imu_noise is not None and self.imu_noise not in NOISE_PRESETS:
            raise ValueError(f"imu_noise must be one of {NOISE_PRESETS}, got {str(self.imu_noise)[:40]!r}")
        if self.compare_to is not None and not (isinstance(self.compare_to, str) and self.compare_to):
            raise ValueError(f"compare_to must be an arm's name, got {self.compare_to!r}")

    @property
    def slug(self) -> str:
        return slugify(self.name)

    @property
    def factors(self) -> tuple[int, ...]:
        """The augmentation factors of the arm's variants (0 for the arms without copies)."""
        return self.times if self.kind == "poseaug" else (0,)


def arm_problems(arms: tuple[ArmConfig, ...]) -> list[tuple[int | None, str]]:
    """What is wrong with a set of arms as a whole: ``(index of the arm or None, reason)``.

    Names must differ after slugging; at least one noaug arm (the first is the baseline, which
    compares to nothing); a ``compare_to`` names another noaug arm of the same study, and noaug
    arms compare to the baseline only (so comparisons never chain)."""
    if not arms:
        return [(None, "no arms")]
    slugs = [a.slug for a in arms]
    dup = sorted({s for s in slugs if slugs.count(s) > 1})
    if dup:
        return [(None, f"arm names must differ (after slugging): {dup}")]
    noaug = [a for a in arms if a.kind == "noaug"]
    if not noaug:
        return [(None, "at least one arm of kind 'noaug' (the baseline) is required")]
    by_name = {a.name: a for a in arms}
    out: list[tuple[int | None, str]] = []
    for i, a in enumerate(arms):
        if a.compare_to is None:
            continue
        target = by_name.get(a.compare_to)
        if a is noaug[0]:
            out.append((i, "the baseline (the first noaug arm) compares to nothing: remove compare_to"))
        elif target is None:
            out.append((i, f"compare_to {a.compare_to!r} is not an arm of this study "
                           f"(arms: {', '.join(by_name)})"))
        elif target.kind != "noaug":
            out.append((i, f"compare_to must name a noaug arm; {a.compare_to!r} is {target.kind!r}"))
        elif target is a:
            out.append((i, "compare_to names the arm itself"))
        elif a.kind == "noaug" and target is not noaug[0]:
            out.append((i, f"a noaug arm compares to the baseline {noaug[0].name!r} only"))
    return out


@dataclass(frozen=True)
class ReferenceSettings:
    """``[reference]``: NoAug TransPose trained once on a whole corpus (the paper's "full AMASS"
    row), scored on every basic set's test set.

    Attributes:
        corpus: a corpus config (:mod:`poseaug_stream.data.corpus`; its rule keeps reserved
            clips out), relative to the study config.
        epochs: TransPose epochs on the corpus's train split ("epochs" budget; val = its val split).
        seeds: TransPose seeds (each pairs with the basic sets' NoAug of the same seed).
        name: shown in the row "Reference: NoAug on the <name> corpus" (default: the corpus's name).
        source: the corpus's motion folder when no ``--corpus-source`` is given (for small
            checks; a folder that is not there skips the reference).
        workers: BVH import processes of the corpus build.
    """

    corpus: str
    epochs: int
    seeds: tuple[int, ...] = (0,)
    name: str = ""
    source: str = ""
    workers: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.corpus, str) or not self.corpus:
            raise ValueError(f"corpus must be a corpus config path, got {self.corpus!r}")
        for key in ("epochs", "workers"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{key} must be a positive integer, got {v!r}")
        object.__setattr__(self, "seeds", _int_tuple("seeds", self.seeds, 0))
        if not self.seeds:
            raise ValueError("seeds must not be empty")
        if not isinstance(self.name, str) or not isinstance(self.source, str):
            raise ValueError("name and source must be strings")


@dataclass(frozen=True)
class ExperimentConfig:
    """A whole study (see the module docstring for the file format)."""

    study: StudySettings
    data: DataSettings
    vae: Any  # poseaug_stream.augment.train_vae.TrainConfig
    generation: Any  # poseaug_stream.augment.generate.GenerationConfig (times set per arm)
    physics: Any  # poseaug_stream.augment.physics.PhysicsConfig
    transpose: Any  # poseaug_stream.mocap.train.TrainConfig (seed and jitter set per run)
    arms: tuple[ArmConfig, ...]
    # One augmentation per seed (generation seed + study seed) instead of one shared by all
    # seeds: the spread over seeds then includes the augmentation's; costs generation and
    # physics once per seed (the VAE is trained once either way).
    per_seed_augmentation: bool = False
    # "epochs": every arm trains the same epochs, so an arm with k copies gets (k + 1)x the
    # updates (the paper's protocol); "updates": every arm gets the baseline's number of
    # updates (epochs scaled by basic / arm training frames), separating data from compute.
    budget: str = "epochs"
    source: str = ""  # the config file
    profile: str = "full"  # "full", "quick" or a [profiles.X] name
    prior: PriorSettings | None = None
    # In a suite (several [[basic_sets]]): the basic set's name and the suite's reference, which
    # the suite trains once and this study's report shows; "" and None for a single study.
    basic_set: str = ""
    reference: ReferenceSettings | None = None

    def __post_init__(self) -> None:
        if self.budget not in BUDGETS:
            raise ValueError(f"budget must be one of {BUDGETS}, got {self.budget!r}")
        problems = arm_problems(self.arms)
        if problems:
            i, reason = problems[0]
            raise ValueError(reason if i is None else f"arm {self.arms[i].name!r}: {reason}")
        if self.prior is None:
            needs = [a.name for a in self.arms if a.kind == "poseaug" and a.vae == "prior"]
            if needs:
                raise ValueError(f"arms {needs} use vae = 'prior' but there is no [prior] table")

    @property
    def baseline(self) -> ArmConfig:
        """The first noaug arm: absolute errors in the table, the default ``compare_to``."""
        return next(a for a in self.arms if a.kind == "noaug")

    def arm(self, name: str) -> ArmConfig:
        return next(a for a in self.arms if a.name == name)

    def compare_to(self, arm: ArmConfig) -> ArmConfig | None:
        """The arm ``arm``'s relative changes are against (None for the baseline itself)."""
        if arm.compare_to is not None:
            return self.arm(arm.compare_to)
        return None if arm == self.baseline else self.baseline

    def imu_noise(self, arm: ArmConfig) -> str:
        """The training IMU noise preset of ``arm``'s runs."""
        return self.transpose.imu_noise if arm.imu_noise is None else arm.imu_noise

    def as_json(self) -> dict[str, Any]:
        """Plain-JSON form (for results.json and the fingerprints)."""
        def plain(obj: Any) -> Any:
            d = obj.to_dict() if hasattr(obj, "to_dict") else asdict(obj)
            return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

        return {"study": plain(self.study), "data": plain(self.data), "vae": plain(self.vae),
                "generation": plain(self.generation), "physics": plain(self.physics),
                "transpose": plain(self.transpose), "arms": [plain(a) for a in self.arms],
                "per_seed_augmentation": self.per_seed_augmentation, "budget": self.budget,
                "source": self.source, "profile": self.profile,
                "prior": None if self.prior is None else plain(self.prior), "basic_set": self.basic_set,
                "reference": None if self.reference is None else plain(self.reference)}


# ---------------------------------------------------------------------------------------------
# Reading the file

_SECTIONS = ("study", "data", "vae", "generation", "physics", "transpose", "arms", "prior", "basic_sets",
             "reference", "quick", "profiles")
SUITE_SECTIONS = ("basic_sets", "reference")  # read by :mod:`.suite`, not by a single study


def _apply_profile(raw: dict[str, Any], source: Path, profile: str) -> dict[str, Any]:
    """``raw`` without its profile tables, with ``profile``'s tables merged over it."""
    profiles = raw.get("profiles", {})
    if not isinstance(profiles, dict) or not all(isinstance(v, dict) for v in profiles.values()):
        raise InputError(source, "profiles", "must be tables [profiles.NAME]")
    where = "quick" if profile == "quick" else f"profiles.{profile}"
    table = raw.get("quick") if profile == "quick" else profiles.get(profile)
    if table is None:
        known = ["quick"] * ("quick" in raw) + sorted(profiles)
        raise InputError(source, where, f"no such profile in the config (it has: {', '.join(known) or 'none'})")
    if not isinstance(table, dict):
        raise InputError(source, where, "must be a table")
    merged = merge_tables({k: v for k, v in raw.items() if k not in ("quick", "profiles")}, table)
    unknown = sorted(set(merged) - set(_SECTIONS))
    if unknown or "quick" in table or "profiles" in table:
        raise InputError(source, f"{where}.{(unknown or ['quick'])[0]}", "unknown table")
    return merged


def select_profile(raw: dict[str, Any], source: Path, quick: bool = False,
                   profile: str | None = None) -> tuple[dict[str, Any], str]:
    """``raw`` with ``profile`` (``quick=True``: "quick") merged over it and its profile tables
    dropped, and the profile's name ("full" without one)."""
    unknown = sorted(set(raw) - set(_SECTIONS))
    if unknown:
        raise InputError(source, unknown[0], f"unknown table (known: {', '.join(_SECTIONS)})")
    if quick:
        if profile not in (None, "quick"):
            raise InputError(source, "profile", f"--quick and --profile {profile} exclude each other")
        profile = "quick"
    if profile is not None:
        return _apply_profile(raw, source, profile), profile
    return {k: v for k, v in raw.items() if k not in ("quick", "profiles")}, "full"


def resolve_data_paths(table: dict[str, Any], base: Path) -> dict[str, Any]:
    """A ``[data]`` table with its folder paths made absolute (relative to ``base``)."""
    table = dict(table)
    for key in ("bandai_dir", "path"):
        if isinstance(table.get(key), str) and table[key]:
            table[key] = resolve_path(base, table[key])
    return table


def parse_arms(arms_raw: Any, source: Path) -> tuple[ArmConfig, ...]:
    """The ``[[arms]]`` tables, each checked alone and all together (errors name ``arms[i] (NAME)``)."""
    if not isinstance(arms_raw, list) or not arms_raw:
        raise InputError(source, "arms", "at least one [[arms]] table is required")
    arms = []
    for i, table in enumerate(arms_raw):
        if not isinstance(table, dict):
            raise InputError(source, f"arms[{i}]", "must be a table")
        if "name" not in table or "kind" not in table:
            raise InputError(source, _arm_where(i, table.get("name")), "name and kind are required")
        arms.append(build_dataclass(ArmConfig, table, source, _arm_where(i, table.get("name"))))
    problems = arm_problems(tuple(arms))
    if problems:
        i, reason = problems[0]
        raise InputError(source, "arms" if i is None else _arm_where(i, arms[i].name), reason)
    return tuple(arms)


def _arm_where(i: int, name: Any) -> str:
    return f"arms[{i}]" + (f" ({name})" if name else "")


def _parse_prior(table: Any, source: Path) -> PriorSettings:
    if not isinstance(table, dict):
        raise InputError(source, "prior", "must be a table")
    if not isinstance(table.get("file"), str) or not table["file"]:
        raise InputError(source, "prior.file", "required: the pretrained VAE's file (e.g. a shipped motion prior)")
    path = Path(resolve_path(source.parent, table["file"]))
    if not path.is_file():
        raise InputError(source, "prior.file", f"no such file: {path}")
    return build_dataclass(PriorSettings, {**table, "file": str(path)}, source, "prior")


def parse_study(raw: dict[str, Any], source: Path, profile: str = "full", *, data_where: str = "data",
                arms: tuple[ArmConfig, ...] | None = None, basic_set: str = "",
                reference: ReferenceSettings | None = None) -> ExperimentConfig:
    """One study from ``raw`` (a profile already applied, no suite tables): the tables as
    dataclasses; ``arms`` (already checked) replaces ``raw["arms"]``; ``data_where`` names the
    data table in errors (a basic set's merged data)."""
    from poseaug_stream.augment.generate import GenerationConfig
    from poseaug_stream.augment.physics.config import PhysicsConfig
    from poseaug_stream.augment.train_vae import TrainConfig as VAETrainConfig
    from poseaug_stream.mocap.train import TrainConfig as MocapTrainConfig

    study = build_dataclass(StudySettings, raw.get("study", {}), source, "study")
    data_table = raw.get("data", {})
    if not isinstance(data_table, dict):
        raise InputError(source, data_where, "must be a table")
    data = build_dataclass(DataSettings, resolve_data_paths(data_table, source.parent), source, data_where)
    vae = build_dataclass(VAETrainConfig, raw.get("vae", {}), source, "vae")

    gen_table = dict(raw.get("generation", {}))
    per_seed = gen_table.pop("per_seed", False)
    if not isinstance(per_seed, bool):
        raise InputError(source, "generation.per_seed", f"must be true or false, got {per_seed!r}")
    generation = build_dataclass(GenerationConfig, gen_table, source, "generation", skip=("times",))

    phys_table = raw.get("physics", {})
    if not isinstance(phys_table, dict):
        raise InputError(source, "physics", "must be a table")
    try:
        physics = PhysicsConfig.from_dict(phys_table)
    except (TypeError, ValueError) as exc:
        raise InputError(source, "physics", str(exc)) from None

    tp_table = dict(raw.get("transpose", {}))
    budget = tp_table.pop("budget", "epochs")
    if budget not in BUDGETS:
        raise InputError(source, "transpose.budget", f"must be one of {BUDGETS}, got {budget!r}")
    transpose = build_dataclass(MocapTrainConfig, tp_table, source, "transpose", skip=("seed", "jitter", "threads"))

    arms = parse_arms(raw.get("arms", []), source) if arms is None else arms
    prior = None if "prior" not in raw else _parse_prior(raw["prior"], source)
    if prior is None:
        for i, a in enumerate(arms):
            if a.kind == "poseaug" and a.vae == "prior":
                raise InputError(source, _arm_where(i, a.name),
                                 "vae = 'prior' needs a [prior] table (file = the pretrained VAE)")
    try:
        return ExperimentConfig(study, data, vae, generation, physics, transpose, arms, per_seed, budget,
                                str(source), profile, prior, basic_set, reference)
    except ValueError as exc:
        raise InputError(source, "arms", str(exc)) from None


def parse_config(raw: dict[str, Any], source: str | Path = "<config>", quick: bool = False,
                 profile: str | None = None) -> ExperimentConfig:
    """An :class:`ExperimentConfig` from the parsed TOML ``raw`` (paths relative to ``source``'s folder),
    with the ``profile`` (``quick=True`` is ``profile="quick"``) merged over its tables. A suite
    (``[[basic_sets]]``) is read by :func:`~poseaug_stream.study.suite.parse_suite`."""
    source = Path(source)
    raw, name = select_profile(raw, source, quick, profile)
    for key in SUITE_SECTIONS:
        if key in raw:
            what = ("a suite of basic sets: run it with `poseaug experiment run` or read it with "
                    "poseaug_stream.study.suite.load_suite") if key == "basic_sets" else \
                "[reference] needs [[basic_sets]] (the suite trains the reference once for all of them)"
            raise InputError(source, key, what)
    return parse_study(raw, source, name)


def load_config(path: str | Path, quick: bool = False, profile: str | None = None) -> ExperimentConfig:
    """Read a study config file (TOML); ``quick`` applies its ``[quick]`` profile, ``profile`` a
    ``[profiles.NAME]`` one."""
    return parse_config(read_config_file(path), Path(path).resolve(), quick, profile)


def with_seeds(config: ExperimentConfig, seeds: tuple[int, ...]) -> ExperimentConfig:
    """The same study over other seeds (the CLI's ``--seeds``)."""
    return replace(config, study=replace(config.study, seeds=tuple(seeds)))


def with_jobs(config: ExperimentConfig, jobs: int) -> ExperimentConfig:
    """The same study with ``jobs`` TransPose runs at once (the CLI's ``--jobs``)."""
    return replace(config, study=replace(config.study, jobs=jobs))


__all__ = ["ARM_KINDS", "VAE_CONDITIONS", "ArmConfig", "DataSettings", "ExperimentConfig", "PriorSettings",
           "ReferenceSettings", "StudySettings", "arm_problems", "load_config", "parse_config", "read_config_file",
           "slugify", "with_jobs", "with_seeds"]

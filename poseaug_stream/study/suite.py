"""Several basic sets in one config: a *suite* of studies, one per basic set, and a reference.

A config with ``[[basic_sets]]`` is a suite. Each basic set is today's study (the same arms,
stages and seeds) on its own data::

    [[basic_sets]]
    name = "small (~1 min)"
    data = { train_styles = ["normal", "happy"] }   # merged over [data]
    arms = ["NoAug", "Jitter", "PoseAugment"]        # optional: the arms run on this set (default all)

``poseaug experiment run CONFIG -o DIR`` runs them in config order into ``DIR/<slug>/`` (each a
whole study folder: state, results, plots), then the ``[reference]`` (NoAug on a corpus, into
``DIR/reference/``, scored on every set's test set), then writes ``DIR/results.md`` and
``DIR/results.json`` combining them (:mod:`.suite_report`). This module reads the config.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from poseaug_stream.errors import InputError
from poseaug_stream.study.config import (
    ExperimentConfig, ReferenceSettings, arm_problems, parse_arms, parse_study, select_profile, slugify,
)
from poseaug_stream.study.tables import build_dataclass, merge_tables, read_config_file, resolve_path

REFERENCE_DIR = "reference"  # DIR/reference/: the reference study (never a basic set's slug)


@dataclass(frozen=True)
class BasicSetStudy:
    """One basic set of a suite: its name, folder name and whole study config."""

    name: str
    slug: str
    config: ExperimentConfig


@dataclass(frozen=True)
class SuiteConfig:
    """A suite: the basic sets' studies in config order and the reference (None: none)."""

    name: str
    sets: tuple[BasicSetStudy, ...]
    reference: ReferenceSettings | None
    source: str
    profile: str

    @property
    def base(self) -> ExperimentConfig:
        """The first set's study (the settings every set shares: stages, TransPose, study)."""
        return self.sets[0].config

    def map(self, change) -> "SuiteConfig":
        """The same suite with ``change(ExperimentConfig)`` applied to every basic set's study."""
        return replace(self, sets=tuple(replace(s, config=change(s.config)) for s in self.sets))


def _parse_reference(table: Any, source: Path) -> ReferenceSettings:
    from poseaug_stream.data.corpus import load_corpus_config

    if not isinstance(table, dict):
        raise InputError(source, "reference", "must be a table")
    if not isinstance(table.get("corpus"), str) or not table["corpus"]:
        raise InputError(source, "reference.corpus", "required: a corpus config (e.g. corpus_bandai_ds2.toml)")
    if "epochs" not in table:
        raise InputError(source, "reference.epochs", "required: TransPose epochs on the corpus")
    table = dict(table)
    table["corpus"] = resolve_path(source.parent, table["corpus"])
    if isinstance(table.get("source"), str) and table["source"]:
        table["source"] = resolve_path(source.parent, table["source"])
    ref = build_dataclass(ReferenceSettings, table, source, "reference")
    if not Path(ref.corpus).is_file():
        raise InputError(source, "reference.corpus", f"no such corpus config: {ref.corpus}")
    corpus = load_corpus_config(ref.corpus)  # its own errors name the corpus file and key
    return ref if ref.name else replace(ref, name=corpus.name)


def _set_arms(table: dict[str, Any], where: str, arms, source: Path):
    """The arms of one basic set (``arms`` names a subset, in the config's arm order)."""
    names = table.get("arms")
    if names is None:
        return arms
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise InputError(source, f"{where}.arms", "must be a non-empty list of arm names")
    known = [a.name for a in arms]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(source, f"{where}.arms", f"no arm named {unknown[0]!r} (arms: {', '.join(known)})")
    subset = tuple(a for a in arms if a.name in names)
    problems = arm_problems(subset)
    if problems:
        i, reason = problems[0]
        raise InputError(source, f"{where}.arms", reason if i is None else f"{subset[i].name}: {reason}")
    return subset


def parse_suite(raw: dict[str, Any], source: str | Path = "<config>", quick: bool = False,
                profile: str | None = None) -> SuiteConfig:
    """A :class:`SuiteConfig` from the parsed TOML ``raw`` (which must have ``[[basic_sets]]``
    once ``profile`` is merged over it)."""
    source = Path(source)
    raw, profile_name = select_profile(raw, source, quick, profile)
    sets_raw = raw.get("basic_sets")
    if not isinstance(sets_raw, list) or not sets_raw:
        raise InputError(source, "basic_sets", "at least one [[basic_sets]] table is required")
    reference = None if "reference" not in raw else _parse_reference(raw["reference"], source)
    arms = parse_arms(raw.get("arms", []), source)
    base = {k: v for k, v in raw.items() if k not in ("basic_sets", "reference")}
    study_table = raw.get("study", {})
    study_name = study_table.get("name", "study") if isinstance(study_table, dict) else "study"
    sets, slugs = [], {}
    for i, table in enumerate(sets_raw):
        where = f"basic_sets[{i}]"
        if not isinstance(table, dict):
            raise InputError(source, where, "must be a table")
        name = table.get("name")
        if not isinstance(name, str) or not slugify(name):
            raise InputError(source, f"{where}.name", "required: a name with a letter or digit")
        where = f"{where} ({name})"
        bad = sorted(set(table) - {"name", "data", "arms"})
        if bad:
            raise InputError(source, f"{where}.{bad[0]}", "unknown key (a basic set has name, data, arms)")
        slug = slugify(name)
        if slug in slugs or slug == REFERENCE_DIR:
            raise InputError(source, f"{where}.name", f"its folder name {slug!r} is taken "
                             f"({'by the reference' if slug == REFERENCE_DIR else 'by ' + repr(slugs[slug])})")
        slugs[slug] = name
        data_over = table.get("data", {})
        if not isinstance(data_over, dict):
            raise InputError(source, f"{where}.data", "must be a table of [data] keys")
        set_raw = merge_tables(base, {"data": data_over})
        if isinstance(study_table, dict):  # (a non-table [study] is parse_study's error to report)
            set_raw["study"] = {**study_table, "name": f"{study_name}, basic set {name}"}
        cfg = parse_study(set_raw, source, profile_name, data_where=f"{where}.data",
                          arms=_set_arms(table, where, arms, source), basic_set=name, reference=reference)
        sets.append(BasicSetStudy(name, slug, cfg))
    return SuiteConfig(str(study_name), tuple(sets), reference, str(source), profile_name)


def load_suite(path: str | Path, quick: bool = False, profile: str | None = None) -> SuiteConfig:
    """Read a suite config file (``[[basic_sets]]``)."""
    return parse_suite(read_config_file(path), Path(path).resolve(), quick, profile)


def load_any(path: str | Path, quick: bool = False, profile: str | None = None) -> ExperimentConfig | SuiteConfig:
    """A config file as a single study or, when it has ``[[basic_sets]]`` (after the profile), a suite."""
    from poseaug_stream.study.config import parse_config

    source = Path(path).resolve()
    raw = read_config_file(path)
    merged, _ = select_profile(raw, source, quick, profile)
    if "basic_sets" in merged:
        return parse_suite(raw, source, quick, profile)
    return parse_config(raw, source, quick, profile)


__all__ = ["REFERENCE_DIR", "BasicSetStudy", "SuiteConfig", "load_any", "load_suite", "parse_suite"]

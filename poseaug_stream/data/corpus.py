"""Which files of a motion corpus a dataset takes, and what their names say about them.

A corpus (a folder of thousands of clips such as Bandai Namco Motiondataset-2) is described by a
TOML file, so the rule that keeps reserved clips out of every training set is data in the
repository rather than a flag someone has to remember::

    [corpus]
    name = "bandai_ds2"
    include = ["dataset-2_*.bvh"]          # globs; empty or missing: every motion file
    exclude = ["dataset-2_*_00[1-5].bvh"]  # reserved for independent evaluation
    tags = '^dataset-(?P<dataset>\\d+)_(?P<content>.+)_(?P<style>[^_]+)_(?P<take>\\d{3})$'

    [build]                                # optional BuildConfig fields
    fps = 60.0
    seed = 0
    split = [0.9, 0.05, 0.05]

The rule: a file is taken when its name or its path relative to the source folder matches one of
the ``include`` globs (all files when there are none) and matches none of the ``exclude`` globs.
Globs are :func:`fnmatch.fnmatchcase` patterns (``*``, ``?``, ``[1-5]``), case-sensitive on every
platform, so a rule means the same thing on every machine. ``tags`` is a regular expression
matched against the file's stem; its named groups become the entry's tags (content, style, ...).
"""

from __future__ import annotations

import fnmatch
import re
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from poseaug_stream.errors import InputError

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - 3.10
    import tomli as tomllib  # type: ignore[no-redef]


@dataclass(frozen=True)
class SourceSelection:
    """The include/exclude rule and the name-tag pattern of a corpus (see the module docstring)."""

    include: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ()
    tags: str | None = None
    _tags_re: re.Pattern | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "include", tuple(str(g) for g in self.include))
        object.__setattr__(self, "exclude", tuple(str(g) for g in self.exclude))
        if self.tags is not None:
            try:
                pattern = re.compile(self.tags)
            except re.error as exc:
                raise ValueError(f"tags is not a regular expression ({exc})") from None
            if not pattern.groupindex:
                raise ValueError("tags needs named groups, e.g. (?P<content>...)")
            object.__setattr__(self, "_tags_re", pattern)

    def rejects(self, relative_path: str | Path) -> str | None:
        """Why the file at ``relative_path`` (relative to its source folder) is not taken, or None.

        The reason names the rule (``exclude 'dataset-2_*_00[1-5].bvh'``) so an index can say
        which rule kept each file out.
        """
        rel = PurePosixPath(Path(relative_path).as_posix())
        names = (rel.name, str(rel))
        for glob in self.exclude:
            if any(fnmatch.fnmatchcase(n, glob) for n in names):
                return f"exclude {glob!r}"
        if self.include and not any(fnmatch.fnmatchcase(n, g) for g in self.include for n in names):
            return "matches no include glob"
        return None

    def tags_of(self, path: str | Path) -> dict[str, str] | None:
        """The named groups of ``tags`` matched on the stem of ``path`` (None: no pattern or no match)."""
        if self._tags_re is None:
            return None
        m = self._tags_re.search(Path(path).stem)
        return None if m is None else {k: v for k, v in m.groupdict().items() if v is not None}

    def as_json(self) -> dict[str, Any]:
        return {"include": list(self.include), "exclude": list(self.exclude), "tags": self.tags}


@dataclass(frozen=True)
class CorpusConfig:
    """A corpus description file: its name, selection rule and build settings (BuildConfig fields)."""

    path: Path
    name: str
    selection: SourceSelection
    build: dict[str, Any]


    def build_config(self, **overrides: Any):
        """The :class:`~poseaug_stream.data.dataset.BuildConfig` of ``[build]`` with ``overrides``
        (options given on the command line); a ``mapping`` path in the file is relative to the file."""
        from poseaug_stream.data.dataset import BuildConfig  # dataset imports this module

        settings = dict(self.build)
        if settings.get("mapping"):
            settings["mapping"] = str((self.path.parent / settings["mapping"]).resolve())
        settings.update({k: v for k, v in overrides.items() if v is not None})
        return BuildConfig(**{**settings, "split": tuple(settings.get("split", (0.8, 0.1, 0.1)))})


_BUILD_KEYS = ("fps", "seed", "split", "mapping", "unit")


def load_corpus_config(path: str | Path) -> CorpusConfig:
    """Read a corpus TOML file (see the module docstring); errors name the file and the key."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(path, None, f"cannot read corpus config ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(path, None, f"not valid TOML ({exc})") from None
    unknown = sorted(set(data) - {"corpus", "build"})
    if unknown:
        raise InputError(path, unknown[0], "unknown section (expected [corpus] and [build])")
    corpus = data.get("corpus", {})
    build = data.get("build", {})
    if not isinstance(corpus, dict) or not isinstance(build, dict):
        raise InputError(path, "corpus" if not isinstance(corpus, dict) else "build", "must be a table")
    bad = sorted(set(corpus) - {"name", "include", "exclude", "tags"})
    if bad:
        raise InputError(path, f"corpus.{bad[0]}", "unknown key (expected name, include, exclude, tags)")
    bad = sorted(set(build) - set(_BUILD_KEYS))
    if bad:
        raise InputError(path, f"build.{bad[0]}", f"unknown key (expected one of {', '.join(_BUILD_KEYS)})")
    for key in ("include", "exclude"):
        value = corpus.get(key, [])
        if not isinstance(value, list) or not all(isinstance(g, str) and g for g in value):
            raise InputError(path, f"corpus.{key}", "must be a list of non-empty glob strings")
    tags = corpus.get("tags")
    if tags is not None and not isinstance(tags, str):
        raise InputError(path, "corpus.tags", "must be a regular expression string")
    try:
        selection = SourceSelection(tuple(corpus.get("include", [])), tuple(corpus.get("exclude", [])), tags)
    except ValueError as exc:
        raise InputError(path, "corpus.tags", str(exc)) from None
    name = corpus.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise InputError(path, "corpus.name", "must be a non-empty string")
    return CorpusConfig(path=path, name=name, selection=selection, build=dict(build))

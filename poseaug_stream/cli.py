"""The ``poseaug`` command: a thin layer over the library.

Each module in ``COMMAND_MODULES`` has ``register(groups)`` and adds its subcommands to named
groups (``motion``, ``imu``, ``plot``, ...); several modules may share a group. Handlers import
heavy modules lazily so ``poseaug --help`` stays fast. A handler returns an exit code; a
:class:`~poseaug_stream.errors.PoseaugError` becomes one line on stderr and exit code 2, and so
does a missing optional dependency (the line names the extra that installs it).

Every parser is a :class:`PoseaugArgumentParser`: option prefixes are refused (``--second`` is not
``--seconds``, so a script keeps working when an option is added), and an unknown option is
reported by the subcommand that got it, with its usage and the nearest option it does have.
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import logging
import sys
from typing import Callable, Sequence

from poseaug_stream import __version__
from poseaug_stream.errors import PoseaugError
from poseaug_stream.utils.extras import missing_extra

COMMAND_MODULES: tuple[str, ...] = (
    "poseaug_stream.commands.motion",
    "poseaug_stream.commands.imu",
    "poseaug_stream.commands.demo",
    "poseaug_stream.commands.bvh",
    "poseaug_stream.commands.dataset",
    "poseaug_stream.commands.augment",
    "poseaug_stream.commands.protocol",
    "poseaug_stream.commands.transpose",
    "poseaug_stream.commands.physics",
    "poseaug_stream.commands.stream",
    "poseaug_stream.commands.experiment",
)

EXIT_BAD_INPUT = 2


def unrecognized_message(parser: argparse.ArgumentParser, extras: Sequence[str]) -> str:
    """argparse's "unrecognized arguments" line, plus the closest option of ``parser`` to each
    unknown option (``--secnds`` -> ``--seconds``; ``--nosie=x`` is matched on ``--nosie``)."""
    options = [s for action in parser._actions for s in action.option_strings]
    hints = []
    for extra in extras:
        if not extra[:1] or extra[0] not in parser.prefix_chars:
            continue
        name = extra.split("=", 1)[0]
        close = difflib.get_close_matches(name, options, n=1, cutoff=0.6)
        if close and (name, close[0]) not in hints:
            hints.append((name, close[0]))
    message = f"unrecognized arguments: {' '.join(extras)}"
    if len(hints) == 1:
        message += f" (did you mean {hints[0][1]}?)"
    elif hints:
        message += " (did you mean " + ", ".join(f"{good} for {bad}" for bad, good in hints) + "?)"
    return message


class _SubParsersAction(argparse._SubParsersAction):
    """Subcommands that report their own unknown arguments (argparse hands them up to the
    top-level parser, whose usage and options say nothing about the subcommand), and whose
    one-line help is also their ``--help`` description unless they give one."""

    def add_parser(self, name: str, **kwargs) -> argparse.ArgumentParser:
        if kwargs.get("description") is None and kwargs.get("help"):
            kwargs["description"] = kwargs["help"]
        return super().add_parser(name, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        attr = argparse._UNRECOGNIZED_ARGS_ATTR
        before = len(getattr(namespace, attr, ()))
        super().__call__(parser, namespace, values, option_string)
        extras = getattr(namespace, attr, [])[before:]
        if extras:
            sub = self._name_parser_map[values[0]]
            sub.error(unrecognized_message(sub, extras))


class PoseaugArgumentParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` without abbreviations whose subcommands are of the same class and
    report unknown options themselves, with a "did you mean" (argparse has none before 3.14).
    Exit code 2 on every usage error, as argparse."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        self.register("action", "parsers", _SubParsersAction)

    def _check_value(self, action: argparse.Action, value) -> None:
        # argparse's own "invalid choice" message, plus the nearest choice (``demoo`` -> ``demo``).
        try:
            super()._check_value(action, value)
        except argparse.ArgumentError as exc:
            close = difflib.get_close_matches(str(value), [str(c) for c in action.choices or ()], n=1, cutoff=0.6)
            if not close:
                raise
            raise argparse.ArgumentError(action, f"{exc.message} (did you mean {close[0]!r}?)") from None

    def parse_args(self, args=None, namespace=None):
        namespace, extras = self.parse_known_args(args, namespace)
        if extras:
            self.error(unrecognized_message(self, extras))
        return namespace


class CommandGroups:
    """Top-level subcommands, created on first use, shared by the command modules."""

    def __init__(self, subparsers: argparse._SubParsersAction):
        self._subparsers = subparsers
        self._groups: dict[str, argparse._SubParsersAction] = {}

    def group(self, name: str, help: str) -> argparse._SubParsersAction:
        """The sub-subparsers of group ``name`` (``poseaug NAME CMD ...``)."""
        if name not in self._groups:
            p = self._subparsers.add_parser(name, help=help, description=help)
            self._groups[name] = p.add_subparsers(dest=f"{name}_command", required=True, metavar="CMD")
        return self._groups[name]

    def command(self, name: str, help: str) -> argparse.ArgumentParser:
        """A top-level command without subcommands (``poseaug NAME ...``)."""
        return self._subparsers.add_parser(name, help=help, description=help)


def build_parser() -> argparse.ArgumentParser:
    parser = PoseaugArgumentParser(
        prog="poseaug",
        description="IMU motion capture toolkit: motion import/generation, PoseAugment, virtual IMUs, "
        "TransPose, live streaming.",
    )
    parser.add_argument("--version", action="version", version=f"poseaug-stream {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    groups = CommandGroups(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    for module in COMMAND_MODULES:
        importlib.import_module(module).register(groups)
    return parser


def set_handler(parser: argparse.ArgumentParser, func: Callable[[argparse.Namespace], int]) -> None:
    parser.set_defaults(func=func)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from poseaug_stream.utils.signals import exit_code, handle_signals

    try:
        # SIGTERM stops a command as Ctrl-C does (checkpoint kept, children stopped); a second
        # signal exits at once. Exit code 128 + the signal number (130 Ctrl-C, 143 SIGTERM).
        with handle_signals():
            return int(args.func(args) or 0)
    except PoseaugError as exc:
        print(f"poseaug: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ModuleNotFoundError as exc:
        # An optional dependency a core install lacks (torch for training, ...): one line naming
        # the extra that installs it (utils/extras.py), not a traceback.
        missing = missing_extra(exc)
        if missing is None:
            raise
        logging.getLogger(__name__).debug("import failed", exc_info=exc)
        print(f"poseaug: error: {missing}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        print("poseaug: interrupted", file=sys.stderr)
        return exit_code(exc)


if __name__ == "__main__":
    sys.exit(main())

"""The `vvplan` command line. One module per subcommand under eval/commands/.

Each command module defines `HELP: str`, `add_arguments(parser)` and `run(args) -> int`, and keeps
heavy imports (open3d, rerun, ...) inside `run` so that `vvplan --help` stays fast.

Exit codes: 0 success; 1 a check/compare found violations; 2 bad input (one line on stderr, no
traceback); 3 no path exists; 130 interrupted by Ctrl-C.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import ModuleType

from eval.errors import InputError, warning_channel

# Order is the order shown by `vvplan --help`.
COMMANDS = ("demo", "replay", "plan", "check", "compare", "bench", "synth", "info", "perceive")


def _load(name: str) -> ModuleType:
    """The command module; a missing one is a broken install and fails loudly."""
    return importlib.import_module(f"eval.commands.{name}")


def version_text() -> str:
    """'vvplan X.Y.Z' plus the git commit of the source tree when it is a checkout."""
    from importlib import metadata

    try:
        text = f"vvplan {metadata.version('vvplan')}"
    except metadata.PackageNotFoundError:
        text = "vvplan (not installed)"
    from eval.formats.manifest import git_info

    g = git_info()
    if g["sha"]:
        text += f" (git {g['sha'][:12]}{', local changes' if g['dirty'] else ''})"
    return text


class _VersionAction(argparse.Action):
    """--version, computed only when asked (git is not run for every command)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: str = argparse.SUPPRESS, help: str | None = None) -> None:
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0,
                         help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vvplan",
        description="Replay USV logs and evaluate anytime Visibility-Voronoi Dubins path plans.",
    )
    parser.add_argument("--version", action=_VersionAction,
                        help="print the vvplan version (and git commit) and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        mod = _load(name)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    from replay.errors import LogError

    return (InputError, LogError)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warning_channel(f"vvplan {args.command}"):
            return int(args._run(args) or 0)
    except _user_errors() as exc:
        print(f"vvplan {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vvplan {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

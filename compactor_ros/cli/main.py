"""``compactor`` root: one subparser per command; CompactorError → one line on stderr, exit 2."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from compactor_ros.errors import CompactorError

#: Subcommand modules in ``compactor_ros.cli``; each defines ``add_parser(subparsers)`` that
#: registers its parser with ``set_defaults(func=...)``, ``func(args) -> int``.
COMMANDS = ("sim", "run", "analyze", "sweep", "reproduce", "play")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's exit code is 2 as well
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="compactor",
        description="Soil-compactor driver's-seat simulation and ISO 2631-1 ride-comfort evaluation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"compactor_ros.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"compactor_ros.cli.{name}":
                continue  # command not built yet
            raise
        mod.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except CompactorError as err:
        print(f"compactor {args.command}: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"compactor {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())

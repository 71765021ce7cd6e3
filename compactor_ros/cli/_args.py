"""The ``--config FILE`` / ``--set KEY=VALUE`` arguments shared by every ``compactor`` command.

One definition, one ``dest`` (``args.config``, ``args.sets``) and one loader, so every command resolves its
configuration the same way: the packaged ``config/compactor.yaml``, then the user file, then the ``--set``
items in order, then the command's own named options (later entries win). Cheap to import (no numerics).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

__all__ = ["add_config_args", "check_output_path", "cli_overrides", "load_cli_config"]


def add_config_args(parser: argparse.ArgumentParser, *, set_example: str = "seat.passive.k_s=12000",
                    config_help: str = "user YAML over config/compactor.yaml") -> None:
    """Add ``--config FILE`` (dest ``config``) and repeatable ``--set KEY=VALUE`` (dest ``sets``)."""
    parser.add_argument("--config", metavar="FILE", help=config_help)
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help=f"override one parameter (repeatable), e.g. --set {set_example}")


def cli_overrides(args: argparse.Namespace, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ``--set`` items, then ``extra`` (a command's named options, key → value), as one mapping.

    Raises ConfigError for a malformed ``--set`` item (no ``=``, empty key).
    """
    from compactor_ros.config import parse_overrides

    ov: dict[str, Any] = dict(parse_overrides(list(args.sets or [])))
    if extra:
        ov.update(extra)
    return ov


def load_cli_config(args: argparse.Namespace, extra: Mapping[str, Any] | None = None,
                    *, path: str | None = None) -> Any:
    """The validated :class:`compactor_ros.config.Config` of a command line.

    Parameters
    ----------
    args
        Parsed arguments with :func:`add_config_args`'s ``config`` and ``sets``.
    extra
        The command's named options as configuration key → value, applied after ``--set``.
    path
        Use this user YAML instead of ``args.config`` (e.g. a second parameter set with the same ``--set``).
    """
    from compactor_ros.config import load_config

    return load_config(path if path is not None else getattr(args, "config", None),
                       cli_overrides(args, extra) or None)


def check_output_path(path: str, option: str, *, directory: bool) -> None:
    """Refuse an output path that cannot be written (ConfigError naming ``option``), before the work whose
    result it would otherwise lose. Nothing is created."""
    import os
    from pathlib import Path

    from compactor_ros.errors import ConfigError

    p = Path(path)
    if p.exists() and p.is_dir() != directory:
        raise ConfigError(f"{option} {path}: exists and is {'not ' if directory else ''}a directory")
    anc = p if directory else p.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir() or not os.access(anc, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: cannot write below {anc}")

"""Exception hierarchy: every user-facing failure is a CompactorError with a one-line message."""

from __future__ import annotations


class CompactorError(Exception):
    """Base class; the CLI prints ``str(err)`` on one line and exits with ``exit_code``."""

    exit_code = 2


class ConfigError(CompactorError):
    """Bad configuration: unknown key, wrong type, out-of-range or inconsistent value."""


class ModelError(CompactorError):
    """The model left its domain of validity (e.g. NSS deflection beyond |u| < c)."""


class BagError(CompactorError):
    """A bag cannot be read or written: not MCAP, corrupt, missing topic, wrong type."""
